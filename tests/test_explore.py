"""The directed exploration of `reflexc learn --strategy directed` and the learner rules it relies on."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from reflexc.emit import emit_python
from reflexc.ir import EQ, Literal, Pattern, Record
from reflexc.learn.generalize import generalize
from reflexc.logs.jsonl import quantize_transition
from reflexc.pipeline import compile_raw, compile_records
from reflexc.robots.collect import TRAIN_STREAM, collect, problem_seed
from reflexc.robots.rover import RoverSim
from reflexc.runs import STRATEGIES
from reflexc.runs.learn import (
    TryCounts,
    learn,
    measure_contradictions,
    useful_actions,
)
from reflexc.spec import load_spec
from reflexc.spec.model import LOW, Given
from tests.toy import toy_records, toy_spec

ROVER = "specs/rover.rfx"


def _angle_records(tries: dict[str, tuple[int, int]]) -> list[Record]:
    """Per action, (tries, successes) of turning the toy robot's angle from + to 0."""
    records = []
    for action, (n, ok) in tries.items():
        for i in range(n):
            after = "0" if i < ok else "+"
            records.append(Record((0, 0, "+", "+"), action, (1, 0, after, "+")))
    return records


def _operator(spec, records, name):  # type: ignore[no-untyped-def]
    return next(op for op in generalize(spec, records).operators if op.name == name)


def test_the_designer_named_movement_wins_whatever_the_order_of_the_others():
    # TL is the commonest mover, TR the most reliable, MB the one the designer names.
    records = _angle_records({"TL": (100, 30), "MB": (100, 20), "TR": (24, 12)})
    assert _operator(toy_spec(), records, "angle=0").actions[0] == "TR"
    given = Given("achieves", Pattern(), Literal("angle", EQ, ("0",)), "MB")
    spec = replace(toy_spec(), givens=(given,))
    assert _operator(spec, records, "angle=0").actions[0] == "MB"


def test_an_action_with_too_few_positives_does_not_take_the_change_over():
    # MB made the change twice, both times when bumped: a perfect rate under bump=1.
    records = _angle_records({"TL": (40, 20)})
    records += [Record((0, 1, "+", "+"), "MB", (4, 1, "0", "+"))] * 2
    records += [Record((0, 0, "+", "+"), "MB", (4, 0, "+", "+"))] * 30
    op = _operator(toy_spec(), records, "angle=0")
    assert op.actions[0] == "TL"
    assert op.pre.literals == ()
    # With min_support 2 the same data let MB's conditions through: the rule is what decides.
    op = _operator(toy_spec(min_support=2), records, "angle=0")
    assert op.actions[0] == "MB"
    assert [str(lit) for lit in op.pre.literals] == ["bump=1"]


def test_operators_can_come_from_some_records_and_everything_else_from_all():
    spec = toy_spec()
    records = toy_records(2000, seed=4)
    few = records[:300]
    knowledge = compile_records(spec, records, operators_from=few)
    assert knowledge.generalization == generalize(spec, few)
    assert knowledge.generalization != generalize(spec, records)
    assert knowledge.transitions == len(records)
    tried = sum(layer.tree.training_rows for layer in knowledge.network.layers if layer.tree is not None)
    alone = compile_records(spec, few)
    assert tried > sum(layer.tree.training_rows for layer in alone.network.layers if layer.tree is not None)


def test_useful_actions_leave_out_high_level_actions_that_would_do_nothing():
    spec = load_spec(ROVER)
    useful = useful_actions(spec)
    low = [a.name for a in spec.actions if a.level == LOW]
    far = {"prev_move": 0, "tactile": 0, "ball_carried": 1, "target_reachable": 1, "map_updated": 0}
    far |= {"target_angle": 0.5, "target_distance": 2.0, "rotate_free": 0, "at_goal": 1}
    assert useful(far) == low + ["PP"]  # PB needs the ball at hand, WO a touch not on the map
    at_ball = far | {"target_distance": 0.05, "target_reachable": 0, "map_updated": 1}
    assert useful(at_ball) == low + ["WO", "PB"]


def test_collect_with_choices_makes_only_those_moves():
    spec = load_spec(ROVER)
    useful = useful_actions(spec)
    plain = list(collect(spec, 200, seed=3))
    assert any(t.action not in useful(t.before) for t in plain)  # the paper's random moves waste some
    chosen = list(collect(spec, 200, seed=3, choices=useful))
    assert len(chosen) == 200
    assert all(t.action in useful(t.before) for t in chosen)


def test_try_counts_ask_for_the_least_tried_actions_until_each_has_enough():
    spec = toy_spec()
    network = compile_records(spec, toy_records(3000, seed=1)).network
    layer = next(layer for layer in network.layers if str(layer.subgoal) == "bump=0")
    assert layer.tree is not None
    counts = TryCounts(spec, network)
    bumped = (0, 1, "+", "+")
    assert counts.least_tried(layer, bumped, 2) == ["TL", "TR", "MF", "MB"]
    for action in ("TL", "TL", "MF"):
        counts.add(bumped, action)
    assert counts.least_tried(layer, bumped, 2) == ["TR", "MB"]
    counts.add((0, 0, "+", "+"), "TR")  # outside the layer's context: not a try of it
    assert counts.least_tried(layer, bumped, 2) == ["TR", "MB"]
    for action in ("TR", "MB", "MF", "TR", "MB"):
        counts.add(bumped, action)
    assert counts.least_tried(layer, bumped, 2) == []


