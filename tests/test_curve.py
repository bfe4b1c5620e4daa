"""The learning curve (Fig. 14): deterministic, the same for any --jobs, resumable, and its files."""

from __future__ import annotations

import argparse
import csv
import io
import json
from pathlib import Path

import pytest
from rich.console import Console

from reflexc.cli import evaluate as curve_command
from reflexc.cli.evaluate import add_curve_arguments
from reflexc.errors import ReflexcError
from reflexc.files import write_text_atomic
from reflexc.pipeline import compile_raw
from reflexc.robots.collect import collect
from reflexc.runs import curve
from reflexc.runs.curve import (
    CSV_COLUMNS,
    Checkpoint,
    curve_csv,
    curve_json,
    curve_settings,
    learning_curve,
    plot_curve,
    read_curve,
    training_problems,
)
from tests.sim_helpers import rover_spec_for_tests

pytest.importorskip("reflexc.robots.gym_env")

EVERY, PROBLEMS = 2, 3


@pytest.fixture(scope="module")
def straight() -> list[Checkpoint]:
    return learning_curve(rover_spec_for_tests(), 1, max_problems=4, every=EVERY, problems=PROBLEMS)


def test_checkpoints_follow_the_training_stream(straight: list[Checkpoint]) -> None:
    assert [c.index for c in straight] == [1, 2]
    assert [c.training_problems for c in straight] == [2, 4]
    assert straight[0].transitions < straight[1].transitions
    for c in straight:
        for s in (c.learned, c.random, c.oracle, c.qlearning):
            assert s.problems == 3 and 0 <= s.solved <= 3
    # Random and scripted references do not depend on training; they are run once per curve.
    assert straight[0].random == straight[1].random and straight[0].oracle == straight[1].oracle


def test_random_training_is_what_collect_logs() -> None:
    spec = rover_spec_for_tests()
    stream = training_problems(spec, 5, "random", 2, lambda raw: compile_raw(spec, raw))
    _, _, raw = next(stream)
    assert raw == list(collect(spec, len(raw), 5))


def test_same_for_any_jobs_and_deterministic(straight: list[Checkpoint]) -> None:
    # A fresh run in two spawned workers: the same seed gives the same checkpoints whatever --jobs.
    assert (
        learning_curve(rover_spec_for_tests(), 1, max_problems=4, jobs=2, every=EVERY, problems=PROBLEMS)
        == straight
    )


def test_resume_keeps_finished_checkpoints(tmp_path: Path, straight: list[Checkpoint]) -> None:
    spec = rover_spec_for_tests()
    settings = curve_settings(spec, 1, EVERY, PROBLEMS, "random")
    first = learning_curve(spec, 1, max_problems=2, every=EVERY, problems=PROBLEMS)
    assert first == straight[:1]
    # Mark the kept checkpoint: were it recomputed, the mark would be gone.
    marked = Checkpoint(**{**first[0].__dict__, "layers": 99})
    path = tmp_path / "curve.json"
    write_text_atomic(path, curve_json(settings, [marked]))
    new: list[int] = []
    resumed = learning_curve(
        spec,
        1,
        max_problems=4,
        resume=path,
        on_checkpoint=lambda c, done: new.append(c.index),
        every=EVERY,
        problems=PROBLEMS,
    )
    assert new == [2]
    assert resumed == [marked, straight[1]]


def test_resume_refuses_other_settings(tmp_path: Path, straight: list[Checkpoint]) -> None:
    spec = rover_spec_for_tests()
    path = tmp_path / "curve.json"
    write_text_atomic(path, curve_json(curve_settings(spec, 2, 2, 3, "random"), straight))
    with pytest.raises(ReflexcError, match="seed 2 .now 1."):
        learning_curve(spec, 1, max_problems=4, resume=path, every=EVERY, problems=PROBLEMS)


def test_json_round_trips_and_csv_has_a_row_per_checkpoint(
    straight: list[Checkpoint], tmp_path: Path
) -> None:
    spec = rover_spec_for_tests()
    settings = curve_settings(spec, 1, 2, 3, "random")
    text = curve_json(settings, straight)
    obj = json.loads(text)
    assert obj["settings"]["every"] == 2 and len(obj["checkpoints"]) == 2
    assert obj["checkpoints"][0]["oracle"]["success_rate"] == straight[0].oracle.success_rate
    path = tmp_path / "curve.json"
    write_text_atomic(path, text)
    assert read_curve(path) == (settings, straight)
    rows = list(csv.reader(io.StringIO(curve_csv(straight))))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert [r[2] for r in rows[1:]] == [str(c.transitions) for c in straight]
    learned_solved = rows[0].index("learned_solved")
    assert [int(r[learned_solved]) for r in rows[1:]] == [c.learned.solved for c in straight]


@pytest.mark.parametrize("suffix", [".png", ".svg"])
def test_plot_is_written_with_the_same_bytes_for_the_same_curve(
    straight: list[Checkpoint], tmp_path: Path, suffix: str
) -> None:
    a = plot_curve(straight, tmp_path / f"a{suffix}")
    b = plot_curve(straight, tmp_path / f"b{suffix}")
    assert a.read_bytes() == b.read_bytes() and a.stat().st_size > 1000
    assert not list(tmp_path.glob(".*.part"))


def test_plot_refuses_other_formats(straight: list[Checkpoint], tmp_path: Path) -> None:
    with pytest.raises(ReflexcError, match=".svg or .png"):
        plot_curve(straight, tmp_path / "curve.pdf")


def _args(tmp_path: Path, **extra: object) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    parser.add_argument("--problems", type=int, default=3)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--json", action="store_true")  # as `reflexc evaluate` has it already
    add_curve_arguments(parser)
    args = parser.parse_args(["--every", "2", "--max-problems", "4", "--out", str(tmp_path / "out")])
    for k, v in extra.items():
        setattr(args, k, v)
    return args


def test_command_writes_files_and_prints_json(
    straight: list[Checkpoint],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setattr(curve, "learning_curve", lambda *a, **k: straight)
    console = Console(file=io.StringIO())
    assert curve_command.run_curve(rover_spec_for_tests(), _args(tmp_path, json=True), console) == 0
    out = tmp_path / "out"
    assert json.loads(capsys.readouterr().out) == json.loads((out / "curve.json").read_text())
    assert (out / "curve.csv").read_text() == curve_csv(straight)
    assert (out / "curve.png").stat().st_size > 1000


def test_command_interrupted_keeps_checkpoints_and_says_how_to_resume(
    straight: list[Checkpoint], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def interrupted(*a: object, on_checkpoint: curve.OnCheckpoint, **k: object) -> list[Checkpoint]:
        on_checkpoint(straight[0], straight[:1])
        raise KeyboardInterrupt

    monkeypatch.setattr(curve, "learning_curve", interrupted)
    text = io.StringIO()
    args = _args(tmp_path, spec="specs/rover.rfx")
    assert curve_command.run_curve(rover_spec_for_tests(), args, Console(file=text, width=300)) == 130
    path = tmp_path / "out" / "curve.json"
    assert read_curve(path)[1] == straight[:1]
    said = text.getvalue()
    assert "1 of 2 checkpoints kept" in said
    assert "reflexc evaluate specs/rover.rfx --problems 3 --seed 1 --every 2 --max-problems 4" in said
    assert f"--resume {path}" in said
