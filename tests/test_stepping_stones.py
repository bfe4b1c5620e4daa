"""Learning a task whose later stages random movements never reach (the door-key grid,
specs/doorkey.rfx): the chain's conditions that the pursuit of a subgoal makes hold, and the
stepping stones `reflexc learn` explores from while its chain is incomplete."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from reflexc.ir import EQ, Literal, Pattern
from reflexc.logs.jsonl import Quantizer
from reflexc.pipeline import compile_records
from reflexc.robots.collect import collect
from reflexc.runs.learn import learn
from reflexc.spec import load_spec
from reflexc.spec.model import Spec

SPEC_PATH = Path(__file__).resolve().parent.parent / "specs" / "doorkey.rfx"


@pytest.fixture(scope="module")
def spec() -> Spec:
    return load_spec(SPEC_PATH)


def test_a_condition_the_pursuit_of_a_subgoal_makes_hold_needs_no_layer(spec: Spec) -> None:
    # Taking the key: the key is ahead only while it is not held, so "key ahead" needs
    # carrying=0, which nothing restores (the key is never put down). While the chain pursues
    # carrying=1, carrying=0 holds: it is a condition, not a subgoal, and the chain is complete.
    quantize = Quantizer(spec.sensors_ir()).transition
    records = [quantize(t) for t in collect(spec, 3000, 1)]
    goal = Pattern((Literal("carrying", EQ, (1,)),))
    knowledge = compile_records(dataclasses.replace(spec, goal=goal), records, escape=False)
    chain = knowledge.chain
    assert chain.complete and not chain.missing
    assert "carrying=0" not in [str(step.literal) for step in chain.steps]
    assert any("carrying=0 needs no layer: it holds while carrying=1 is pursued" in p for p in chain.problems)
    key_ahead = next(step for step in chain.steps if str(step.literal) == "front=2")
    assert "carrying=0" in str(key_ahead.condition)


def test_learn_explores_from_a_stepping_stone_where_random_movements_never_reach(spec: Spec) -> None:
    # 1,500 random movements never reach the goal square; the loop drives to the least
    # visited goal-sensor value it can reach and explores from there. On this seed, without
    # the stepping stones the chain is still incomplete at 1,500 transitions.
    at_random = list(collect(spec, 1500, 2))
    raw, knowledge, rounds = learn(spec, 1500, 2, random_first=400, round_size=100, strategy="directed")
    assert not any(t.after["at_goal"] for t in at_random)
    door_open = sum(t.after["door_open"] == 1 for t in raw)
    assert door_open > 5 * max(1, sum(t.after["door_open"] == 1 for t in at_random))
    assert knowledge.complete and any(r.solved for r in rounds)
    # each round says the stone it explored from (the console's progress line shows it)
    stones = [r.stone for r in rounds if r.stone]
    assert stones and set(stones) <= {"carrying=1", "door_open=1"}
    assert not any(r.stone for r in rounds if r.complete)


def test_exploring_beyond_a_partial_chain_does_not_count_toward_the_check(spec: Spec) -> None:
    # Seed 4's chain is first complete at 1,400 transitions. Counted from the first movement,
    # the outcome table froze at 1,500 on movements made exploring, and the knowledge at work
    # contradicted it (the key ahead after a left turn, the goal square) on 32% of its checked
    # movements: the healthy robot's data were discarded at 1,873. The exploring movements do
    # not count toward check_from, so the table is learned from the robot at work.
    raw, knowledge, rounds = learn(spec, 3000, 4, random_first=400, round_size=100, strategy="directed")
    assert not [r.event for r in rounds if r.event]
    assert len(raw) == 3000 and knowledge.complete
    assert sum(r.checked for r in rounds) >= 100  # the check ran, on the table learned at work
    assert sum(r.solved for r in rounds[-5:]) >= 10


def test_where_the_spec_marks_no_goal_sensor_every_sensor_offers_stepping_stones(spec: Spec) -> None:
    # The same robot with no sensor marked `goal` but the goal's own: the stones are then the
    # values of every sensor that is not a history sensor and not in the goal.
    unmarked = dataclasses.replace(
        spec,
        sensors=tuple(dataclasses.replace(s, goal=s.name == "at_goal") for s in spec.sensors),
    )
    raw, knowledge, _ = learn(unmarked, 1000, 2, random_first=400, round_size=100, strategy="directed")
    assert knowledge.complete
    assert sum(t.after["door_open"] == 1 for t in raw) > 50


def test_once_at_a_stone_the_robot_seeks_the_value_least_seen_there(spec: Spec) -> None:
    # Seed 4 takes the key in its first random problem; random movements from the key then
    # wander beside it, and without the rule the door is never opened by 1,000 transitions (nor
    # the chain complete). Once at the stone the robot seeks, with the stone held, the value
    # another sensor started from least often there: the key ahead, whose knowledge follows
    # the target, by then the door. The door is opened within a round of it.
    raw, knowledge, rounds = learn(spec, 1000, 4, random_first=400, round_size=100, strategy="directed")
    assert knowledge.complete
    sought = [r.within for r in rounds if r.within]
    assert sought and all(r.stone for r in rounds if r.within)
    opened = next(i for i, t in enumerate(raw) if t.after["door_open"] == 1)
    assert opened < 500


def test_a_value_sought_at_a_stone_and_not_reached_gives_way_to_another(spec: Spec) -> None:
    # Seed 7 holds the key for several rounds before the chain is complete: the movements spent
    # seeking a value count as visits to it, so each round at the stone seeks another.
    _, knowledge, rounds = learn(spec, 1000, 7, random_first=400, round_size=100, strategy="directed")
    assert knowledge.complete
    at_key = [r.within for r in rounds if r.stone == "carrying=1" and r.within]
    assert len(at_key) > 1 and len(set(at_key)) == len(at_key)
