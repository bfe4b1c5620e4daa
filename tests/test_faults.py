"""Faults of the simulated robot, and the loop's knowledge checking that notices them."""

from __future__ import annotations

import pytest

from reflexc.errors import SimulatorError
from reflexc.logs.jsonl import RawTransition
from reflexc.robots.rover import FAULTS, RoverSim
from reflexc.runs.learn import contradicted
from reflexc.spec import load_spec

SPEC = load_spec("specs/rover.rfx")


def heading_change(fault: str | None, action: str) -> float:
    sim = RoverSim(SPEC)
    sim.set_fault(fault)
    sim.reset(3)
    before = sim.trajectory[-1][2] if sim.trajectory else None
    sim.execute(action)
    after = sim.trajectory[-1][2]
    start = sim.problem.start[2] if before is None else before
    return after - start


def test_swapped_turns_turn_the_other_way() -> None:
    assert heading_change(None, "TL") > 0
    assert heading_change("swap_turns", "TL") < 0


def test_unknown_fault_is_named() -> None:
    with pytest.raises(SimulatorError, match="unknown fault 'broken'"):
        RoverSim(SPEC).set_fault("broken")
    assert set(FAULTS) == {"swap_turns", "dead_touch", "slow_motors", "big_obstacles"}


def test_outcome_table_contradicts_what_it_never_saw() -> None:
    sensors = SPEC.sensor_names
    before = dict.fromkeys(sensors, 1)
    before.update(prev_move=0, tactile=0, target_angle=0.5, target_distance=1.0)
    after = dict(before, prev_move=1, target_angle=-0.5)
    t = RawTransition(0, 0, before, "TL", after)
    assert contradicted(SPEC, {"TL|target_angle|+": ["+", "0"]}, t) is True
    assert contradicted(SPEC, {"TL|target_angle|+": ["+", "0", "-"]}, t) is False
    assert contradicted(SPEC, {}, t) is None


def test_the_loop_notices_swapped_turns_and_starts_again() -> None:
    from dataclasses import replace

    from reflexc.runs.learn import learn
    from reflexc.spec.model import Parameters

    spec = replace(SPEC, parameters=Parameters({**SPEC.parameters.values, "check_from": 600}))
    _, _, rounds = learn(
        spec, 1500, 1, random_first=400, round_size=100, strategy="directed", fault="swap_turns", fault_at=900
    )
    restarts = [r for r in rounds if "restart" in r.event]
    assert restarts, [r.event for r in rounds if r.event]
    assert all(r.spent > 900 for r in restarts)  # never before the fault
    assert restarts[0].transitions == 0  # the data were discarded
