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
    records = tally_of(records)
    rows = escape_rows(spec, records)
    if not any(row.success for row, _ in rows):
        return None
    features = [(i, s.name) for i, s in enumerate(spec.sensors) if not s.history]
    settings = spec.settings
    return learn_counted_tree(
        ESCAPE_PATTERN,
        features,
        rows,
        settings.tree_max_depth,
        settings.tree_min_samples,
        None,
        settings.tree_min_gain,
        settings.tree_prior_tries,
        records.kept(spec, ("escape rows",), TreeMemo),
    )
