"""Generalization, trees, backward chaining and the executor on the toy robot with known answers."""

from __future__ import annotations

from reflexc.ir import EQ, Literal
from reflexc.learn.generalize import generalize
from reflexc.learn.trees import Row, decide_tree, learn_tree
from reflexc.pipeline import compile_records
from reflexc.plan.backward import backward_chain
from reflexc.plan.executor import Executor
from reflexc.plan.store import knowledge_to_json, load_network
from tests.toy import step, toy_records, toy_spec


def test_generalization_finds_true_preconditions_and_drops_skewed_ones():
    spec = toy_spec()
    gen = generalize(spec, toy_records(3000, seed=1))
    ops = {op.name: op for op in gen.operators}
    arrive = ops["distance=0"]
    assert {str(lit) for lit in arrive.pre.literals} == {"bump=0", "angle=0"}
    assert arrive.actions == ("MF",)
    turn = ops["angle=0"]
    assert {str(lit) for lit in turn.pre.literals} == {"bump=0"}
    assert set(turn.actions) == {"TL", "TR"}
    assert ops["bump=0"].pre.literals == ()


def test_every_kept_precondition_holds_in_most_supporting_records():
    spec = toy_spec()
    records = toy_records(2000, seed=2)
    gen = generalize(spec, records)
    names = spec.sensor_names
    for group in gen.groups:
        if group.operator is None:
            continue
        k = names.index(group.operator.effect.sensor)
        v = group.operator.effect.values[0]
        positives = [r for r in records if r.before[k] != v and r.after[k] == v]
        for lit in group.operator.pre.literals:
            j = names.index(lit.sensor)
            share = sum(lit.holds(r.before[j]) for r in positives) / len(positives)
            assert share >= 0.9, (group.name, str(lit), share)


def test_dropping_baseline_keeps_more_conditions_than_contrast():
    records = toy_records(3000, seed=3)
    contrast = {op.name: op for op in generalize(toy_spec(), records).operators}
    dropping = {op.name: op for op in generalize(toy_spec(generalizer="dropping"), records).operators}
    assert len(dropping["distance=0"].pre.literals) >= len(contrast["distance=0"].pre.literals)


def test_chain_orders_layers_goal_first_then_what_each_needs():
    spec = toy_spec()
    gen = generalize(spec, toy_records(3000, seed=1))
    chain = backward_chain(spec, gen.operators)
    assert chain.complete
    assert [str(s.literal) for s in chain.steps] == ["distance=0", "angle=0", "bump=0"]


def test_missing_subgoal_is_named():
    spec = toy_spec()
    records = [r for r in toy_records(3000, seed=1) if r.action != "MF"]
    chain = backward_chain(spec, generalize(spec, records).operators)
    assert not chain.complete
    assert [str(lit) for lit, _ in chain.missing] == ["distance=0"]


def test_learned_precondition_that_nothing_restores_is_dropped_and_reported():
    spec = toy_spec()
    records = [r for r in toy_records(3000, seed=1) if r.action != "MB"]
    chain = backward_chain(spec, generalize(spec, records).operators)
    assert chain.complete
    assert any("dropped bump=0" in p for p in chain.problems)


def test_tree_splits_on_the_feature_that_decides_the_action():
    rows = [Row((0, 0, "+", "+"), "TL", True)] * 20 + [Row((0, 0, "-", "+"), "TR", True)] * 20
    rows += [Row((0, 0, "+", "+"), "TR", False)] * 20 + [Row((0, 0, "-", "+"), "TL", False)] * 20
    features = [(0, "prev"), (1, "bump"), (2, "angle"), (3, "distance")]
    tree = learn_tree("angle=0", features, rows, max_depth=4, min_samples=5)
    assert tree.root.sensor == "angle"  # type: ignore[union-attr]
    assert tree.training_accuracy == 1.0


def test_tree_uses_previous_move_to_avoid_oscillation():
    # From angle '+', TL works, except right after a TL (the turn already overshot): then TR.
    rows = [Row((1, 0, "+", "+"), "TR", True)] * 20 + [Row((2, 0, "+", "+"), "TL", True)] * 20
    rows += [Row((1, 0, "+", "+"), "TL", False)] * 20
    features = [(0, "prev"), (1, "bump"), (2, "angle"), (3, "distance")]
    tree = learn_tree("angle=0", features, rows, max_depth=4, min_samples=5)
    assert tree.root.sensor == "prev"  # type: ignore[union-attr]


def _stall_rows(forward_stays: bool) -> list[Row]:
    # Driving forward makes the change where nothing is in the way (bump=0); where the drive is
    # blocked (bump=-1) no try makes it, and backing up moves the robot without making it either.
    rows = [Row((0, 0, "0", "+"), "MF", True)] * 20 + [Row((0, 0, "0", "+"), "MB", False)] * 20
    rows += [Row((0, -1, "0", "+"), "MF", False, stayed=forward_stays)] * 20
    rows += [Row((0, -1, "0", "+"), "MB", False)] * 20
    return rows


def test_a_leaf_with_no_success_moves_on_where_its_parents_action_goes_nowhere():
    features = [(0, "prev"), (1, "bump"), (2, "angle"), (3, "distance")]
    tree = learn_tree("distance=0", features, _stall_rows(forward_stays=True), max_depth=4, min_samples=5)
    assert tree.root.sensor == "bump"  # type: ignore[union-attr]
    assert decide_tree(tree, (0, 0, "0", "+"), features) == "MF"
    assert decide_tree(tree, (0, -1, "0", "+"), features) == "MB"  # not MF, which stays stalled


def test_a_leaf_with_no_success_keeps_its_parents_action_where_that_moves():
    features = [(0, "prev"), (1, "bump"), (2, "angle"), (3, "distance")]
    tree = learn_tree("distance=0", features, _stall_rows(forward_stays=False), max_depth=4, min_samples=5)
    assert decide_tree(tree, (0, -1, "0", "+"), features) == "MF"


def test_executor_solves_the_toy_robot_from_every_start():
    import random

    spec = toy_spec()
    knowledge = compile_records(spec, toy_records(3000, seed=1))
    ex = Executor(knowledge.network)
    rng = random.Random(0)
    for bump in (0, 1):
        for angle in ("-", "0", "+"):
            state: tuple = (0, bump, angle, "+")
            for _ in range(30):
                d = ex.decide_state(state)
                if d.goal_reached:
                    break
                assert d.action in spec.action_names
                state = step(state, d.action, rng)
            assert state[3] == "0", (bump, angle)


def test_active_layer_suppresses_the_ones_below():
    spec = toy_spec()
    ex = Executor(compile_records(spec, toy_records(3000, seed=1)).network)
    d = ex.decide_state((0, 1, "+", "+"))
    assert d.layer == "achieve bump=0" and d.action == "MB"
    d = ex.decide_state((0, 0, "+", "+"))
    assert d.layer == "achieve angle=0" and d.action == "TL"
    assert ex.decide_state((0, 0, "0", "0")).goal_reached


def test_knowledge_round_trips_through_json():
    spec = toy_spec()
    k = compile_records(spec, toy_records(1000, seed=4))
    net = load_network(knowledge_to_json(k))
    assert net == k.network
    assert Literal("distance", EQ, ("0",)) in net.goal.literals
