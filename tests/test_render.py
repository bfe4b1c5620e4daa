"""Episode pictures (reflexc.runs.render) and the `render-run` command: files, determinism, elements."""

from __future__ import annotations

import argparse
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import matplotlib.image
import pytest
from matplotlib.figure import Figure

from reflexc.cli.evaluate import add_commands
from reflexc.errors import ReflexcError
from reflexc.robots.collect import EVAL_STREAM, problem_seed
from reflexc.runs.evaluate import random_policy
from reflexc.runs.render import (
    LABELS,
    draw_episode,
    outcome_text,
    record_episode,
    render_episode,
    render_side_by_side,
)
from tests.sim_helpers import ROVER_RFX, rover_spec_for_tests

SPEC = rover_spec_for_tests()
# Problem 0 of `reflexc evaluate --seed 1` under the random controller: it touches unknown
# obstacles, writes marks and plans paths, so every kind of element appears.
SEED = problem_seed(EVAL_STREAM, 1, 0)


@pytest.fixture(scope="module")
def episode():  # type: ignore[no-untyped-def]
    recorded = record_episode(SPEC, random_policy(SPEC, 1), SEED)
    _, trajectory, marks, ep = recorded
    assert {m.kind for m in marks} == {"touch", "subgoal"}
    assert len(trajectory) == ep.movements + 1  # the start pose, then one per low-level action
    return recorded


def test_record_episode_keeps_the_problem_it_ran(episode) -> None:  # type: ignore[no-untyped-def]
    problem, _, _, ep = episode
    assert problem.seed == SEED and ep.seed == SEED


def test_draw_episode_shows_every_element_once_in_the_legend(episode) -> None:  # type: ignore[no-untyped-def]
    problem, trajectory, marks, _ = episode
    fig = Figure()
    ax = fig.add_subplot()
    draw_episode(ax, problem, trajectory, marks, title="t")
    legend = ax.get_legend()
    assert legend is not None
    assert [t.get_text() for t in legend.get_texts()] == list(LABELS)
    by_gid: dict[str, Any] = {str(a.get_gid()): a for a in ax.get_children() if a.get_gid()}
    assert by_gid["known-obstacle-0"].get_fill() and not by_gid["known-obstacle-0"].get_hatch()
    assert not by_gid["unknown-obstacle-0"].get_fill() and by_gid["unknown-obstacle-0"].get_hatch()
    assert by_gid["trajectory"].get_linestyle() == "-"
    assert by_gid["plan-0"].get_linestyle() == ":"
    n_touch = sum(m.kind == "touch" for m in marks)
    n_sub = sum(m.kind == "subgoal" for m in marks)
    assert sum(g.startswith("touch-mark-") for g in by_gid) == n_touch
    assert sum(g.startswith("subgoal-") for g in by_gid) == n_sub
    xs, ys = by_gid["trajectory"].get_data()
    assert list(zip(xs, ys)) == [(p[0], p[1]) for p in trajectory]
    assert ax.get_title() == "t"


def test_svg_is_valid_deterministic_and_names_its_elements(episode, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    problem, trajectory, marks, _ = episode
    a, b = tmp_path / "a.svg", tmp_path / "b.svg"
    render_episode(problem, trajectory, marks, a, title="random")
    render_episode(problem, trajectory, marks, b, title="random")
    assert a.read_bytes() == b.read_bytes()
    root = ET.fromstring(a.read_bytes())
    assert root.tag.endswith("svg")
    ids = {el.get("id") for el in root.iter()}
    for gid in ("walls", "known-obstacle-0", "unknown-obstacle-0", "touch-mark-0", "plan-0", "subgoal-0"):
        assert gid in ids
    for gid in ("trajectory", "start", "end", "ball", "goal"):
        assert gid in ids
    text = a.read_text()
    assert all(f">{label}</text>" in text for label in LABELS)  # the legend, as text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.svg", "b.svg"]  # no temp files left


def test_png_is_valid_and_deterministic(episode, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    problem, trajectory, marks, _ = episode
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    render_episode(problem, trajectory, marks, a)
    render_episode(problem, trajectory, marks, b)
    data = a.read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n") and data == b.read_bytes()
    image = matplotlib.image.imread(a)
    assert image.shape[0] > 200 and image.shape[1] > 200


def test_bad_suffix_writes_nothing(episode, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    problem, trajectory, marks, _ = episode
    with pytest.raises(ReflexcError, match=r"\.svg or \.png"):
        render_episode(problem, trajectory, marks, tmp_path / "x.jpg")
    assert list(tmp_path.iterdir()) == []


def test_side_by_side_has_one_panel_each_and_one_legend(episode, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    problem, trajectory, marks, ep = episode
    out = render_side_by_side([(problem, trajectory[:10], marks[:3], "early"), episode], tmp_path / "s.svg")
    text = out.read_text()
    assert "early" in text and outcome_text(ep).split(" (")[0] in text and f"{ep.commands} commands" in text
    assert text.count('id="trajectory"') == 2
    assert text.count(f">{LABELS[-1]}</text>") == 1  # the goal's legend entry, once for the figure
    with pytest.raises(ReflexcError):
        render_side_by_side([], tmp_path / "none.svg")


def _run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    add_commands(parser.add_subparsers())
    args = parser.parse_args(argv)
    return int(args.func(args))


def test_render_run_random_repeats_the_recorded_episode(
    episode, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "run.svg"
    assert _run(["render-run", str(ROVER_RFX), "--random", "--seed", "1", "-o", str(out)]) == 0
    assert ET.fromstring(out.read_bytes()).tag.endswith("svg")
    printed = capsys.readouterr().out
    assert (
        f"uniformly random controller on problem 0 (evaluation seed 1): {outcome_text(episode[3])}" in printed
    )


def test_render_run_controller(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # A stand-in for an emitted controller: it only plans, so the episode ends in a limit cycle.
    (tmp_path / "controller.py").write_text(
        f"SENSORS = {SPEC.sensor_names!r}\ndef decide(readings):\n    return 'PP'\n"
    )
    out = tmp_path / "run.png"
    assert _run(["render-run", str(ROVER_RFX), "--controller", str(tmp_path), "-o", str(out)]) == 0
    assert out.read_bytes().startswith(b"\x89PNG")
    assert "not solved (cycle)" in capsys.readouterr().out


def test_render_run_user_errors(tmp_path: Path) -> None:
    (tmp_path / "controller.py").write_text("SENSORS = ('x',)\ndef decide(readings):\n    return None\n")
    with pytest.raises(ReflexcError, match="reads sensors x"):
        _run(["render-run", str(ROVER_RFX), "--controller", str(tmp_path), "-o", str(tmp_path / "a.svg")])
    with pytest.raises(ReflexcError, match="no controller module"):
        _run(["render-run", str(ROVER_RFX), "--controller", str(tmp_path / "none"), "-o", "a.svg"])
    with pytest.raises(ReflexcError, match=r"\.svg or \.png"):
        _run(["render-run", str(ROVER_RFX), "--random", "-o", str(tmp_path / "a.pdf")])
    assert not (tmp_path / "a.svg").exists()