def test_directed_learning_spends_the_budget_the_same_way_for_a_seed():
    spec = load_spec(ROVER)
    raw, knowledge, rounds = learn(spec, 300, 2, random_first=150, round_size=50, strategy="directed")
    again, _, _ = learn(spec, 300, 2, random_first=150, round_size=50, strategy="directed")
    assert len(raw) == 300 and rounds[-1].spent == 300
    assert raw == again
    useful = useful_actions(spec)
    assert all(t.action in useful(t.before) for t in raw[:150])
    loop, _, _ = learn(spec, 300, 2, random_first=150, round_size=50)
    assert loop[:150] != raw[:150]  # the loop's random phase is the paper's, unchanged
    assert loop[:150] == list(collect(spec, 150, 2))
    # The operators are those of the random phase; trees and ordering saw everything.
    sensors = spec.sensors_ir()
    first = [quantize_transition(sensors, t) for t in raw[:150]]
    assert knowledge.generalization == generalize(spec, first)
    assert knowledge.transitions == 300


def test_directed_moves_try_every_action_where_the_layers_are_pursued():
    spec = load_spec(ROVER)
    sensors = spec.sensors_ir()

    def covered(strategy: str) -> int:
        raw, knowledge, _ = learn(spec, 400, 1, random_first=200, round_size=100, strategy=strategy)
        counts = TryCounts(spec, knowledge.network)
        for t in raw:
            counts.add(quantize_transition(sensors, t).before, t.action)
        keys = {(i, v) for i, v, _ in counts.counts}
        layers = {layer.index: layer for layer in counts.layers}
        wanted = int(spec.parameters["explore_tries"])
        return sum(
            1 for i, v in keys if all(counts.counts[(i, v, a)] >= wanted for a in counts.low) and i in layers
        )

    assert covered("directed") > covered("loop")


def test_strategies_are_named_and_an_unknown_one_is_refused():
    assert set(STRATEGIES) == {"loop", "directed"}
    with pytest.raises(ValueError, match="unknown strategy 'greedy'"):
        learn(load_spec(ROVER), 10, 1, strategy="greedy")


def test_reflexc_learn_takes_the_strategy(tmp_path):
    from reflexc.cli import main

    out = tmp_path / "directed"
    argv = ["learn", ROVER, "--transitions", "300", "--random-first", "150", "--round-size", "50"]
    assert main([*argv, "--strategy", "directed", "--seed", "2", "--allow-partial", "-o", str(out)]) == 0
    raw, _, _ = learn(load_spec(ROVER), 300, 2, random_first=150, round_size=50, strategy="directed")
    lines = (out / "transitions.jsonl").read_text().splitlines()
    assert len(lines) == 1 + len(raw)  # a header, then the same movements as learn() made
    assert (out / "controller.py").exists()


def test_the_controller_threshold_comes_from_what_the_final_controller_contradicts(tmp_path):
    spec = load_spec(ROVER)
    knowledge = learn(spec, 400, 1, random_first=200, round_size=100, strategy="directed")[1]
    measured = knowledge.network.metadata["calibration"]
    assert measured["problems"] == 20 and 0 < measured["contradicted"] < measured["checked"]
    fraction = round(min(0.3, max(0.12, 3.0 * measured["episode_mean"])), 4)
    assert knowledge.network.metadata["relearn_fraction"] == fraction
    assert knowledge.network.metadata["restart_fraction"] == 0.3  # the test of all checks keeps the spec's
    source = emit_python(knowledge.network)
    assert f"RELEARN_FRACTION = {fraction}\n" in source and "RESTART_FRACTION = 0.3\n" in source
    again = learn(spec, 400, 1, random_first=200, round_size=100, strategy="directed")[1]
    assert again.network.metadata["calibration"] == measured  # deterministic for a seed
    # Without calibration problems there is no per-episode test.
    text = (
        Path(ROVER)
        .read_text(encoding="utf-8")
        .replace("    fallback = ", "    calibrate_problems = 0\n    fallback = ")
    )
    path = tmp_path / "rover.rfx"
    path.write_text(text, encoding="utf-8")
    plain = learn(load_spec(path), 400, 1, random_first=200, round_size=100, strategy="directed")[1]
    assert "relearn_fraction" not in plain.network.metadata and "calibration" not in plain.network.metadata
    assert "RELEARN_FRACTION = None\n" in emit_python(plain.network)


def test_measured_contradictions_tell_swapped_turns_from_a_healthy_rover():
    spec = load_spec(ROVER)
    knowledge = compile_raw(spec, list(collect(spec, 1500, 1)))
    seeds = [problem_seed(TRAIN_STREAM, 7, i) for i in range(4)]
    healthy = measure_contradictions(spec, knowledge, RoverSim(spec), seeds)
    swapped = RoverSim(spec)
    swapped.set_fault("swap_turns")
    faulty = measure_contradictions(spec, knowledge, swapped, seeds)
    assert healthy.problems == faulty.problems == 4
    assert healthy.episode_mean is not None and faulty.episode_mean is not None
    assert faulty.episode_mean > 2 * healthy.episode_mean
