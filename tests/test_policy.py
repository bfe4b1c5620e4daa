"""The policy planner: the learned outcome model, value iteration on it, and the policy as layers."""

from __future__ import annotations

import dataclasses
import random
import types

import pytest

from reflexc.emit import emit_python
from reflexc.ir import EQ, NE, Literal, Pattern, Record
from reflexc.learn.model import learn_model
from reflexc.pipeline import compile_records, verify_knowledge
from reflexc.plan.executor import Executor
from reflexc.spec.model import (
    BOOL,
    DISCRETE,
    HIGH,
    LOW,
    Action,
    Given,
    KnownTransition,
    Parameters,
    Sensor,
    Spec,
)
from tests.toy import step, toy_records, toy_spec


def test_the_changed_sensors_own_value_is_a_condition_of_its_change() -> None:
    # TL brings the angle to 0 from "+" and never from "-": a split on the angle itself.
    model = learn_model(toy_spec(), toy_records(3000, seed=1))
    from_plus = dict(model.outcomes("TL", (0, "+", "+")))
    from_minus = dict(model.outcomes("TL", (0, "-", "+")))
    assert from_plus[(0, "0", "+")] > 0.8
    assert (0, "0", "+") not in from_minus and from_minus[(0, "-", "+")] > 0.95


def test_a_state_outside_what_a_leaf_saw_is_predicted_by_the_broader_node() -> None:
    # MF reaches distance 0 when the angle is 0 and nothing bumps; MF from a bumped robot was
    # never logged with the angle at 0, so the bumped-and-aligned state backs off.
    records = [r for r in toy_records(3000, seed=1) if not (r.action == "MF" and r.before[1:3] == (1, "0"))]
    model = learn_model(toy_spec(), records)
    bumped_aligned = dict(model.outcomes("MF", (1, "0", "+")))
    bumped_off = dict(model.outcomes("MF", (1, "+", "+")))
    assert bumped_off.get((1, "+", "0"), 0.0) == 0.0  # seen: a bumped robot does not move
    assert bumped_aligned.get((1, "0", "0"), 0.0) > 0.0  # never seen: the broader node speaks


def _dial_spec() -> Spec:
    """A dial of four settings that STEP advances, and a lamp nothing changes."""
    return Spec(
        name="dial",
        description="advance a dial",
        sensors=(
            Sensor("dial", DISCRETE, (0, 1, 2, 3), index=0, goal=True),
            Sensor("lamp", BOOL, (0, 1), index=1),
        ),
        actions=(Action("STEP", LOW),),
        events=(),
        goal=Pattern((Literal("dial", EQ, (3,)),)),
        parameters=Parameters({}),
    )


def test_a_value_few_or_no_movements_started_from_is_predicted_from_its_own_rows() -> None:
    # STEP advances the dial from 0 and from 1 (20 times each), and from 2 it was seen twice,
    # staying both times: fewer rows than a branch needs (model_min_rows, 3). Rows that
    # started from 0 or 1 are no evidence of what STEP does from 2 or from 3 (never tried):
    # the model once answered both from the node of every row, "advances", half the time.
    records = [Record((v, lamp), "STEP", (v + 1, lamp)) for v in (0, 1) for lamp in (0, 1) for _ in range(10)]
    records += [Record((2, 0), "STEP", (2, 0)), Record((2, 1), "STEP", (2, 1))]
    model = learn_model(_dial_spec(), records)
    assert dict(model.outcomes("STEP", (0, 0)))[(1, 0)] > 0.9
    assert dict(model.outcomes("STEP", (2, 0))) == {(2, 0): 1.0}
    assert dict(model.outcomes("STEP", (3, 1))) == {(3, 1): 1.0}


def _long_dial() -> tuple[Spec, list[Record]]:
    """A dial of 16 settings that STEP advances one at a time, and JUMP, tried 25 times from
    0, that reached the last setting twice (8%) and otherwise did nothing."""
    spec = dataclasses.replace(
        _dial_spec(),
        sensors=(
            Sensor("dial", DISCRETE, tuple(range(16)), index=0, goal=True),
            Sensor("lamp", BOOL, (0, 1), index=1),
        ),
        actions=(Action("STEP", LOW), Action("JUMP", LOW)),
        goal=Pattern((Literal("dial", EQ, (15,)),)),
        parameters=Parameters({"planner": "policy"}),
    )
    records = [Record((v, 0), "STEP", (v + 1, 0)) for v in range(15) for _ in range(10)]
    records += [Record((0, 0), "JUMP", (15 if i < 2 else 0, 0)) for i in range(25)]
    return spec, records


