"""Backward chaining as STRIPS requires, on hand-made operators with known answers:
regression does not inherit a condition through an operator that sets its sensor, and of
two siblings the one whose operator undoes the other's literal is achieved first."""

from __future__ import annotations

from reflexc.ir import ANY, EQ, UNCHANGED, Literal, Operator, Pattern, Record
from reflexc.plan.backward import backward_chain, threatens
from reflexc.spec.model import BOOL, LOW, Action, Sensor, Spec


def _spec() -> Spec:
    sensors = tuple(Sensor(n, BOOL, (0, 1), goal=n == "done") for n in ("done", "facing", "mapped"))
    return Spec(
        name="threats",
        description="deliver once facing the target with a fresh map",
        sensors=sensors,
        actions=(Action("turn", LOW), Action("drive", LOW), Action("plan", LOW)),
        events=(),
        goal=Pattern((Literal("done", EQ, (0,)),)),
    )


def _lit(sensor: str, value: int) -> Literal:
    return Literal(sensor, EQ, (value,))


def _op(
    name: str, effect: Literal, pre: tuple[Literal, ...], post: tuple[Literal, ...], source: str
) -> Operator:
    return Operator(name, effect, Pattern(pre), Pattern((effect, *post)), (name,), source, support=50)


# drive makes done=0 when facing=0 and mapped=0; turn makes facing=0; plan (known) makes
# mapped=0 and, as its known post says, may change the bearing (facing=*).
DRIVE = _op("drive", _lit("done", 0), (_lit("facing", 0), _lit("mapped", 0)), (), "learned")
TURN = _op("turn", _lit("facing", 0), (), (Literal("mapped", UNCHANGED),), "learned")
PLAN = _op("plan", _lit("mapped", 0), (), (Literal("facing", ANY),), "known")


def test_a_known_star_is_a_threat_and_a_learned_star_is_not() -> None:
    spec = _spec()
    assert threatens(spec, PLAN, _lit("facing", 0))
    learned_plan = _op("plan", _lit("mapped", 0), (), (Literal("facing", ANY),), "learned")
    assert not threatens(spec, learned_plan, _lit("facing", 0))
    assert not threatens(spec, TURN, _lit("mapped", 0))


def test_the_operator_that_undoes_a_sibling_is_achieved_first() -> None:
    chain = backward_chain(_spec(), [DRIVE, TURN, PLAN])
    order = [str(step.literal) for step in chain.steps]  # layer priority: nearest the goal first
    # plan may undo facing=0, so mapped=0 is achieved before facing=0: facing's layer outranks it.
    assert order == ["done=0", "facing=0", "mapped=0"]
    assert any("plan may undo facing=0" in p for p in chain.problems)


def test_a_condition_is_not_inherited_through_an_operator_that_sets_its_sensor() -> None:
    # Two siblings that undo each other: approaching ends turned away (facing=1), turning
    # steps back (near=1). Driving needs both. Whichever sibling's layer comes first below the
    # goal's, its operator sets the other's sensor, so the other literal of the drive's
    # condition is not copied into its condition (it could never hold when that layer has
    # acted), and the clash is reported.
    sensors = tuple(Sensor(n, BOOL, (0, 1), goal=n == "done") for n in ("done", "facing", "near"))
    spec = Spec(
        name="clash",
        description="deliver once near and facing",
        sensors=sensors,
        actions=(Action("drive", LOW), Action("turn", LOW), Action("approach", LOW)),
        events=(),
        goal=Pattern((Literal("done", EQ, (0,)),)),
    )
    drive = _op("drive", _lit("done", 0), (_lit("facing", 0), _lit("near", 0)), (), "learned")
    turn = _op("turn", _lit("facing", 0), (), (_lit("near", 1),), "learned")
    approach = _op("approach", _lit("near", 0), (), (_lit("facing", 1),), "learned")
    chain = backward_chain(spec, [drive, turn, approach])
    below_goal = chain.steps[1]
    other = "near=0" if str(below_goal.literal) == "facing=0" else "facing=0"
    assert other not in {str(c) for c in below_goal.condition.literals}
    assert any(
        f"{below_goal.operator.name} may undo {other}, which a layer above needs" in p for p in chain.problems
    )


# Failure class 6: `mapped` is a flag no operator makes 0. drive makes done=0 only when
# mapped=0 (a fact of this robot) or, in the second data set, about as often either way (a skew).
def _records(made_without: int, tries_without: int) -> list[Record]:
    records = []
    for i in range(60):  # mapped=0: drive makes done=0 in 40 of 60 tries
        records.append(Record((1, 0, 0), "drive", (0 if i < 40 else 1, 0, 0)))
    for i in range(tries_without):  # mapped=1
        records.append(Record((1, 0, 1), "drive", (0 if i < made_without else 1, 0, 1)))
    return records


