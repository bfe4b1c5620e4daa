"""A controller's knowledge check: whether a movement contradicts what the knowledge predicts,
and when the contradicted share says that the knowledge needs relearning.

reflexc.runs.learn.contradicted() judges the learning loop's movements with the same check.
"""


def _contradicted(checks, action, before, after):
    """How the knowledge judges the movement by `action` from state `before` to state `after`:
    None when it predicts nothing of it, else the sensors whose value after it does not allow,
    as bits: bit i for the sensor at position i (0: the movement went as predicted). Bits, not a
    list, because the controller asks this at the end of every movement.

    `checks` maps an action to (how many sensors have entries that allow any value after any
    value before, ((sensor position, {value before: the values allowed after}), ...) for the
    other sensors with entries); a sensor is checked when it has an entry for its value before.
    """
    known = checks.get(action)
    if known is None:
        return None
    checked, tests = known  # checked: a count, then True once an entry applies (cheaper than counting)
    wrong = 0
    for sensor, allowed_after in tests:
        allowed = allowed_after.get(before[sensor])
        if allowed is not None:
            checked = True
            if after[sensor] not in allowed:
                wrong |= 1 << sensor
    return wrong if checked else None


class _Relearning:
    """When checked movements say that the knowledge needs relearning.

    At least `min_checks` movements checked, and more than `restart_fraction` of them
    contradicted; or, when `relearn_fraction` is not None, more than that share contradicted on
    the mean over the last `window` episodes with at least `episode_min` checks (the episode
    under way included once it has them), once `needed` episodes had that many: so one
    episode's burst of contradictions (the same obstacle met again and again) counts once.
    """

    def __init__(self, min_checks, restart_fraction, relearn_fraction, window, episode_min, needed):
        self.min_checks = min_checks
        self.restart_fraction = restart_fraction
        self.relearn_fraction = relearn_fraction
        self.window = window
        self.episode_min = episode_min
        self.needed = needed

    def __call__(self, checks, discrepancies, episode, shares):
        """Whether `checks` checked movements, `discrepancies` of them contradicted, call for
        relearning; `episode`: (checks, discrepancies) of the episode under way; `shares`: the
        contradicted shares of the episodes before it that end() kept."""
        if checks < self.min_checks:
            return False
        if discrepancies / checks > self.restart_fraction:
            return True
        if self.relearn_fraction is None:
            return False
        shares = list(shares)
        checks, wrong = episode
        if checks >= self.episode_min:
            shares.append(wrong / checks)
        if len(shares) < self.needed:
            return False
        shares = shares[-self.window :]
        return sum(shares) / len(shares) > self.relearn_fraction

    def end(self, episode, shares):
        """At the end of an episode with (checks, discrepancies) `episode`: add its contradicted
        share to the list `shares` if it had enough checks to count, and keep only as many of
        the last shares as can still count."""
        checks, wrong = episode
        if checks >= self.episode_min:
            shares.append(wrong / checks)
            del shares[: -max(self.window, self.needed)]
