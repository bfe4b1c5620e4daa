"""Limit cycles: a repeating (state, action) sequence noticed, and an escape action issued instead.

The emitted Controller.act runs one _CycleGuard; reflexc.plan.executor.CycleGuard is one, over
the in-memory executor.
"""


class _CycleGuard:
    """Decisions, out of limit cycles: once the same (state, action) sequence of period at most
    `period` has repeated `repeats` times, `escape` (None: no escape) is issued instead of the
    decided action for the next `moves` decisions. `cycles` counts the cycles broken."""

    def __init__(self, period, repeats, escape, moves):
        self.period = period
        self.repeats = repeats
        self.escape = escape
        self.moves = moves
        self.cycles = 0
        self.reset()

    def reset(self):
        """Forget the decisions so far and any escape moves still due; `cycles` stays."""
        self._history = []  # the (state, decided action) pairs since the last cycle
        self._left = 0  # escape moves still to issue

    def issue(self, state, action):
        """The action to issue when `action` was decided in `state` (None: the goal holds)."""
        if action is None or self.escape is None:
            self.reset()
            return action
        issued = action
        if self._left:
            self._left -= 1
            issued = self.escape
        history = self._history
        history.append((state, action))
        repeats = self.repeats
        if len(history) > self.period * repeats:
            del history[0]
        for period in range(1, self.period + 1):
            n = period * repeats
            if len(history) >= n and all(history[-n + i] == history[-n + i % period] for i in range(n)):
                self.cycles += 1
                self._history = []
                self._left = self.moves
                break
        return issued