DRIVE_MAPPED = _op("drive", _lit("done", 0), (_lit("mapped", 0),), (), "learned")


def test_a_precondition_no_operator_restores_stays_when_the_data_show_it_is_needed() -> None:
    chain = backward_chain(_spec(), [DRIVE_MAPPED], _records(0, 40))  # never made without it
    assert not chain.complete
    assert [str(lit) for lit, _ in chain.missing] == ["mapped=0"]
    assert any(p.startswith("kept mapped=0 for drive") and "40 of 60" in p for p in chain.problems)


def test_a_precondition_no_operator_restores_is_dropped_as_a_skew_when_the_data_do_not() -> None:
    for made, tries in ((3, 5), (25, 40), (0, 0)):  # too few tries to tell; as often; none
        chain = backward_chain(_spec(), [DRIVE_MAPPED], _records(made, tries))
        assert chain.complete, (made, tries)
        assert any(p.startswith("dropped mapped=0 from drive") for p in chain.problems)


def test_a_condition_its_own_movement_restores_is_judged_without_the_skews_dropped() -> None:
    # drive makes done=0 where free=0 (room) and late=0 (a flag that is rarely 0, learned by
    # chance). Driving on restores both about as often as the movements that make them, so
    # both go. Judged where late=0 holds, free=0 had 3 tries in context and would have stayed.
    sensors = tuple(Sensor(n, BOOL, (0, 1), goal=n == "done") for n in ("done", "free", "late"))
    spec = Spec(
        name="restore",
        description="drive on once there is room",
        sensors=sensors,
        actions=(Action("drive", LOW), Action("back", LOW), Action("wait", LOW)),
        events=(),
        goal=Pattern((Literal("done", EQ, (0,)),)),
    )
    drive = _op("drive", _lit("done", 0), (_lit("free", 0), _lit("late", 0)), (), "learned")
    back = _op("back", _lit("free", 0), (), (), "learned")
    wait = _op("wait", _lit("late", 0), (), (), "learned")
    records = []
    records += [Record((1, 1, 1), "drive", (1, 0 if i < 32 else 1, 1)) for i in range(40)]
    records += [Record((1, 1, 1), "back", (1, 0 if i < 18 else 1, 1)) for i in range(20)]
    records += [Record((1, 0, 1), "drive", (1, 0, 0 if i < 6 else 1)) for i in range(20)]
    records += [Record((1, 0, 1), "wait", (1, 0, 0 if i < 8 else 1)) for i in range(20)]
    records += [Record((1, 1, 0), "drive", (1, 1, 0))] * 3
    records += [Record((1, 0, 0), "drive", (0, 0, 0))] * 10
    chain = backward_chain(spec, [drive, back, wait], records)
    top = next(step for step in chain.steps if str(step.literal) == "done=0")
    assert [str(c) for c in top.condition.literals] == []
    dropped = [p for p in chain.problems if p.startswith("dropped") and "its own movement restores it" in p]
    assert [p.split(" from ")[0] for p in dropped] == ["dropped late=0", "dropped free=0"]


def test_a_need_ignored_to_break_a_cycle_leaves_the_condition_too() -> None:
    # drive needs facing=0; turn (facing=0) needs mapped=0; plan (mapped=0) needs facing=0 back.
    # No order achieves facing=0 before plan, so plan's layer does not wait for it (kept, it
    # would stop that layer wherever the robot is not facing the target already).
    sensors = tuple(Sensor(n, BOOL, (0, 1), goal=n == "done") for n in ("done", "facing", "mapped"))
    spec = Spec(
        name="loop",
        description="two subgoals that need each other",
        sensors=sensors,
        actions=(Action("drive", LOW), Action("turn", LOW), Action("plan", LOW)),
        events=(),
        goal=Pattern((Literal("done", EQ, (0,)),)),
    )
    drive = _op("drive", _lit("done", 0), (_lit("facing", 0),), (), "known")
    turn = _op("turn", _lit("facing", 0), (_lit("mapped", 0),), (), "known")
    plan = _op("plan", _lit("mapped", 0), (_lit("facing", 0),), (), "known")
    chain = backward_chain(spec, [drive, turn, plan])
    conditions = {str(step.literal): [str(c) for c in step.condition.literals] for step in chain.steps}
    assert conditions["mapped=0"] == []
    assert conditions["facing=0"] == ["mapped=0"]
    assert "cycle: mapped=0 needs facing=0, which needs it back; the need was ignored" in chain.problems