def test_an_action_that_likely_does_nothing_is_not_planned() -> None:
    # From 0, JUMP's expected cost (about 13 tries for its 8%) is below STEP's 15 movements,
    # but its likely outcome is "nothing changes": planned, it is a cycle verify reports.
    spec, records = _long_dial()
    model = learn_model(spec, records)
    assert dict(model.outcomes("JUMP", (0, 0)))[(15, 0)] > 0.05
    knowledge = compile_records(spec, records)
    assert knowledge.complete
    assert Executor(knowledge.network).decide_state((0, 0)).action == "STEP"
    checked = verify_knowledge(spec, knowledge, records).model
    assert checked is not None and checked.traps == ()


def test_the_network_issues_the_policy_in_every_state_and_reaches_the_goal() -> None:
    spec = toy_spec(planner="policy")
    records = toy_records(3000, seed=1)
    knowledge = compile_records(spec, records)
    assert knowledge.policy is not None and knowledge.complete
    assert knowledge.policy.solved == knowledge.policy.states - knowledge.policy.goal_states
    executor = Executor(knowledge.network)
    rng = random.Random(7)
    solved = 0
    for _ in range(200):
        state: tuple = (0, rng.choice((0, 1)), rng.choice(("-", "0", "+")), "+")
        for _ in range(30):
            action = executor.decide_state(state).action
            if action is None:
                break
            state = step(state, action, rng)
        solved += state[3] == "0"
    assert solved == 200


def test_the_emitted_module_decides_as_the_executor_for_a_policy_network() -> None:
    knowledge = compile_records(toy_spec(planner="policy"), toy_records(2000, seed=2))
    module = types.ModuleType("policy_controller")
    exec(compile(emit_python(knowledge.network), "controller.py", "exec"), module.__dict__)
    executor = Executor(knowledge.network)
    for bump in (0, 1):
        for angle in (-0.5, 0.0, 0.5):
            for distance in (0.2, 2.0):
                readings = {"prev": 0, "bump": bump, "angle": angle, "distance": distance}
                assert module.decide(readings) == executor.decide(readings)


def test_a_high_level_action_acts_only_where_its_known_pre_holds() -> None:
    # UNBUMP is known to clear the bump, and only when the robot is bumped.
    base = toy_spec()
    unbump = Action(
        "UNBUMP",
        HIGH,
        transition=KnownTransition(
            Pattern((Literal("bump", EQ, (1,)),)), Pattern((Literal("bump", EQ, (0,)),))
        ),
    )
    spec = type(base)(**{**base.__dict__, "actions": base.actions + (unbump,)})
    model = learn_model(spec, toy_records(2000, seed=1))
    assert model.applicable("UNBUMP", (1, "+", "+")) and not model.applicable("UNBUMP", (0, "+", "+"))
    assert dict(model.outcomes("UNBUMP", (1, "+", "+"))) == {(0, "+", "+"): 1.0}


def test_same_records_same_policy_network() -> None:
    records = toy_records(2000, seed=3)
    a = compile_records(toy_spec(planner="policy"), records).network
    b = compile_records(toy_spec(planner="policy"), list(records)).network
    assert emit_python(a) == emit_python(b)


def test_with_no_way_to_the_goal_the_policy_is_incomplete() -> None:
    # Never driving forward, the data cannot show how the distance becomes 0.
    records = [r for r in toy_records(2000, seed=1) if r.action != "MF"]
    records = [Record(r.before, r.action, r.after, r.episode, r.step) for r in records]
    knowledge = compile_records(toy_spec(planner="policy"), records)
    assert knowledge.policy is not None and not knowledge.complete
    assert knowledge.policy.solved == 0


@pytest.mark.parametrize("planner", ["chain", "policy"])
def test_both_planners_stand_side_by_side(planner: str) -> None:
    knowledge = compile_records(toy_spec(planner=planner), toy_records(3000, seed=1))
    assert knowledge.network.metadata["planner"] == planner
    assert (knowledge.policy is not None) == (planner == "policy")


def test_on_the_gripper_verify_flags_the_chain_and_the_policy_solves_it() -> None:
    # The gripper needs the jaw open to grasp and closed to carry, the lift down, up and down
    # again: no one condition per layer serves, and the chain's network circles CLOSE/OPEN.
    from reflexc.pipeline import compile_raw, verify_raw
    from reflexc.robots.collect import collect
    from reflexc.runs.curve import eval_seeds, learned_score
    from reflexc.spec import load_spec

    spec = load_spec("specs/gripper.rfx")
    raw = list(collect(spec, 3000, 1))
    chain_spec = dataclasses.replace(
        spec,
        parameters=dataclasses.replace(
            spec.parameters, values={**spec.parameters.values, "planner": "chain"}
        ),
    )
    chain = compile_raw(chain_spec, raw)
    checked = verify_raw(chain_spec, chain, raw)
    assert checked.model is not None and checked.model.traps and checked.conflicts
    policy = compile_raw(spec, raw)
    assert policy.policy is not None
    checked = verify_raw(spec, policy, raw)
    assert checked.model is not None and checked.model.entered_reach >= 0.9 * checked.model.entered
    seeds = eval_seeds(1, 40)
    assert learned_score(chain_spec, chain, seeds).solved == 0
    assert learned_score(spec, policy, seeds).solved >= 38


