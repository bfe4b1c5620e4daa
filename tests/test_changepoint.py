"""The change point of a run of checked movements."""

from __future__ import annotations

import random

from reflexc.runs.changepoint import change_point


def test_a_clear_jump_is_found_where_it_is() -> None:
    rng = random.Random(4)
    verdicts = [rng.random() < 0.05 for _ in range(300)] + [rng.random() < 0.6 for _ in range(80)]
    assert abs(change_point(verdicts) - 300) <= 5


def test_a_constant_rate_has_no_change_point() -> None:
    assert change_point([False] * 100) == 0
    assert change_point([True, False] * 50) == 0


def test_the_rate_must_rise_and_enough_must_follow() -> None:
    assert change_point([True] * 50 + [False] * 50) == 0  # it fell
    assert change_point([False] * 95 + [True] * 5, min_after=20) <= 80
    assert change_point([False] * 90 + [True] * 10, min_after=5) == 90
