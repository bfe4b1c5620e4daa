"""The thermostat robot (reflexc/robots/thermostat.py) against its spec, specs/thermostat.rfx:
deterministic problems and movements, numeric readings, the window event as the spec states
it, movements that end on a quantized change, a reference that solves the problems, faults
that change what the robot does."""

from __future__ import annotations

import math
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

from reflexc.ir import Record, quantize_readings
from reflexc.learn.generalize import event_explains
from reflexc.robots.collect import EVAL_STREAM, TRAIN_STREAM, problem_seed
from reflexc.robots.interface import CHANGED, GOAL, TIME, Movement
from reflexc.robots.thermostat import HIGH, LOW, OFFSET, Thermostat
from reflexc.spec import load_spec
from reflexc.spec.model import Spec

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "thermostat.rfx"
# The same robot read as three bands instead of the band's two edges.
THREE_BANDS = ROOT / "examples" / "thermostat" / "three-bands.rfx"


@pytest.fixture(scope="module")
def spec() -> Spec:
    return load_spec(SPEC)


def robot(spec: Spec, fault: str | None = None, **settings: object) -> Thermostat:
    assert spec.simulator is not None
    r = Thermostat(spec, {**spec.simulator.settings, **settings})
    r.set_fault(fault)
    return r


def random_run(r: Thermostat, seed: int, movements: int) -> list[tuple[int, Movement]]:
    """Uniformly random movements over problems of the training stream, as collection makes them."""
    rng = random.Random(seed)
    out: list[tuple[int, Movement]] = []
    episode, step = -1, r.step_budget
    while len(out) < movements:
        if step >= r.step_budget or r.solved:
            episode, step = episode + 1, 0
            r.reset(r.new_problem(problem_seed(TRAIN_STREAM, seed, episode)))
        out.append((episode, r.execute(rng.choice(r.ACTIONS))))
        step += 1
    return out


def drive(r: Thermostat, seed: int, fault_free_problems: int = 40) -> list[list[Movement]]:
    """The reference policy on evaluation problems, each up to the step budget."""
    episodes = []
    for i in range(fault_free_problems):
        readings = r.reset(r.new_problem(problem_seed(EVAL_STREAM, seed, i)))
        policy = r.reference()
        moves: list[Movement] = []
        while not r.solved and len(moves) < r.step_budget:
            action = policy(readings)
            assert action is not None, "the reference stopped before the goal held"
            moves.append(r.execute(action))
            readings = moves[-1].after
        episodes.append(moves)
    return episodes


@pytest.fixture(scope="module")
def random_movements(spec: Spec) -> list[tuple[int, Movement]]:
    return random_run(robot(spec), seed=7, movements=600)


@pytest.fixture(scope="module")
def three_bands() -> Spec:
    return load_spec(THREE_BANDS)


@pytest.mark.parametrize("path", [SPEC, THREE_BANDS], ids=["edges", "three-bands"])
def test_declares_what_the_spec_uses(path: Path) -> None:
    spec = load_spec(path)
    assert Thermostat.NAME == spec.name == "thermostat"
    assert set(spec.sensor_names) <= set(Thermostat.SENSORS)
    assert set(spec.action_names) <= set(Thermostat.ACTIONS)
    assert spec.simulator is not None and spec.simulator.name == Thermostat.NAME
    assert set(spec.simulator.settings) <= set(Thermostat.SETTINGS)
    assert len(Thermostat.FAULTS) >= 2
    assert robot(spec).step_budget == spec.simulator.settings["step_budget"]