def test_movements_that_end_on_the_robots_time_limit_are_checked_too() -> None:
    # With the rail swapped, the carriage drives away from the target until the robot's time
    # limit ends the movement with no reading changed: the controller hears it and checks it.
    from reflexc.ir import quantize_readings
    from reflexc.pipeline import compile_raw
    from reflexc.robots.collect import collect
    from reflexc.robots.interface import TIME
    from reflexc.robots.registry import open_robot
    from reflexc.runs.evaluate import ModulePolicy, emitted_controller, run_episode
    from reflexc.spec import load_spec

    spec = load_spec("specs/gripper.rfx")
    knowledge = compile_raw(spec, list(collect(spec, 3000, 1)))
    sensors = spec.sensors_ir()
    moving = [i for i, s in enumerate(sensors) if not s.history]
    checks = {}
    timed_out = 0  # movements the time limit ended with no reading changed that a movement ends on
    for told in (True, False):
        with emitted_controller(knowledge.network) as module:
            policy = ModulePolicy(module)
            if not told:
                policy.ended = lambda how: None  # type: ignore[method-assign]  # a robot that never says
            sim = open_robot(spec, fault="swapped_rail")
            execute = sim.execute

            def counted(action, execute=execute, told=told):  # type: ignore[no-untyped-def]
                nonlocal timed_out
                result = execute(action)
                before = quantize_readings(sensors, result.before)
                after = quantize_readings(sensors, result.after)
                if told and result.ended == TIME and all(before[i] == after[i] for i in moving):
                    timed_out += 1
                return result

            sim.execute = counted  # type: ignore[method-assign]
            for seed in range(5):
                run_episode(spec, sim, policy, 1000 + seed)
            checks[told] = policy.controller.checks
    # The same movements either way (checks do not change decisions); those the time limit
    # ended with nothing changed are checked only when the robot says so, each but the last
    # movement of a problem (the controller is not called again to see it end).
    assert timed_out > 100
    assert timed_out - 5 <= checks[True] - checks[False] <= timed_out


# ---- Invariants the designer gives: outcomes and states they rule out ----


def _ruled_out(planner: str = "chain") -> tuple[Spec, list[Record]]:
    """The toy robot whose designer says it never bumps while the target is to the "+" side
    (untrue of the toy, so the data alone would show it), and its records without MF from an
    unbumped robot facing "+": what MF does there is the trees' guess."""
    spec = dataclasses.replace(
        toy_spec(planner=planner),
        givens=(Given("invariant", Pattern((Literal("angle", EQ, ("+",)),)), Literal("bump", NE, (1,))),),
    )
    records = [r for r in toy_records(3000, seed=1) if not (r.action == "MF" and r.before[1:3] == (0, "+"))]
    return spec, records


def test_an_invariant_that_rules_a_value_out_leaves_out_the_guesses_that_break_it() -> None:
    spec, records = _ruled_out()
    guessed = dict(learn_model(toy_spec(), records).outcomes("MF", (0, "+", "+")))
    assert guessed.get((1, "+", "+"), 0.0) > 0.1  # without the given, the trees guess a bump
    ruled = dict(learn_model(spec, records).outcomes("MF", (0, "+", "+")))
    assert ruled and all(after[0] == 0 for after in ruled)
    assert sum(ruled.values()) == pytest.approx(1.0)


def test_a_state_an_invariant_rules_out_is_planned_over_and_checked_by_no_one() -> None:
    spec, records = _ruled_out("policy")
    model = learn_model(spec, records)
    assert (
        not model.possible((1, "+", "+")) and model.possible((1, "-", "+")) and model.possible((0, "+", "+"))
    )
    knowledge = compile_records(spec, records)
    assert knowledge.policy is not None
    assert knowledge.policy.states == 2 * 3 * 2 - 2  # bump 1 with the angle "+": two distances
    checked = verify_knowledge(spec, knowledge, records)
    assert checked.model is not None
    everything = verify_knowledge(toy_spec(planner="policy"), knowledge, records).model
    # bump 1, the angle "+", the distance "+" (the goal's aside), with each of prev's five values
    assert everything is not None and checked.model.states == everything.states - 5
