"""The PDDL export: names, the translation of each operator, and plans a standard planner finds on it."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from reflexc.emit import pddl
from reflexc.emit.pddl import (
    domain_pddl,
    pddl_actions,
    predicate_names,
    problem_pddl,
)
from reflexc.errors import ReflexcError
from reflexc.ir import ANY, EQ, IN, NE, UNCHANGED, Literal, Operator, Pattern, State, Value
from reflexc.pipeline import compile_raw, compile_records, write_outputs
from reflexc.plan.backward import Chain
from reflexc.plan.network import Knowledge
from reflexc.robots.collect import collect
from reflexc.spec import load_spec
from reflexc.spec.model import DISCRETE, Sensor, Spec
from tests.toy import toy_records, toy_spec

ROVER = Path(__file__).resolve().parent.parent / "specs" / "rover.rfx"


@pytest.fixture(scope="module")
def toy() -> tuple[Spec, Knowledge]:
    spec = toy_spec()
    return spec, compile_records(spec, toy_records(600, 1))


@pytest.fixture(scope="module")
def rover() -> tuple[Spec, Knowledge]:
    spec = load_spec(str(ROVER))
    # Seed 2: a 7-step chain using all three known actions (PB, PP, WO) and the given invariant.
    knowledge = compile_raw(spec, list(collect(spec, 1500, 2)))
    assert knowledge.chain.complete
    return spec, knowledge


@pytest.fixture(params=["toy", "rover"])
def robot(request: pytest.FixtureRequest) -> tuple[Spec, Knowledge]:
    return request.getfixturevalue(request.param)  # type: ignore[no-any-return]


def lit(sensor: str, op: str, *values: object) -> Literal:
    return Literal(sensor, op, tuple(values))  # type: ignore[arg-type]


def pat(*literals: Literal) -> Pattern:
    return Pattern(tuple(literals))


# ---- names and the translation of one operator -------------------------------------------


def test_one_predicate_per_sensor_value_with_readable_names(rover: tuple[Spec, Knowledge]) -> None:
    spec, _ = rover
    names = predicate_names(spec)
    assert len(names) == sum(len(s.domain) for s in spec.sensors) == len(set(names.values()))
    assert names[("tactile", 0)] == "tactile_0"
    assert names[("tactile", -1)] == "tactile_minus1"
    assert names[("target_angle", "+")] == "target_angle_plus"
    assert names[("target_angle", "-")] == "target_angle_minus"
    assert names[("target_distance", "0")] == "target_distance_0"


def test_names_that_sanitize_alike_get_suffixes_and_start_with_a_letter() -> None:
    spec = Spec(
        "Odd Robot!",
        "",
        (Sensor("Mode", DISCRETE, ("a b", "a_b", "A-B")), Sensor("2fast", DISCRETE, (0, 1))),  # type: ignore[arg-type]
        (),
        (),
        Pattern(),
    )
    names = predicate_names(spec)
    assert [names[("Mode", v)] for v in ("a b", "a_b", "A-B")] == ["mode_a_b", "mode_a_b_2", "mode_a_b_3"]
    assert names[("2fast", 0)] == "s_2fast_0"
    assert pddl.domain_name(spec) == "odd_robot"


def test_an_operator_becomes_one_action_per_allowed_value_of_its_disjunctions(
    rover: tuple[Spec, Knowledge],
) -> None:
    spec, k = rover
    op = Operator(
        "target_angle=0",
        lit("target_angle", EQ, "0"),
        pat(lit("tactile", IN, 1, 2), lit("map_updated", EQ, 0), lit("rotate_free", ANY)),
        pat(
            lit("target_angle", EQ, "0"),
            lit("target_reachable", EQ, 1),
            lit("target_distance", ANY),
            lit("at_goal", UNCHANGED),
        ),
        ("TL",),
        "learned",
        support=12,
        tries=40,
    )
    actions, skipped = pddl_actions(spec, [op])
    assert not skipped
    assert [a.name for a in actions] == [
        "learned_target_angle_0_tactile_1_from_minus",
        "learned_target_angle_0_tactile_1_from_plus",
        "learned_target_angle_0_tactile_2_from_minus",
        "learned_target_angle_0_tactile_2_from_plus",
    ]
    assert actions[0].pre == (("tactile", 1), ("map_updated", 0), ("target_angle", "-"))
    # The effect and the one consequence pinned to a value; `*` and `**` set nothing.
    assert actions[0].sets == (("target_reachable", 1), ("target_angle", "0"))
    text = domain_pddl(spec, k, [op])
    assert "; target_angle=0 (learned, by TL; 12 positives of 40 tries)" in text
    assert (
        "  (:action learned_target_angle_0_tactile_2_from_plus\n"
        "    :parameters ()\n"
        "    :precondition (and (tactile_2) (map_updated_0) (target_angle_plus))\n"
        "    :effect (and (target_reachable_1) (not (target_reachable_0)) "
        "(target_angle_0) (not (target_angle_minus)) (not (target_angle_plus))))\n"
    ) in text
    assert "target_distance" not in text.split("(:action", 1)[1]


def test_too_many_variants_drop_the_other_disjunctions_with_a_comment(
    rover: tuple[Spec, Knowledge], monkeypatch: pytest.MonkeyPatch
) -> None:
    spec, k = rover
    monkeypatch.setattr(pddl, "MAX_VARIANTS", 4)
    op = Operator(
        "target_angle=0", lit("target_angle", EQ, "0"), pat(lit("tactile", NE, 0)), pat(), ("TL",), "learned"
    )
    actions, _ = pddl_actions(spec, [op])
    assert [a.pre for a in actions] == [(("target_angle", "-"),), (("target_angle", "+"),)]
    assert "; dropped tactile in {-1, 1, 2, 3, 4, 5, 6, 7, 8}: expanding it would exceed 4 actions" in (
        domain_pddl(spec, k, [op])
    )


def test_events_and_impossible_operators_are_left_out_with_a_comment(rover: tuple[Spec, Knowledge]) -> None:
    spec, k = rover
    text = domain_pddl(spec, k)
    assert "; not exported: collision:target_reachable=1 (event): an exogenous event" in text
    assert "(:action event" not in text and "(:action collision" not in text
    never = Operator("x", lit("bump", EQ, 0), pat(lit("bump", EQ, 0)), pat(), ("MB",), "learned")
    toy = toy_spec()
    assert pddl_actions(toy, [never]) == ([], [(never, "its precondition on bump holds for no value")])


def test_a_given_invariant_is_an_action_that_needs_its_condition(rover: tuple[Spec, Knowledge]) -> None:
    spec, k = rover
    text = domain_pddl(spec, k)
    assert (
        "  (:action given_at_goal_0\n"
        "    :parameters ()\n"
        "    :precondition (and (ball_carried_0) (target_distance_0) (at_goal_1))\n"
        "    :effect (and (at_goal_0) (not (at_goal_1))))\n"
    ) in text


def test_every_action_means_what_its_operator_says(robot: tuple[Spec, Knowledge]) -> None:
    """Each action's precondition implies its operator's, the action makes the effect true from a
    state where it was false, and together the variants cover every state the operator applies in."""
    spec, k = robot
    actions, _ = pddl_actions(spec, k.generalization.operators)
    for a in actions:
        pre = dict(a.pre)
        for c in a.operator.pre.literals:
            if c.op not in (ANY, UNCHANGED):
                assert c.holds(pre[c.sensor]), (a.name, c)
        effect = a.operator.effect
        assert not effect.holds(pre[effect.sensor]) and (effect.sensor, effect.values[0]) in a.sets
    for op in k.generalization.operators:
        if op.source == "event":
            continue
        variants = [a for a in actions if a.operator is op]
        states = 1
        for s in spec.sensors:
            allowed = [v for v in s.domain if all(c.holds(v) for c in op.pre.literals if c.sensor == s.name)]
            if s.name == op.effect.sensor:
                allowed = [v for v in allowed if v != op.effect.values[0]]
            if len(allowed) < len(s.domain):
                states *= len(allowed)
        assert len(variants) == states, op.name


def test_the_export_is_deterministic_and_write_outputs_writes_it(
    toy: tuple[Spec, Knowledge], tmp_path: Path
) -> None:
    spec, k = toy
    again = compile_records(spec, toy_records(600, 1))
    assert domain_pddl(spec, k) == domain_pddl(spec, again)
    written = write_outputs(spec, k, tmp_path / "out", warn=lambda message: None)
    path = tmp_path / "out" / "domain.pddl"
    assert path in written
    assert path.read_text(encoding="utf-8") == domain_pddl(spec, k)
    assert domain_pddl(spec, k).startswith("; PDDL domain generated by reflexc ")


# ---- problems --------------------------------------------------------------------------


def test_a_problem_holds_one_atom_per_sensor_and_the_goal(toy: tuple[Spec, Knowledge]) -> None:
    spec, k = toy
    text = problem_pddl(spec, k, {"prev": 3, "bump": 1, "angle": "-", "distance": "+"})
    assert "  (:init (prev_3) (bump_1) (angle_minus) (distance_plus))\n" in text
    assert "  (:goal (and (distance_0))))\n" in text
    assert text == problem_pddl(spec, k, (3, 1, "-", "+"))


@pytest.mark.parametrize(
    ("state", "message"),
    [
        ((0, 1, "-"), "3 values for 4 sensors"),
        ((0, 2, "-", "+"), "sensor 'bump' has no value 2; its values are 0, 1"),
        ((0, True, "-", "+"), "sensor 'bump' has no value True"),
        ({"prev": 0, "bump": 1, "angle": "-"}, "no value for sensor 'distance'"),
        ({"prev": 0, "bump": 1, "angle": "-", "distance": "+", "speed": 1}, "unknown sensor 'speed'"),
    ],
)
def test_a_bad_initial_state_names_the_sensor(
    toy: tuple[Spec, Knowledge], state: State | dict[str, Value], message: str
) -> None:
    spec, k = toy
    with pytest.raises(ReflexcError, match=message.replace("(", r"\(")):
        problem_pddl(spec, k, state)


def test_a_disjunctive_goal_is_refused(toy: tuple[Spec, Knowledge]) -> None:
    spec, k = toy
    odd = Spec(spec.name, "", spec.sensors, spec.actions, (), pat(lit("angle", IN, "-", "+")))
    with pytest.raises(ReflexcError, match="goal literal angle in {-, \\+} allows 2 values"):
        problem_pddl(odd, k, (0, 0, "0", "+"))
    # `!=` on a two-valued sensor is one value: fine.
    odd = Spec(spec.name, "", spec.sensors, spec.actions, (), pat(lit("bump", NE, 1)))
    assert "(:goal (and (bump_0)))" in problem_pddl(odd, k, (0, 1, "0", "+"))


# ---- plans -----------------------------------------------------------------------------


def plan(tmp_path: Path, domain: str, problem: str) -> list[str] | None:
    """pyperplan's breadth-first search (optimal for unit-cost STRIPS): the action names, or None."""
    planner = pytest.importorskip(
        "pyperplan.planner", reason="pyperplan is a dev dependency: pip install -e '.[dev]'"
    )
    (tmp_path / "domain.pddl").write_text(domain, encoding="utf-8")
    (tmp_path / "problem.pddl").write_text(problem, encoding="utf-8")
    found = planner.search_plan(
        str(tmp_path / "domain.pddl"), str(tmp_path / "problem.pddl"), planner.SEARCHES["bfs"], None
    )
    return None if found is None else [op.name.strip("()") for op in found]


