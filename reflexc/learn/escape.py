"""The limit-cycle escape learned from the data, for a spec that names none.

`Controller.act` breaks a limit cycle by issuing an escape action for a few movements. A spec
may name one (`cycle_escape = "TL"`); when it names none, the escape is a tree learned here: in
each state, the action that most often moved the robot out of that state without undoing
progress. A movement counts as an escape when it changed a sensor that is not a history sensor
and changed no goal sensor (the sensors marked `goal`, or, when none is, the sensors the goal
names): a cycle is a set of states the network keeps circling, so the way out is a movement
that gets somewhere else, and one that lets go of what the robot has achieved so far only
starts the same approach again.

The tree is an ordinary layer tree (reflexc.learn.trees.learn_counted_tree) over these tries: ID3 on
which action escapes, each leaf the action with the best smoothed escape rate there.
"""

from __future__ import annotations

from reflexc.ir import Move, Records, Tree, tally_of
from reflexc.learn.trees import Row, TreeMemo, learn_counted_tree
from reflexc.spec.model import Spec

ESCAPE_PATTERN = "escape from a limit cycle"


def progress_sensors(spec: Spec) -> tuple[int, ...]:
    """The positions of the sensors an escape must leave as they are: the goal sensors, or,
    when the spec marks none, the sensors its goal names."""
    marked = tuple(i for i, s in enumerate(spec.sensors) if s.goal)
    if marked:
        return marked
    named = {lit.sensor for lit in spec.goal.literals}
    return tuple(i for i, s in enumerate(spec.sensors) if s.name in named)


def escape_rows(spec: Spec, records: Records) -> list[tuple[Row, int]]:
    """Every logged movement as a try at escaping, each distinct one with how many times it was
    made, in the order each first occurs: it succeeds when it changed a sensor that is not a
    history sensor and no sensor of `progress_sensors`."""
    kept = progress_sensors(spec)
    moving = [i for i, s in enumerate(spec.sensors) if not s.history and i not in kept]

    def count(rows: dict[Row, int], move: Move, n: int) -> None:
        before, action, after = move
        moved = any(before[i] != after[i] for i in moving)
        undone = any(before[i] != after[i] for i in kept)
        row = Row(before, action, moved and not undone)
        rows[row] = rows.get(row, 0) + n

    rows: dict[Row, int] = tally_of(records).fold(spec, ("escape rows",), dict, count)
    return list(rows.items())


def learn_escape(spec: Spec, records: Records) -> Tree | None:
    """The escape tree over `records` (None: no movement escaped, or no records)."""
    return EscapeLater(spec, records).tree()


class EscapeLater:
    """The escape tree of the records as they are now, grown when it is first asked for.

    `reflexc learn` compiles every round, and its rounds rarely need the escape tree (only a
    limit cycle asks for it): the rows are taken now (a count of each distinct movement, as
    the tree would read them), and the tree is grown from them on the first `tree()`, the same
    tree `learn_escape` grows now, however many records were added in between."""

    def __init__(self, spec: Spec, records: Records):
        self.spec = spec
        tally = tally_of(records)
        self._rows = escape_rows(spec, tally)
        self._memo = tally.kept(spec, ("escape rows",), TreeMemo)
        self.exists = any(row.success for row, _ in self._rows)  # whether there is a tree
        self._tree: Tree | None = None

    def tree(self) -> Tree | None:
        """The tree (None: no movement escaped, or no records)."""
        if not self.exists or self._tree is not None:
            return self._tree
        features = [(i, s.name) for i, s in enumerate(self.spec.sensors) if not s.history]
        settings = self.spec.settings
        self._tree = learn_counted_tree(
            ESCAPE_PATTERN,
            features,
            self._rows,
            settings.tree_max_depth,
            settings.tree_min_samples,
            None,
            settings.tree_min_gain,
            settings.tree_prior_tries,
            self._memo,
        )
        return self._tree
