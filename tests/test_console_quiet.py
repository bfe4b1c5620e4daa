"""The console stays quiet and honest: `check` prints only the parameters the spec sets,
tables wrap long names instead of cutting them, and a long command prints one line per stage
when its output is not a terminal."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from rich.console import Console

from reflexc.cli.check import summary_renderables
from reflexc.cli.main import main as reflexc_main
from reflexc.cli.review import network_table
from reflexc.spec import load_spec
from reflexc.spec.model import PARAMETERS
from tests.test_dot import hand_toy

ROOT = Path(__file__).resolve().parent.parent
ROVER = ROOT / "specs" / "rover.rfx"


def _text(renderables: list[object], width: int = 80) -> str:
    console = Console(file=io.StringIO(), width=width, color_system=None)
    for r in renderables:
        console.print(r)
    return console.file.getvalue()  # type: ignore[attr-defined, no-any-return]


def test_check_lists_only_the_parameters_the_spec_sets() -> None:
    spec = load_spec(ROVER)
    set_here = sorted(spec.parameters.values)
    defaults = sorted(n for n in PARAMETERS if n not in spec.parameters.values)
    assert set_here and defaults
    text = _text(summary_renderables(spec), width=200)
    assert all(f" {name} " in text for name in set_here)
    assert not any(f" {name} " in text for name in defaults)
    assert f"the other {len(defaults)} at their defaults; --all lists them" in text
    everything = _text(summary_renderables(spec, all_parameters=True), width=200)
    assert all(f" {name} " in everything for name in defaults)


def test_check_has_a_description_and_all(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        reflexc_main(["check", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "Parse and check a .rfx spec and print what it declares" in help_text and "--all" in help_text


def test_tables_wrap_long_names_instead_of_cutting_them() -> None:
    text = _text([network_table(hand_toy().network)], width=40)
    assert "…" not in text
    # The layer column, read down: every name whole.
    column = "".join(line.split("│")[2].strip() for line in text.splitlines() if line.count("│") == 6)
    assert column == "achievedistance=0achieveangle=0achievebump=0"


def test_render_run_draws_into_the_controller_folder_by_default(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("pymunk")
    pytest.importorskip("matplotlib")
    spec = load_spec(ROVER)
    build = tmp_path / "build"
    build.mkdir()
    (build / "controller.py").write_text(
        f"SENSORS = {spec.sensor_names!r}\ndef decide(readings):\n    return 'PP'\n"
    )
    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    assert reflexc_main(["render-run", str(ROVER), "--controller", str(build), "--problem", "2"]) == 0
    assert (build / "episode-2.svg").is_file()
    assert list(here.iterdir()) == []  # nothing in the current folder


def test_long_commands_print_one_line_per_stage_when_not_a_terminal(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = str(ROOT / "specs" / "thermostat.rfx")
    log, build = tmp_path / "log.jsonl", tmp_path / "build"
    assert reflexc_main(["collect", spec, "--transitions", "300", "--seed", "1", "-o", str(log)]) == 0
    assert reflexc_main(["compile", spec, "--logs", str(log), "-o", str(build), "--allow-partial"]) == 0
    capsys.readouterr()
    assert reflexc_main(["evaluate", spec, "--controller", str(build), "--problems", "2"]) == 0
    err = " ".join(capsys.readouterr().err.split())
    assert "evaluating: learned (controller.py) done on 2 problems" in err
    assert "evaluating: uniformly random done on 2 problems" in err
