"""A Gymnasium environment as a reflexc robot (examples/frozen_lake/): the adapter's movement
loop, the end of an episode, and the whole path from `check` to `evaluate` through it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("gymnasium")

from reflexc.robots import CHANGED, GOAL, TIME  # noqa: E402
from reflexc.robots.registry import open_robot  # noqa: E402
from reflexc.spec import load_spec  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
LAKE = ROOT / "examples" / "frozen_lake" / "lake.rfx"


def test_a_movement_repeats_the_primitive_until_a_reading_changes() -> None:
    robot = open_robot(load_spec(LAKE))
    start = robot.reset(robot.new_problem(1))
    assert start == {"row": 0, "col": 0}
    left = robot.execute("left")  # into the wall: nothing changes, so the time limit ends it
    assert (left.ended, left.ticks, left.after) == (TIME, robot.MAX_TICKS, start)
    right = robot.execute("right")
    assert (right.ended, right.ticks, right.after) == (CHANGED, 1, {"row": 0, "col": 1})


def test_the_goal_ends_the_movement_and_a_hole_ends_the_episode() -> None:
    robot = open_robot(load_spec(LAKE))
    robot.reset(robot.new_problem(1))
    for action in ("down", "down", "right", "right", "down"):
        robot.execute(action)
    last = robot.execute("right")
    assert last.ended == GOAL and robot.solved
    robot.reset(robot.new_problem(2))
    robot.execute("right")
    hole = robot.execute("down")  # (1, 1) is a hole on the 4x4 map
    assert hole.after == {"row": 1, "col": 1} and not robot.solved
    after = robot.execute("right")  # the episode is over: the walker stands still
    assert (after.ended, after.ticks, after.after) == (TIME, 0, hole.after)


def test_collect_compile_and_evaluate_run_through_the_adapter(tmp_path: Path) -> None:
    def reflexc(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "reflexc.cli", *args],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=300,
        )

    log = tmp_path / "lake.jsonl"
    assert (
        reflexc("collect", str(LAKE), "--transitions", "400", "--seed", "2", "-o", str(log)).returncode == 0
    )
    assert len(log.read_text(encoding="utf-8").splitlines()) == 401  # a header and 400 movements
    done = reflexc("compile", str(LAKE), "--logs", str(log), "-o", str(tmp_path / "build"), "--allow-partial")
    assert done.returncode == 0, done.stderr
    done = reflexc(
        "evaluate", str(LAKE), "--controller", str(tmp_path / "build"), "--problems", "10", "--json"
    )
    assert done.returncode == 0, done.stderr
    assert '"controller": "learned (controller.py)"' in done.stdout