def chain_states(spec: Spec, chain: Chain, count: int, seed: int) -> list[State]:
    """The state where every chain subgoal is false, then `count` random ones. A sensor the
    chain sets no subgoal on takes the value the chain's operators need (or its first)."""
    subgoal = {s.literal.sensor: s.literal for s in chain.steps}
    needs = {c.sensor: c.values[0] for s in chain.steps for c in s.operator.pre.literals if c.op == EQ}
    rng = random.Random(seed)
    states = []
    for i in range(count + 1):
        state: list[Value] = []
        for s in spec.sensors:
            if s.name not in subgoal:
                state.append(needs.get(s.name, s.domain[0]))
            elif i == 0:
                state.append(next(v for v in s.domain if not subgoal[s.name].holds(v)))
            else:
                state.append(rng.choice(s.domain))
        states.append(tuple(state))
    return states


def steps_needed(spec: Spec, chain: Chain, state: State) -> int:
    """How many chain steps the state needs: the goal's false literals, then, through the operator
    the chain chose for each, every false literal it needs, counted once."""
    index = {name: i for i, name in enumerate(spec.sensor_names)}
    by_literal = {str(s.literal): s.operator for s in chain.steps}
    needed: set[str] = set()
    todo = [c for c in spec.goal.literals if c.op == EQ]
    while todo:
        c = todo.pop()
        if c.holds(state[index[c.sensor]]) or str(c) in needed:
            continue
        needed.add(str(c))
        todo += [p for p in by_literal[str(c)].pre.literals if p.op == EQ]
    return len(needed)


