"""Where did the robot change? The most likely point in a run of checked movements.

When knowledge checking discards the data (the paper's Fig. 9), the movements made after
the robot changed are data about the changed robot; only those before are stale. Given the
verdicts of the checked movements in order (True: contradicted), the change point is the
split that best explains them as two runs with a constant contradiction rate each, the
later one higher (the maximum-likelihood split of two Bernoulli segments).
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def _log_likelihood(bad: int, n: int) -> float:
    """Of `bad` contradicted among `n` at their own rate."""
    good = n - bad
    out = 0.0
    if bad:
        out += bad * math.log(bad / n)
    if good:
        out += good * math.log(good / n)
    return out


def change_point(verdicts: Sequence[bool], min_after: int = 20) -> int:
    """The index of the first verdict after the change (0: no split explains them better).

    At least `min_after` verdicts are kept after the split, and the rate after it must be
    the higher one: the robot got worse at matching the knowledge, not better.
    """
    n = len(verdicts)
    total = sum(verdicts)
    best, best_at = _log_likelihood(total, n), 0
    before = 0
    for k in range(1, n - min_after + 1):
        before += verdicts[k - 1]
        after = total - before
        if after / (n - k) <= before / k:
            continue
        score = _log_likelihood(before, k) + _log_likelihood(after, n - k)
        if score > best + 1e-9:
            best, best_at = score, k
    return best_at
