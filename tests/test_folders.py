"""A compiled folder is replaced whole or not at all (reflexc.files.updating_folder)."""

from __future__ import annotations

from pathlib import Path

import pytest

from reflexc.cli.main import main
from reflexc.errors import ReflexcError
from reflexc.files import INCOMPLETE, read_knowledge, updating_folder
from reflexc.pipeline import compile_records, write_outputs
from tests.toy import toy_records, toy_spec

NO_DOT = "no-such-dot-binary"


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _compiled(tmp_path: Path, seed: int) -> Path:
    spec = toy_spec()
    out = tmp_path / "out"
    write_outputs(spec, compile_records(spec, toy_records(2000, seed)), out, warn=lambda m: None, dot=NO_DOT)
    return out


@pytest.mark.parametrize("failure", [RuntimeError, KeyboardInterrupt])
def test_a_failure_part_way_leaves_the_earlier_folder_whole(tmp_path: Path, failure: type) -> None:
    out = _compiled(tmp_path, seed=1)
    (out / "notes.txt").write_text("mine")
    before = _snapshot(out)
    spec = toy_spec()
    other = compile_records(spec, toy_records(3000, seed=2))

    def warn(message: str) -> None:  # called after every file of the new version is written
        raise failure("stopped part-way")

    with pytest.raises(failure):
        write_outputs(spec, other, out, warn=warn, dot=NO_DOT)
    assert _snapshot(out) == before
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == []


def test_a_new_version_replaces_every_file_and_keeps_the_users(tmp_path: Path) -> None:
    out = _compiled(tmp_path, seed=1)
    (out / "notes.txt").write_text("mine")
    (out / "network.svg").write_text("an SVG of an earlier network")
    (out / "trees" / "achieve_gone_1.dot").write_text("a layer that is gone")
    spec = toy_spec()
    knowledge = compile_records(spec, toy_records(3000, seed=2))
    written = write_outputs(spec, knowledge, out, warn=lambda m: None, dot=NO_DOT)
    assert all(p.exists() and p.parent.is_relative_to(out) for p in written)
    assert (out / "notes.txt").read_text() == "mine"
    assert not (out / "network.svg").exists()  # no dot: an old SVG would contradict the new .dot
    assert not (out / "trees" / "achieve_gone_1.dot").exists()
    assert read_knowledge(out)[0]["transitions"] == 3000
    names = {str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()}
    assert names == {str(p.relative_to(out)) for p in written} | {"notes.txt"}


def test_a_folder_left_part_way_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = _compiled(tmp_path, seed=1)
    (out / INCOMPLETE).write_text("")
    with pytest.raises(ReflexcError, match="stopped part-way"):
        read_knowledge(out)
    assert main(["emit", str(out)]) == 1
    err = capsys.readouterr().err
    assert "stopped part-way" in err and "Traceback" not in err


def test_updating_folder_moves_nothing_on_error(tmp_path: Path) -> None:
    (tmp_path / "a.txt").write_text("old")
    with pytest.raises(ValueError):
        with updating_folder(tmp_path) as stage:
            (stage / "a.txt").write_text("new")
            raise ValueError
    assert _snapshot(tmp_path) == {"a.txt": b"old"}
    with updating_folder(tmp_path) as stage:
        (stage / "sub").mkdir()
        (stage / "sub" / "b.txt").write_text("b")
        (stage / "a.txt").write_text("new")
    assert _snapshot(tmp_path) == {"a.txt": b"new", "sub/b.txt": b"b"}


def test_an_output_path_that_is_a_file_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = _compiled(tmp_path, seed=1)
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["emit", str(out), "-o", str(blocker)]) == 1
    err = capsys.readouterr().err
    assert "not a directory" in err and "Traceback" not in err


def test_evaluate_refuses_a_controller_left_part_way(tmp_path: Path) -> None:
    from reflexc.runs.evaluate import load_controller

    out = _compiled(tmp_path, seed=1)
    assert load_controller(out).decide is not None
    (out / INCOMPLETE).write_text("")
    with pytest.raises(ReflexcError, match="stopped part-way"):
        load_controller(out)


def test_a_target_name_near_the_limit_still_gets_its_temp_file(tmp_path: Path) -> None:
    from reflexc.files import write_text_atomic

    target = tmp_path / ("n" * 240 + ".jsonl")
    write_text_atomic(target, "x\n")
    assert target.read_text() == "x\n" and [p.name for p in tmp_path.iterdir()] == [target.name]