def test_the_planner_needs_exactly_the_chain_steps_the_state_needs(
    robot: tuple[Spec, Knowledge], tmp_path: Path
) -> None:
    """On the domain of the chain's own operators, pyperplan's optimal plan from a state has exactly
    `steps_needed` actions (designer-given invariants included: they are `given_` actions), and
    each is a chain operator achieving a different subgoal.

    Why this is the number to expect: a chain literal that is false and needed can only be made
    true by the one operator the chain chose for it, so every plan holds one action per needed
    literal; and as no chain operator sets a sensor but its own subgoal's (checked below), doing
    the needed steps in the chain's order, needs first, is a plan of that length. From the state
    where every chain subgoal is false that is every step of the chain. The full domain (every
    learned and known operator) offers more ways, so its plan is never longer: checked too.
    """
    spec, k = robot
    chain_ops = [s.operator for s in k.chain.steps]
    actions, skipped = pddl_actions(spec, chain_ops)
    assert not skipped and {a.operator.name for a in actions} == {op.name for op in chain_ops}
    for a in actions:
        assert [s for s, _ in a.sets] == [a.operator.effect.sensor], f"premise: {a.name} sets other sensors"
    op_of = {a.name: a.operator for a in actions}
    chain_domain = domain_pddl(spec, k, chain_ops)
    full_domain = domain_pddl(spec, k)
    states = chain_states(spec, k.chain, 12, seed=5)
    for i, state in enumerate(states):
        problem = problem_pddl(spec, k, state)
        found = plan(tmp_path, chain_domain, problem)
        assert found is not None, state
        expected = steps_needed(spec, k.chain, state)
        assert len(found) == expected, (state, found)
        achieved = [str(op_of[name].effect) for name in found]
        assert len(set(achieved)) == len(achieved)
        if i == 0:
            assert expected == len(k.chain.steps)
            assert sorted(achieved) == sorted(str(s.literal) for s in k.chain.steps)
        shortest = plan(tmp_path, full_domain, problem)
        assert shortest is not None and len(shortest) <= expected


def test_a_plan_on_the_full_domain_replays_by_the_operators_to_the_goal(
    robot: tuple[Spec, Knowledge], tmp_path: Path
) -> None:
    """The planner's plan, replayed on the operators themselves (not on the PDDL): each step's
    operator applies in the state reached so far, makes its effect true, and the goal holds at the end."""
    spec, k = robot
    actions, _ = pddl_actions(spec, k.generalization.operators)
    by_name = {a.name: a for a in actions}
    state = chain_states(spec, k.chain, 0, seed=0)[0]
    found = plan(tmp_path, domain_pddl(spec, k), problem_pddl(spec, k, state))
    assert found
    names = spec.sensor_names
    current = dict(zip(names, state))
    for name in found:
        action = by_name[name]
        before = tuple(current[n] for n in names)
        assert action.operator.pre.holds(names, before), name
        assert not action.operator.effect.holds(current[action.operator.effect.sensor])
        current.update(action.sets)
        assert action.operator.effect.holds(current[action.operator.effect.sensor])
    assert spec.goal.holds(names, tuple(current[n] for n in names))
