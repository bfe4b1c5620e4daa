"""The door-key grid robot (reflexc/robots/doorkey.py) and its spec (specs/doorkey.rfx)."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from reflexc.cli.main import main
from reflexc.errors import SimulatorError
from reflexc.ir import quantize_readings
from reflexc.robots.collect import EVAL_STREAM, problem_seed
from reflexc.robots.doorkey import (
    AHEAD,
    BEHIND,
    CLOSED_DOOR,
    KEY,
    LEFT,
    OPEN_DOOR,
    RIGHT,
    WALL,
    DoorKey,
    Problem,
)
from reflexc.robots.interface import CHANGED, GOAL, TIME
from reflexc.robots.registry import registered
from reflexc.spec import load_spec
from reflexc.spec.model import Spec
from tests.sim_helpers import random_run

SPEC_PATH = Path(__file__).resolve().parent.parent / "specs" / "doorkey.rfx"


@pytest.fixture(scope="module")
def spec() -> Spec:
    return load_spec(SPEC_PATH)


@pytest.fixture(scope="module")
def every(tmp_path_factory: pytest.TempPathFactory) -> Spec:
    """The spec with every sensor the robot reads: `room` too, which specs/doorkey.rfx leaves out."""
    text = SPEC_PATH.read_text(encoding="utf-8").replace(
        "goal sensor at_goal",
        'goal sensor room: discrete {0 = first, 1 = second} "the room"\ngoal sensor at_goal',
    )
    path = tmp_path_factory.mktemp("doorkey") / "doorkey.rfx"
    path.write_text(text, encoding="utf-8")
    return load_spec(path)


def robot(spec: Spec, fault: str | None = None, **settings: object) -> DoorKey:
    assert spec.simulator is not None
    r = DoorKey(spec, {**spec.simulator.settings, **settings})
    r.set_fault(fault)
    return r


def at(r: DoorKey, **world: object) -> dict[str, float]:
    """A problem laid out by hand on the 9 x 7 grid: the wall at column 4 with its door at row 3,
    the key at (2, 3), the goal at (6, 1), the robot at (2, 5) facing north (heading 3)."""
    fields: dict[str, object] = {
        "seed": 1,
        "width": 9,
        "height": 7,
        "wall": 4,
        "door": 3,
        "key": (2, 3),
        "goal": (6, 1),
        "start": (2, 5),
        "heading": 3,
    }
    fields.update(world)
    return r.reset(Problem(**fields))  # type: ignore[arg-type]


def test_the_spec_passes_check_and_matches_the_robot(spec: Spec, every: Spec) -> None:
    assert main(["check", str(SPEC_PATH)]) == 0
    assert registered()["doorkey"] == "reflexc.robots.doorkey:DoorKey"
    assert every.sensor_names == DoorKey.SENSORS and len(DoorKey.SENSORS) == 8
    assert spec.sensor_names == tuple(s for s in DoorKey.SENSORS if s != "room")
    assert spec.action_names == DoorKey.ACTIONS
    assert spec.simulator is not None and spec.simulator.name == DoorKey.NAME


def test_a_problem_is_drawn_from_the_seed_alone_and_never_starts_near_done(every: Spec) -> None:
    a, b = robot(every), robot(every)
    seeds = [problem_seed(EVAL_STREAM, 1, i) for i in range(200)]
    problems = [a.new_problem(s) for s in seeds]
    assert problems == [b.new_problem(s) for s in seeds]
    assert len({(p.wall, p.door, p.key, p.goal, p.start) for p in problems}) > 190
    for p in problems:
        assert 3 <= p.wall <= p.width - 4 and 1 <= p.door <= p.height - 2
        assert p.key != p.start and p.key[0] < p.wall and p.start[0] < p.wall < p.goal[0]
        readings = a.reset(p)
        assert (readings["carrying"], readings["door_open"], readings["at_goal"], readings["room"]) == (
            0,
            0,
            0,
            0,
        )
    assert random_run(a, 7, 300) == random_run(b, 7, 300)
    assert random_run(a, 7, 300) != random_run(a, 8, 300)


def test_every_reading_is_a_number_the_spec_quantizes(spec: Spec, every: Spec) -> None:
    r = robot(every)
    for m in random_run(r, 3, 400):
        for readings in (m.before, m.after):
            assert set(readings) == set(DoorKey.SENSORS)
            assert not any(isinstance(v, bool) for v in readings.values())
            assert isinstance(readings["target_distance"], float)
            quantize_readings(every.sensors_ir(), readings)
    # a spec that names fewer sensors gets those alone
    assert all(set(m.after) == set(spec.sensor_names) for m in random_run(robot(spec), 3, 50))


def test_the_way_to_the_target_turns_and_counts_as_the_robot_would_walk(spec: Spec) -> None:
    r = robot(spec)
    readings = at(r)  # the key two cells north, straight ahead
    assert (readings["target_dir"], readings["target_distance"], readings["front"]) == (AHEAD, 2.0, 0)
    assert at(r, heading=0)["target_dir"] == LEFT  # facing east, north is to the left
    assert at(r, heading=2)["target_dir"] == RIGHT
    assert at(r, heading=1)["target_dir"] == BEHIND
    at(r, heading=2)
    m = r.execute("right")  # facing north again: one quarter, one step
    assert (m.ended, m.ticks, m.after["target_dir"]) == (CHANGED, 1, AHEAD)
    m = r.execute("forward")  # one cell: the key is next, ahead
    assert (m.ended, m.ticks, m.after["front"], m.after["target_distance"]) == (CHANGED, 1, KEY, 1.0)
    m = r.execute("forward")  # the key blocks the way: the walk gets nowhere and ends at once
    assert (m.ended, m.ticks) == (TIME, 1) and m.after == {**m.before, "last_move": 3}


def test_the_key_opens_the_door_and_the_door_shuts_again(every: Spec) -> None:
    r = robot(every)
    at(r, start=(3, 3), heading=0, key=(1, 1))  # the closed door is ahead, the key far behind
    m = r.execute("toggle")  # without the key the door stays shut
    assert (m.ended, m.after["front"], m.after["door_open"]) == (TIME, CLOSED_DOOR, 0)
    at(r, start=(2, 4), heading=3)  # the key ahead
    m = r.execute("pickup")
    assert (m.after["carrying"], m.after["front"]) == (1, 0)
    # the target is the door now; the reference walks to it and faces it
    policy = r.reference()
    readings = m.after
    for _ in range(10):
        if readings["front"] == CLOSED_DOOR:
            break
        readings = r.execute(policy(readings) or "toggle").after
    assert (r.world.at, r.world.heading) == ((3, 3), 0)  # type: ignore[union-attr]
    readings = r.execute("toggle").after
    assert (readings["door_open"], readings["front"], readings["target_dir"]) == (1, OPEN_DOOR, AHEAD)
    assert readings["target_distance"] == 5.0  # the goal: through the doorway, east and north
    assert r.execute("toggle").after["door_open"] == 0  # what opens the door shuts it
    r.execute("toggle")
    m = r.execute("forward")  # into the doorway, which is the second room's
    assert (r.world.at, m.after["room"], m.after["front"]) == ((4, 3), 1, 0)  # type: ignore[union-attr]
    for _ in range(10):
        if r.solved:
            break
        m = r.execute(policy(m.after) or "toggle")
    assert m.ended == GOAL and m.after["at_goal"] == 1 and r.solved


def test_the_reference_solves_every_problem_and_random_movements_rarely_do(spec: Spec) -> None:
    r = robot(spec)
    policy = r.reference()
    rng = random.Random(5)
    solved = at_random = 0
    for i in range(60):
        problem = r.new_problem(problem_seed(EVAL_STREAM, 1, i))
        readings = r.reset(problem)
        for _ in range(r.step_budget):
            action = policy(readings)
            if action is None:
                break
            readings = r.execute(action).after
        solved += r.solved
        r.reset(problem)
        for _ in range(r.step_budget):
            if r.execute(rng.choice(r.ACTIONS)).solved:
                break
        at_random += r.solved
    assert solved == 60
    assert at_random <= 6


@pytest.mark.parametrize("fault", sorted(DoorKey.FAULTS))
def test_each_fault_changes_behaviour(spec: Spec, fault: str) -> None:
    healthy, faulty = robot(spec), robot(spec, fault)
    assert random_run(healthy, 4, 300) != random_run(faulty, 4, 300)
    if fault == "swapped_turns":
        at(faulty, heading=0)
        assert faulty.execute("right").after["target_dir"] == AHEAD  # it turned left, to the north
    if fault == "sticky_door":
        at(faulty, start=(3, 3), heading=0)
        faulty.world.carrying = True  # type: ignore[union-attr]
        assert faulty.execute("toggle").after["door_open"] == 0
        assert faulty.execute("toggle").after["door_open"] == 1


def test_bad_settings_and_faults_are_errors(spec: Spec) -> None:
    with pytest.raises(SimulatorError, match="no setting 'widht'"):
        robot(spec, widht=9)
    with pytest.raises(SimulatorError, match="7 to 16"):
        robot(spec, width=4)
    with pytest.raises(SimulatorError, match="no fault"):
        robot(spec, "dead_touch")
    with pytest.raises(SimulatorError, match="start"):
        robot(spec).step("left")
    r = robot(spec)
    assert at(r, start=(1, 1), heading=2)["front"] == WALL
