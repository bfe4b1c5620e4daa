"""Limit cycles: a repeating (state, action) sequence noticed, and an escape action issued instead.

The emitted Controller.act runs one _CycleGuard; reflexc.plan.executor.CycleGuard is one, over
the in-memory executor.
"""


class _CycleGuard:
    """Decisions, out of limit cycles: once the same (state, action) sequence of period at most
    `period` has repeated `repeats` times, the escape is issued instead of the decided action
    for the next `moves` decisions. `escape` is the action (None: no escape), or a function of
    the state giving it (the escape tree learned from the data), asked once, in the state where
    the cycle is noticed (its None: no answer there). `again`, when given, is such a function
    too. A cycle noticed again at once (one sharing a (state, action) pair with the cycle the
    last escape was for, so that escape did not get the robot out) gets an escape not issued
    yet while the robot stays caught. Where `escape` is an action (the spec's named escape), the
    turn is `escape`, then `again`'s answer, then each of `others` (the robot's actions, in the
    spec's order), wherever the robot is caught: a named action that failed is not tried again
    while another has not been. Where `escape` is the tree, its answer differs from state to
    state, and so does the turn: in each state noticed, the tree's answer there, then each of
    `others`. Once every one has been issued, the turn starts again. `cycles` counts the
    cycles broken.

    A long period costs no more than a short one: a cycle of period p ends with the pair just
    decided also decided p decisions earlier, so only the distances back to the pair's own
    decisions within the last `period` are tested, not every period."""

    def __init__(self, period, repeats, escape, moves, again=None, others=()):
        self.period = period
        self.repeats = repeats
        self.escape = escape
        self.moves = moves
        self.again = again
        self.others = tuple(others)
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
        # The escapes issued since the robot was last caught afresh: in each state noticed (the
        # escape tree), or under None wherever it was caught (a named escape).
        self._tried = {}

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
                if pairs.isdisjoint(self._last):
                    self._tried = {}  # caught afresh
                self._last = pairs
                self._history = []
                self._seen = {}
                self._count = 0
                self._left = self.moves
                self._escape = self._next_escape(state)
                return issued
        before.append(now)
        while now - before[0] >= self.period:  # too far back to start a cycle the guard looks for
            del before[0]
        return issued

    def _next_escape(self, state):
        """The first of the turn not issued since the robot was caught afresh (all issued: the
        turn starts again). A named escape's turn is it, `again`'s answer in `state` and
        `others`, counted wherever the robot was caught; the escape tree's is its answer in
        `state` and `others`, counted in `state` (an answer of None is passed over, as `again`'s
        is, and stands for the decided action when the turn starts again)."""
        if isinstance(self.escape, str):
            answer = self.again(state) if self.again is not None else None
            turn, where = (self.escape, answer, *self.others), None
        else:
            turn, where = (self.escape(state), *self.others), state
        tried = self._tried.setdefault(where, [])
        fresh = next((a for a in turn if a is not None and a not in tried), None)
        if fresh is None:
            tried.clear()
            fresh = turn[0]
        tried.append(fresh)
        return fresh
