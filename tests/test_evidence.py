"""Evidence that scales with the data: a change with fewer than min_support positives is learned
when its movement made it reliably under its conditions, and not when it is a coincidence."""

from __future__ import annotations

import random

from reflexc.ir import Record
from reflexc.learn.generalize import generalize, wilson_lower
from tests.toy import toy_spec


def _background(rng: random.Random, n: int) -> list[Record]:
    """Turns that move the angle and never the distance."""
    out = []
    for _ in range(n):
        angle = rng.choice(("-", "0", "+"))
        action = rng.choice(("TL", "TR"))
        after = {"TL": {"+": "0", "0": "-", "-": "-"}, "TR": {"-": "0", "0": "+", "+": "+"}}[action][angle]
        out.append(Record((0, 0, angle, "+"), action, ({"TL": 1, "TR": 2}[action], 0, after, "+")))
    return out


def test_the_wilson_bound_separates_five_of_five_from_three_in_three_hundred() -> None:
    assert wilson_lower(5, 5) > 0.5
    assert wilson_lower(3, 300) < 0.05
    assert wilson_lower(2, 2) < 0.4 < wilson_lower(3, 3)
    assert wilson_lower(0, 0) == 0.0


def test_a_change_seen_five_times_always_under_one_condition_is_learned() -> None:
    rng = random.Random(1)
    records = _background(rng, 600)
    records += [Record((0, 0, "0", "+"), "MF", (3, 0, "0", "0"))] * 5  # aligned: arrives, every time
    records += [Record((0, 0, "+", "+"), "MF", (3, 1, "+", "+"))] * 40  # off target: bumps
    ops = {op.name: op for op in generalize(toy_spec(), records).operators}
    assert "distance=0" in ops
    assert ops["distance=0"].support == 5 and [str(c) for c in ops["distance=0"].pre.literals] == ["angle=0"]


def test_a_change_seen_three_times_in_three_hundred_tries_is_not() -> None:
    rng = random.Random(2)
    records = _background(rng, 600)
    records += [Record((0, 0, "+", "+"), "MF", (3, 0, "+", "0"))] * 3  # a coincidence
    records += [Record((0, 0, "+", "+"), "MF", (3, 1, "+", "+"))] * 300
    ops = {op.name for op in generalize(toy_spec(), records).operators}
    assert "distance=0" not in ops
