"""Limit cycles: a repeating (state, action) sequence noticed, and an escape action issued instead.

The emitted Controller.act runs one _CycleGuard; reflexc.plan.executor.CycleGuard is one, over
the in-memory executor.
"""


class _CycleGuard:
    """Decisions, out of limit cycles: once the same (state, action) sequence of period at most
    `period` has repeated `repeats` times, the escape is issued instead of the decided action
    for the next `moves` decisions. `escape` is the action (None: no escape), or a function of
    the state giving it (the escape tree learned from the data), asked once, in the state where
    the cycle is noticed (its None: the decided action). `again`, when given, is such a function
    too, for a cycle noticed again at once: one sharing a (state, action) pair with the cycle the
    last escape was for, so that escape did not get the robot out. `again` answers that cycle
    (its None: `escape`), and the next one noticed again gets `escape` once more, so the two
    take turns while the robot stays caught.
    `cycles` counts the cycles broken.

    A long period costs no more than a short one: a cycle of period p ends with the pair just
    decided also decided p decisions earlier, so only the distances back to the pair's own
    decisions within the last `period` are tested, not every period."""

    def __init__(self, period, repeats, escape, moves, again=None):
        self.period = period
        self.repeats = repeats
        self.escape = escape
        self.moves = moves
        self.again = again
        self.cycles = 0
        self.reset()

    def reset(self):
        """Forget the decisions so far and any escape moves still due; `cycles` stays."""
        self._history = []  # the (state, decided action) pairs since the last cycle, the last few
        self._seen = {}  # pair -> when it was decided within the last `period` decisions
        self._count = 0  # decisions since the last reset or cycle
        self._left = 0  # escape moves still to issue
        self._escape = None  # the escape they issue
        self._last = frozenset()  # the pairs of the cycle the last escape was for
        self._again = False  # whether that escape was `again`'s

    def issue(self, state, action):
        """The action to issue when `action` was decided in `state` (None: the goal holds)."""
        if action is None or self.escape is None:
            self.reset()
            return action
        issued = action
        if self._left:
            self._left -= 1
            issued = self._escape or action
        pair = (state, action)
        history = self._history
        history.append(pair)
        span = self.period * self.repeats
        if len(history) > span:
            del history[0]
        now = self._count
        self._count = now + 1
        before = self._seen.get(pair)
        if before is None:
            if len(self._seen) > 4 * span:  # forget pairs no cycle in the window can hold
                self._seen = {p: t for p, t in self._seen.items() if t[-1] > now - self.period}
            self._seen[pair] = [now]
            return issued
        for then in reversed(before):  # nearest first: the shortest period
            period = now - then
            n = period * self.repeats
            if period > self.period or n > len(history):
                break
            if all(history[-n + i] == history[-n + i % period] for i in range(n)):
                self.cycles += 1
                pairs = frozenset(history[-period:])
                caught = self.again is not None and not self._again and not pairs.isdisjoint(self._last)
                self._last = pairs
                self._again = caught
                self._history = []
                self._seen = {}
                self._count = 0
                self._left = self.moves
                escape = self.escape if isinstance(self.escape, str) else self.escape(state)
                self._escape = (self.again(state) or escape) if caught else escape
                return issued
        before.append(now)
        while now - before[0] >= self.period:  # too far back to start a cycle the guard looks for
            del before[0]
        return issued
