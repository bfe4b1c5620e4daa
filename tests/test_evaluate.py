"""Episode accounting: limit cycles are caught and counted as failures with their reason."""

from __future__ import annotations

from reflexc.runs.evaluate import CYCLE_REPEATS, in_limit_cycle


def test_two_step_cycle_is_caught_with_its_period() -> None:
    history = [(("a",), "MF"), (("b",), "MB")] * CYCLE_REPEATS
    assert in_limit_cycle(history) == 2


def test_progress_is_not_a_cycle() -> None:
    history = [((i,), "MF") for i in range(40)]
    assert in_limit_cycle(history) == 0


def test_a_cycle_must_repeat_enough_times() -> None:
    history = [(("x",), "TL")] * 3 + [(("a",), "MF"), (("b",), "MB")] * (CYCLE_REPEATS - 1)
    assert in_limit_cycle(history) == 0