@pytest.mark.parametrize("path", [SPEC, THREE_BANDS], ids=["edges", "three-bands"])
def test_spec_passes_check(path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-m", "reflexc.cli", "check", str(path)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=60,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"{path}: ok" in done.stdout.replace("\n", "")


def test_problems_come_from_the_seed_alone(spec: Spec) -> None:
    a, b = robot(spec), robot(spec)
    seeds = [problem_seed(TRAIN_STREAM, 3, i) for i in range(30)]
    assert [a.new_problem(s) for s in seeds] == [b.new_problem(s) for s in seeds]
    assert len({a.new_problem(s) for s in seeds}) == len(seeds)
    # None starts solved, and the draws cover what the task holds: cold and hot rooms, open
    # windows, every heater level.
    problems = [a.new_problem(problem_seed(EVAL_STREAM, 1, i)) for i in range(200)]
    starts = [a.reset(p) for p in problems]
    assert not any(a.at_goal(s) for s in starts)
    assert min(p.temperature for p in problems) < 10 and max(p.temperature for p in problems) > 25
    assert {p.window for p in problems} == {0, 1} and {p.heater for p in problems} == {0, 1, 2}


def test_movements_are_deterministic(spec: Spec) -> None:
    first = random_run(robot(spec), seed=5, movements=200)
    again = random_run(robot(spec), seed=5, movements=200)
    assert first == again
    other = random_run(robot(spec), seed=6, movements=200)
    assert [m for _, m in other] != [m for _, m in first]


def test_every_reading_is_a_number(
    spec: Spec, three_bands: Spec, random_movements: list[tuple[int, Movement]]
) -> None:
    # The robot reads the sensors its spec declares, in the spec's order; the two specs
    # between them read every one of SENSORS.
    banded = random_run(robot(three_bands), seed=7, movements=200)
    assert set(spec.sensor_names) | set(three_bands.sensor_names) == set(Thermostat.SENSORS)
    for which, movements in ((spec, random_movements), (three_bands, banded)):
        sensors = which.sensors_ir()
        for _, m in movements:
            for readings in (m.before, m.after):
                assert tuple(readings) == which.sensor_names
                for name, value in readings.items():
                    assert not isinstance(value, bool) and isinstance(value, (int, float)), (name, value)
                    assert math.isfinite(value)
                    if which.sensor(name).quantization is None:
                        assert isinstance(value, int), (name, value)
                    else:
                        assert isinstance(value, float), (name, value)
                quantize_readings(sensors, readings)  # raises on a reading outside a domain
    # One thermometer, however many names it reads under.
    assert all(m.after["too_cold"] == m.after["too_hot"] for _, m in random_movements)


def test_movements_end_when_a_quantized_sensor_changes(
    spec: Spec, random_movements: list[tuple[int, Movement]]
) -> None:
    sensors = spec.sensors_ir()
    watched = [i for i, s in enumerate(sensors) if not s.history]
    endings = set()
    for _, m in random_movements:
        before, after = quantize_readings(sensors, m.before), quantize_readings(sensors, m.after)
        changed = any(before[i] != after[i] for i in watched)
        endings.add(m.ended)
        if m.ended == CHANGED:
            assert changed
        elif m.ended == TIME:
            assert not changed
            assert m.ticks == (1 if m.action == "close_window" else Thermostat.MAX_TICKS)
        else:
            assert m.ended == GOAL and spec.goal.holds(spec.sensor_names, after)
    assert endings == {CHANGED, TIME, GOAL}
    # A warm at full power waits, minute by minute, for the band to change; one that moves
    # the heater a level ends in its first minute; a new last_command alone ends nothing.
    waits = [m for _, m in random_movements if m.action == "warm" and m.before["heater"] == HIGH]
    warmed = [m for m in waits if m.ended != TIME and m.after["window_closed"] == 0]
    assert warmed and sum(m.ticks > 1 for m in warmed) >= 0.9 * len(warmed)
    assert max(m.ticks for m in warmed) > 10
    steps = [m for _, m in random_movements if m.action == "warm" and m.before["heater"] < HIGH]
    assert steps and all(m.ticks == 1 and m.after["heater"] == m.before["heater"] + 1 for m in steps)
    relabelled = [m for m in waits if m.before["last_command"] != m.after["last_command"] and m.ticks > 1]
    assert relabelled


def test_the_window_opens_as_the_spec_event_says(
    spec: Spec, random_movements: list[tuple[int, Movement]]
) -> None:
    sensors = spec.sensors_ir()
    opened = [
        (e, m)
        for e, m in random_movements
        if m.before["window_closed"] == 0 and m.after["window_closed"] == 1
    ]
    assert len(opened) >= 10
    for e, m in opened:
        record = Record(
            quantize_readings(sensors, m.before), m.action, quantize_readings(sensors, m.after), e, 0
        )
        assert event_explains(spec, record) == "window_opened"
        assert m.ended in (CHANGED, GOAL)
        # Nothing but the window and the temperature changes, unless the movement's own
        # first minute moved the heater.
        if m.ticks > 1 or m.action == "close_window":
            assert m.after["heater"] == m.before["heater"]
    # About open_chance per minute of shut window, whatever the robot is doing.
    chance = float(spec.simulator.settings["open_chance"]) if spec.simulator else 0.0
    shut_minutes = sum(m.ticks for _, m in random_movements if m.before["window_closed"] == 0)
    assert 0.7 * chance < len(opened) / shut_minutes < 1.4 * chance
    for action in ("warm", "cool"):
        minutes = sum(
            m.ticks for _, m in random_movements if m.action == action and m.before["window_closed"] == 0
        )
        during = sum(m.action == action for _, m in opened)
        assert 0.5 * chance < during / minutes < 2.0 * chance, action
    # And with no chance, no window ever opens.
    calm = random_run(robot(spec, open_chance=0.0), seed=7, movements=200)
    assert not any(m.before["window_closed"] == 0 and m.after["window_closed"] == 1 for _, m in calm)


@pytest.mark.parametrize("path", [SPEC, THREE_BANDS], ids=["edges", "three-bands"])
def test_reference_solves_nearly_every_problem(path: Path) -> None:
    episodes = drive(robot(load_spec(path)), seed=1, fault_free_problems=100)
    solved = sum(bool(moves) and moves[-1].solved for moves in episodes)
    assert solved >= 97


def test_the_random_policy_is_far_below_the_reference(spec: Spec) -> None:
    r = robot(spec)
    rng = random.Random(0)
    solved = 0
    for i in range(100):
        r.reset(r.new_problem(problem_seed(EVAL_STREAM, 1, i)))
        for _ in range(r.step_budget):
            if r.execute(rng.choice(r.ACTIONS)).solved:
                solved += 1
                break
    assert solved <= 70


@pytest.mark.parametrize("fault", sorted(Thermostat.FAULTS))
def test_each_fault_changes_behaviour(spec: Spec, fault: str) -> None:
    healthy = drive(robot(spec), seed=2)
    faulty = drive(robot(spec, fault), seed=2)
    assert faulty != healthy
    moves = [m for episode in faulty for m in episode]
    if fault == "heater_stuck_low":
        assert all(m.after["heater"] <= LOW for m in moves if m.before["heater"] <= LOW)
        assert sum(e[-1].solved for e in faulty if e) < sum(e[-1].solved for e in healthy if e)
    elif fault == "thermometer_offset":
        r, s = robot(spec), robot(spec, fault)
        problem = r.new_problem(problem_seed(EVAL_STREAM, 2, 0))
        assert s.reset(problem)["too_cold"] == pytest.approx(r.reset(problem)["too_cold"] + OFFSET)
    else:
        failed = [m for m in moves if m.action == "close_window" and m.after["window_closed"] == 1]
        assert failed
        assert all(
            m.after["window_closed"] == 0
            for e in healthy
            for m in e
            if m.action == "close_window" and m.before["window_closed"] == 1
        )


def test_an_unknown_fault_is_refused(spec: Spec) -> None:
    from reflexc.errors import SimulatorError

    with pytest.raises(SimulatorError, match="heater_stuck_low"):
        robot(spec, "no_such_fault")
