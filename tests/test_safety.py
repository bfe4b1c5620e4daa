"""Safety conditions (the paper's Fig. 13), on hand-made movements with known answers: a
literal joins a movement's conditions when without it the movement destroys them, and a
literal that changes nothing of the kind does not."""

from __future__ import annotations

import random

from reflexc.ir import EQ, Literal, Pattern, Quantization, Record
from reflexc.learn.generalize import generalize
from reflexc.spec.model import BOOL, CONTINUOUS, LOW, Action, Parameters, Sensor, Spec

SIGN = Quantization("sign", deadband=0.1)


def _spec(**params: object) -> Spec:
    return Spec(
        name="cramped",
        description="turn to a target where a wall beside the robot gets in the way",
        sensors=(
            Sensor("bump", BOOL, (0, 1), index=0),
            Sensor("angle", CONTINUOUS, SIGN.classes, index=1, quantization=SIGN, goal=True),
            Sensor("cramped", BOOL, (0, 1), index=2),  # 1: no room to turn in place
            Sensor("light", BOOL, (0, 1), index=3),  # changes nothing the robot does
        ),
        actions=tuple(Action(a, LOW) for a in ("TL", "TR", "MB")),
        events=(),
        goal=Pattern((Literal("angle", EQ, ("0",)),)),
        parameters=Parameters(dict(params)),  # type: ignore[arg-type]
    )


def _records(n: int, seed: int) -> list[Record]:
    """Turning moves the angle unless bumped; where it is cramped it also bumps half the time
    (and still turns). Backing off clears the bump and the cramp."""
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        bump, cramped, light = rng.choice((0, 0, 1)), rng.choice((0, 1)), rng.choice((0, 1))
        angle = rng.choice(("-", "0", "+"))
        action = rng.choice(("TL", "TR", "MB"))
        after = [bump, angle, cramped, light]
        if action == "MB":
            after[0] = after[2] = 0
        elif bump == 0:
            turn = {"TL": {"+": "0", "0": "-", "-": "-"}, "TR": {"-": "0", "0": "+", "+": "+"}}[action]
            after[1] = turn[angle]
            if cramped and rng.random() < 0.5:
                after[0] = 1
        out.append(Record((bump, angle, cramped, light), action, tuple(after)))
    return out


def _pre(spec: Spec, records: list[Record]) -> list[str]:
    ops = {op.name: op for op in generalize(spec, records).operators}
    return sorted(str(lit) for lit in ops["angle=0"].pre.literals)


def test_turning_where_it_bumps_needs_room_to_turn() -> None:
    records = _records(2000, seed=1)
    assert _pre(_spec(safety_conditions=True), records) == ["bump=0", "cramped=0"]


def test_without_safety_conditions_success_alone_does_not_show_it() -> None:
    # The turn reaches the angle as often where it is cramped: only its side effect differs.
    records = _records(2000, seed=1)
    assert _pre(_spec(safety_conditions=False), records) == ["bump=0"]


def test_a_literal_that_changes_no_loss_is_not_a_safety_condition() -> None:
    for seed in (2, 3, 4):
        assert "light=0" not in _pre(_spec(safety_conditions=True), _records(2000, seed))
        assert "light=1" not in _pre(_spec(safety_conditions=True), _records(2000, seed))


def _counted(free_turns: int, cramped_turns: int, cramped_bumps: int) -> list[Record]:
    """Left turns onto the target: `free_turns` with room (none bump), `cramped_turns` without
    (`cramped_bumps` of them bump, every one still turns); a bumped robot cannot turn; with
    backing off and turning away around them."""
    out = [Record((0, "+", 0, 0), "TL", (0, "0", 0, 0))] * free_turns
    out += [Record((0, "+", 1, 0), "TL", (1, "0", 1, 0))] * cramped_bumps
    out += [Record((0, "+", 1, 0), "TL", (0, "0", 1, 0))] * (cramped_turns - cramped_bumps)
    out += [Record((1, "+", 0, 0), "TL", (1, "+", 0, 0))] * 20
    out += [Record((1, "0", 1, 0), "MB", (0, "0", 0, 0))] * 20
    out += [Record((0, "0", 0, 0), "TR", (0, "+", 0, 0))] * 20
    return out


def test_one_bump_in_two_cramped_turns_is_not_enough() -> None:
    assert _pre(_spec(), _counted(13, 2, 1)) == ["bump=0"]


def test_report_md_names_a_safety_condition_as_one() -> None:
    from reflexc.emit.report import report_markdown
    from reflexc.pipeline import compile_records

    text = report_markdown(compile_records(_spec(), _records(2000, seed=1)))
    row = next(line for line in text.splitlines() if line.startswith("| `angle=0`"))
    assert "cramped=0 (safety: keeps its conditions 1.00/0." in row
    assert "bump=0 (" in row and "bump=0 (safety" not in row
