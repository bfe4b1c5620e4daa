"""The gantry gripper robot (reflexc/robots/gripper.py) and its spec (specs/gripper.rfx)."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from reflexc.cli.main import main
from reflexc.errors import SimulatorError
from reflexc.ir import ANY, UNCHANGED, quantize_readings
from reflexc.learn.generalize import event_explains
from reflexc.logs.jsonl import RawTransition, quantize_transition
from reflexc.robots.collect import EVAL_STREAM, problem_seed
from reflexc.robots.gripper import Gripper, Problem
from reflexc.robots.interface import CHANGED, GOAL, TIME, Movement
from reflexc.spec import load_spec
from reflexc.spec.model import Spec
from tests.sim_helpers import random_run

SPEC_PATH = Path(__file__).resolve().parent.parent / "specs" / "gripper.rfx"


@pytest.fixture(scope="module")
def spec() -> Spec:
    return load_spec(SPEC_PATH)


def robot(spec: Spec, fault: str | None = None, **settings: object) -> Gripper:
    assert spec.simulator is not None
    r = Gripper(spec, {**spec.simulator.settings, **settings})
    r.set_fault(fault)
    return r


def at(r: Gripper, **world: object) -> dict[str, float]:
    """A problem laid out by hand: block at 2, pad at 7, carriage at 5, lift up, jaw closed."""
    fields: dict[str, object] = {
        "seed": 1,
        "cells": 10,
        "block": 2,
        "pad": 7,
        "carriage": 5,
        "lift": 1.0,
        "jaw": 0.0,
    }
    fields.update(world)
    return r.reset(Problem(**fields))  # type: ignore[arg-type]


def test_the_spec_passes_check_and_matches_the_robot(spec: Spec) -> None:
    assert main(["check", str(SPEC_PATH)]) == 0
    assert spec.sensor_names == Gripper.SENSORS
    assert spec.action_names == Gripper.ACTIONS
    assert spec.simulator is not None and spec.simulator.name == Gripper.NAME
    assert set(spec.simulator.settings) <= set(Gripper.SETTINGS)
    # the required shape: the jaw's two classes are both needed, and a slip event undoes holding
    assert [e.name for e in spec.events] == ["slip"]
    assert spec.sensor("jaw").domain == ("closed", "open")


def test_a_problem_is_drawn_from_the_seed_alone(spec: Spec) -> None:
    a, b = robot(spec), robot(spec)
    seeds = [problem_seed(EVAL_STREAM, 1, i) for i in range(30)]
    assert [a.new_problem(s) for s in seeds] == [b.new_problem(s) for s in seeds]
    assert len({(p.block, p.pad, p.carriage) for p in map(a.new_problem, seeds)}) > 20
    # the same problem and the same actions give the same readings, slips included
    assert random_run(a, 7, 300) == random_run(b, 7, 300)
    assert random_run(a, 7, 300) != random_run(a, 8, 300)


def test_problems_are_randomized_and_not_a_few_moves_from_done(spec: Spec) -> None:
    r = robot(spec)
    for i in range(200):
        p = r.new_problem(problem_seed(EVAL_STREAM, 3, i))
        assert len({p.block, p.pad, p.carriage}) == 3
        assert abs(p.carriage - p.block) >= 2
        assert 0 <= min(p.block, p.pad, p.carriage) and max(p.block, p.pad, p.carriage) < p.cells
        assert r.reset(p)["placed"] == 0 and r.reset(p)["holding"] == 0


def test_every_reading_is_a_number_of_the_right_kind(spec: Spec) -> None:
    r = robot(spec)
    discrete = {"last_move", "holding", "placed"}
    for m in random_run(r, 3, 400):
        for readings in (m.before, m.after):
            assert set(readings) == set(Gripper.SENSORS)
            for name, value in readings.items():
                assert not isinstance(value, bool)
                assert isinstance(value, int if name in discrete else float), (name, value)
        # every reading quantizes under the spec
        quantize_readings(spec.sensors_ir(), m.after)


def test_the_reference_solves_nearly_every_problem(spec: Spec) -> None:
    r = robot(spec)
    policy = r.reference()
    solved = 0
    for i in range(60):
        readings = r.reset(r.new_problem(problem_seed(EVAL_STREAM, 1, i)))
        for _ in range(r.step_budget):
            action = policy(readings)
            if action is None:
                break
            readings = r.execute(action).after
        solved += r.solved
    assert solved >= 58


def test_random_movements_rarely_solve_a_problem(spec: Spec) -> None:
    r = robot(spec)
    rng = random.Random(5)
    solved = 0
    for i in range(40):
        r.reset(r.new_problem(problem_seed(EVAL_STREAM, 1, i)))
        for _ in range(r.step_budget):
            if r.execute(rng.choice(r.ACTIONS)).solved:
                break
        solved += r.solved
    assert solved <= 4


def test_a_movement_ends_when_a_quantized_sensor_changes(spec: Spec) -> None:
    r = robot(spec)
    at(r)
    m = r.execute("left")  # three columns to the block: runs until the offset reads 0
    assert (m.ended, m.ticks, m.after["target_offset"]) == (CHANGED, 3, 0.0)
    m = r.execute("lower")  # closed fingers come down on the block's top and stall there
    assert (m.ended, m.ticks, m.after["lift"]) == (TIME, r.MAX_TICKS, 0.25)
    m = r.execute("open")  # two quarters to read open
    assert (m.ended, m.ticks, m.after["jaw"]) == (CHANGED, 2, 0.5)
    m = r.execute("lower")
    assert (m.ended, m.ticks, m.after["lift"]) == (CHANGED, 1, 0.0)
    m = r.execute("left")  # at the table the interlock holds the carriage: nothing changes
    assert (m.ended, m.ticks, m.after["target_offset"]) == (TIME, r.MAX_TICKS, 0.0)
    m = r.execute("close")  # the jaw closes on the block and holds it; the target is now the pad
    assert (m.ended, m.ticks) == (CHANGED, 1)
    assert (m.after["holding"], m.after["jaw"], m.after["target_offset"]) == (1, 0.4, 5.0)
    # the history sensor changed at the first step of every one of these without ending it
    assert m.before["last_move"] == 1 and m.after["last_move"] == 6


def test_setting_the_block_down_on_the_pad_solves_the_problem(spec: Spec) -> None:
    r = robot(spec, slip=0.0)
    at(r, carriage=7, block=7, pad=7, lift=0.0, jaw=0.5)
    r.execute("close")
    m = r.execute("open")
    assert m.ended == GOAL and m.after["placed"] == 1 and r.solved
    # let go of above the table, the block falls over: not placed
    at(r, carriage=2, block=2, lift=0.0, jaw=0.5)
    for action in ("close", "hoist", "right"):
        r.execute(action)
    assert r.execute("lower").after["target_offset"] == 0.0
    r.execute("hoist")
    m = r.execute("open")
    assert m.after["holding"] == 0 and m.after["placed"] == 0 and not r.solved


def test_a_slip_happens_and_is_the_spec_s_event(spec: Spec) -> None:
    r = robot(spec, slip=0.2)
    sensors = spec.sensors_ir()
    names = spec.sensor_names
    slip = spec.events[0].transition
    slips = releases = 0
    for start in range(40):
        at(r, carriage=2, block=2, pad=8, lift=0.0, jaw=0.5)
        rng = random.Random(start)
        r.execute("close")
        for step in range(12):
            before = r.slips
            m = r.execute(rng.choice(("right", "hoist", "lower", "close", "left", "open")))
            record = quantize_transition(sensors, RawTransition(start, step, m.before, m.action, m.after))
            if r.slips > before:
                slips += 1
                assert slip.pre.holds(names, record.before)
                for lit in slip.post.literals:
                    assert lit.op not in (ANY, UNCHANGED) and lit.holds(record.after[names.index(lit.sensor)])
                named = {lit.sensor for lit in slip.post.literals}
                for i, s in enumerate(sensors):
                    if not s.history and s.name not in named:
                        assert record.before[i] == record.after[i], s.name
                assert event_explains(spec, record) == "slip"
            elif m.before["holding"] == 1 and m.after["holding"] == 0:
                releases += 1  # let go with `open`: the jaw reads open, which no slip does
                assert m.action == "open" and event_explains(spec, record) is None
            if not m.after["holding"]:
                break
    assert slips >= 10 and releases >= 3


@pytest.mark.parametrize("fault", sorted(Gripper.FAULTS))
def test_each_fault_changes_behaviour(spec: Spec, fault: str) -> None:
    healthy, faulty = robot(spec), robot(spec, fault)

    def run(r: Gripper) -> list[Movement]:
        out = []
        for start in range(30):
            at(r, carriage=2, block=2, pad=8, lift=0.0, jaw=0.5, seed=start)
            out += [r.execute(a) for a in ("close", "hoist", "right", "left", "lower")]
        return out

    a, b = run(healthy), run(faulty)
    assert a != b
    if fault == "weak_grip":
        slipped = sum(m.before["holding"] > m.after["holding"] for m in b)
        assert slipped > 2 * sum(m.before["holding"] > m.after["holding"] for m in a)
    if fault == "swapped_rail":
        at(faulty)
        assert faulty.execute("right").after["target_offset"] == 0.0  # right drove it left
    if fault == "slow_lift":
        at(faulty, carriage=4)
        assert faulty.execute("lower").ticks == 8


def test_bad_settings_and_faults_are_errors(spec: Spec) -> None:
    with pytest.raises(SimulatorError, match="no setting 'slop'"):
        robot(spec, slop=0.1)
    with pytest.raises(SimulatorError, match="4 to 20"):
        robot(spec, cells=2)
    with pytest.raises(SimulatorError, match="no fault"):
        robot(spec, "dead_touch")
    with pytest.raises(SimulatorError, match="start"):
        robot(spec).step("left")
