"""Step 3: ID3 decision trees that choose the action which makes a transition from the current state.

Written here rather than taken from a library: the trees need multiway splits on categorical
values (ints and class labels mixed), a default branch per node, leaves that carry their
evidence for the emitted comments, and output that is identical run to run. scikit-learn's
CART is binary and numeric-only; the small ID3 implementations on PyPI are unmaintained.
"""

from __future__ import annotations

import itertools
import math
import operator
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Hashable, Union

from reflexc.ir import Leaf, Node, Split, Tree, Value
from reflexc.runtime.trees import _walk
from reflexc.spec.model import DEFAULTS


@dataclass(frozen=True)
class Row:
    """One try: the quantized state before, the action, whether it made the change, and whether
    it left every sensor that is not a history sensor as it was (a movement that could not be made)."""

    state: tuple[Value, ...]
    action: str
    success: bool
    stayed: bool = False


def entropy(counts: Mapping[Any, float]) -> float:
    """The entropy, in bits, of the labels counted in `counts` (the trees of reflexc.learn.model
    and reflexc.plan.policy split by it too)."""
    total = sum(counts.values())
    return -sum(c / total * math.log2(c / total) for c in counts.values() if c)


# tree_prior_tries: the weight (in tries) of the node's overall success rate in each action's
# smoothed rate, so that an action tried a handful of times without success does not outrank
# one that often works.
PRIOR_TRIES = DEFAULTS.tree_prior_tries


def _best_action(
    rows: Sequence[Row], fallback: str | None, prior_tries: float = PRIOR_TRIES
) -> tuple[str | None, int]:
    """The action with the best smoothed success rate among these rows (ties: most successes, name)."""
    return _best_weighted([(r, 1) for r in rows], fallback, prior_tries)


def _best_weighted(
    rows: Sequence[tuple[Row, int]], fallback: str | None, prior_tries: float = PRIOR_TRIES
) -> tuple[str | None, int]:
    """_best_action of rows given as (row, how many times it occurs)."""
    tries: dict[str, int] = {}
    wins: dict[str, int] = {}
    for r, n in rows:
        tries[r.action] = tries.get(r.action, 0) + n
        if r.success:
            wins[r.action] = wins.get(r.action, 0) + n
    return _best_of(tries, wins, fallback, prior_tries)


def _best_of(
    tries: Mapping[str, int], wins: Mapping[str, int], fallback: str | None, prior_tries: float
) -> tuple[str | None, int]:
    """_best_weighted of the tries and the successful tries counted per action."""
    if not wins:
        return fallback, 0
    prior = sum(wins.values()) / sum(tries.values())
    best = min(
        tries,
        key=lambda a: (
            -(wins.get(a, 0) + prior_tries * prior) / (tries[a] + prior_tries),
            -wins.get(a, 0),
            a,
        ),
    )
    return best, wins.get(best, 0)


def _moving_instead(tries: Mapping[str, int], stayed: Mapping[str, int], inherited: str | None) -> str | None:
    """Where no try made the change, the action a leaf names instead of the one it inherits when
    the data show the inherited one goes nowhere here: it left the state as it was in most of its
    tries (driving on into a wall that stalls the robot). The action that most often moved the
    robot at all is named then (ties: more tries, name), so that the layer gets somewhere from
    which its change can be made; None: keep the inherited one. `tries` and `stayed` count the
    tries per action, and those that left the state as it was."""
    if inherited is None or 2 * stayed.get(inherited, 0) <= tries.get(inherited, 0):
        return None
    best = min(tries, key=lambda a: (stayed.get(a, 0) / tries[a], -tries[a], a))
    still = stayed.get(best, 0) / tries[best]
    return best if still < stayed[inherited] / tries[inherited] else None


# tree_min_gain: the information (bits) a split must gain to be made; smaller gains are what
# sampling noise alone produces on a few hundred rows.
MIN_GAIN = DEFAULTS.tree_min_gain


def learn_tree(
    pattern: str,
    features: Sequence[tuple[int, str]],
    rows: Sequence[Row],
    max_depth: int,
    min_samples: int,
    default_action: str | None = None,
    min_gain: float = MIN_GAIN,
    prior_tries: float = PRIOR_TRIES,
) -> Tree:
    """Grow a tree over `rows`; `features` are (state index, sensor name) pairs it may test.

    ID3 with multiway splits, by information gain over the label (action, outcome) of every
    try: a split is worth making where which action succeeds depends on the tested value,
    and failed tries count as much as successful ones. A value seen in fewer than
    `min_samples` rows gets no branch of its own (it takes the node's default); a split whose
    branches all name the parent's action is not kept. Each leaf names the action with the
    best smoothed success rate among the tries that reach it; a leaf where none succeeded names
    its parent's action, or, where that action left the state as it was in most of its tries
    there, the action that most often moved the robot at all.
    """
    # Equal rows split and count alike, so the tree grows over the distinct rows, each with how
    # many times it occurs (in the order each first occurs, so every count, sum and tie is met
    # in the order the rows give it): its cost follows the distinct states, not the log's length.
    return learn_counted_tree(
        pattern,
        features,
        list(Counter(rows).items()),
        max_depth,
        min_samples,
        default_action,
        min_gain,
        prior_tries,
    )


class TreeMemo:
    """What growing a tree counted at each of its nodes, for growing it again over more rows.

    `reflexc learn` grows each tree again every round over rows that have only grown since (a
    row added at the end, a count raised: the rows are a fold of its tally). A node's rows are
    the rows its path of tests selects; the memo keeps, per path, the rows it saw with their
    counts and what it counted over them (the tries and labels, and per feature the labels per
    value), so the next tree adds in only what changed. A count adds up the same integers in
    the same order of first occurrence either way, so every entropy, gain and tie is what
    counting afresh gives, bit for bit. Where the rows at a path are not the ones it saw plus
    new ones at the end, that path is counted afresh. A node none of whose rows changed, with
    the same position, features and inherited action, is the last tree's node again, and so are
    the nodes it grew. Only the last tree's paths are kept. Kept with the tally under the key
    of the fold the rows come from (Tally.kept): one memo per source of rows, features and
    settings."""

    def __init__(self) -> None:
        self.paths: dict[tuple[tuple[int, Value], ...], _Counted] = {}


class _Counted:
    """TreeMemo's counts at one path: the rows seen there, in order, with their counts; the
    tries, successes and immobile tries per action and the labels; per feature tested, the
    labels per value and the tries per value; and the node grown there last, with what it was
    grown for (its position, live features and inherited action) and the paths it grew."""

    __slots__ = ("rows", "seen", "tries", "made", "stayed", "labels", "features", "node")

    def __init__(self) -> None:
        self.rows: list[Row] = []
        self.seen: list[int] = []
        self.tries: dict[str, int] = {}
        self.made: dict[str, int] = {}
        self.stayed: dict[str, int] = {}
        self.labels: dict[str, int] = {}
        self.features: dict[int, tuple[dict[Value, dict[str, int]], dict[Value, int]]] = {}
        self.node: tuple[Hashable, Node, tuple[tuple[tuple[int, Value], ...], ...]] | None = None

    def add(self, items: Sequence[tuple[Row, int, str]]) -> None:
        """Count these tries, (row, how many more times, its label), into every count kept here."""
        tries, made, stayed, labels = self.tries, self.made, self.stayed, self.labels
        for r, n, lab in items:
            tries[r.action] = tries.get(r.action, 0) + n
            if r.success:
                made[r.action] = made.get(r.action, 0) + n
            if r.stayed:
                stayed[r.action] = stayed.get(r.action, 0) + n
            labels[lab] = labels.get(lab, 0) + n
        for index, (groups, totals) in self.features.items():
            _count_values(groups, totals, index, items)

    def feature(
        self, index: int, subset: Sequence[tuple[Row, int, str]]
    ) -> tuple[dict[Value, dict[str, int]], dict[Value, int]]:
        """The labels and tries per value of feature `index` over `subset` (the rows seen here)."""
        held = self.features.get(index)
        if held is None:
            held = self.features[index] = ({}, {})
            _count_values(held[0], held[1], index, subset)
        return held


def _count_values(
    groups: dict[Value, dict[str, int]],
    totals: dict[Value, int],
    index: int,
    items: Sequence[tuple[Row, int, str]],
) -> None:
    """Count the tries `items` into the labels and tries per value of feature `index`."""
    for r, n, lab in items:
        value = r.state[index]
        counts = groups.get(value)
        if counts is None:
            counts = groups[value] = {}
            totals[value] = 0
        counts[lab] = counts.get(lab, 0) + n
        totals[value] += n


def _counted(held: _Counted | None, subset: Sequence[tuple[Row, int, str]]) -> tuple[_Counted, bool]:
    """The counts over `subset`, brought up to date from `held` (the last tree's at this path),
    and whether any changed. The rows seen must be the first of `subset`, each with a count no
    greater than now; otherwise the path is counted afresh."""
    counts = [n for _, n, _ in subset]
    if held is not None and len(held.rows) <= len(subset):
        rows, seen = held.rows, held.seen
        old = len(rows)
        if all(map(operator.is_, rows, [item[0] for item in subset[:old]])) and all(
            map(operator.le, seen, counts)
        ):
            changed = [
                (subset[j][0], counts[j] - seen[j], subset[j][2])
                for j in itertools.compress(range(old), map(operator.ne, seen, counts))
            ]
            changed.extend(subset[old:])
            if changed:
                rows.extend(r for r, _, _ in subset[old:])
                held.seen = counts
                held.add(changed)
            return held, bool(changed)
    fresh = _Counted()
    fresh.rows = [r for r, _, _ in subset]
    fresh.seen = counts
    fresh.add(subset)
    return fresh, True


# Long on purpose: ID3 is one recursive `grow` over the rows with its leaf rule beside it; split
# apart, the stopping tests and the leaves they make would no longer read together.
def learn_counted_tree(
    pattern: str,
    features: Sequence[tuple[int, str]],
    distinct: Sequence[tuple[Row, int]],
    max_depth: int,
    min_samples: int,
    default_action: str | None = None,
    min_gain: float = MIN_GAIN,
    prior_tries: float = PRIOR_TRIES,
    memo: TreeMemo | None = None,
) -> Tree:
    """learn_tree of the rows given as (distinct row, how many times it occurs), each row once,
    in the order each first occurs.

    `memo`: what the last tree grown with it counted, for rows that have only grown since, with
    the same features and settings (TreeMemo); the tree is the same as without it."""
    last = memo.paths if memo is not None else {}
    kept: dict[tuple[tuple[int, Value], ...], _Counted] = {}  # this tree's counts, per path

    # Each row with its label (action, outcome), made once: the splits count labels over and
    # over. Every count is kept in a plain dict filled in the rows' order, as the entropies'
    # sums must meet the labels in the same order on every run.
    Labelled = tuple[Row, int, str]
    Path = tuple[tuple[int, Value], ...]

    def carry(path: Path) -> None:
        """Keep the counts of the last tree's node at `path`, and of the nodes it grew."""
        work = [path]
        while work:
            at = work.pop()
            held = last[at]
            kept[at] = held
            assert held.node is not None
            work.extend(held.node[2])

    def grow(
        subset: Sequence[Labelled],
        depth: int,
        node_id: str,
        live: tuple[tuple[int, str], ...],
        parent: str | None,
        path: Path,
    ) -> Node:
        """The node over `subset`, the rows that `path`'s (feature, value) tests select; `live`:
        the features it may split on, which are those not split on above it and not found above
        it with fewer than two values seen `min_samples` times (a part of a subset has no more
        of them, so no split on such a feature is made below: the test is made once)."""
        held = last.get(path)
        c, changed = _counted(held, subset)
        kept[path] = c
        if not path:  # the root inherits the best action over all rows (_best_weighted's)
            parent = _best_of(c.tries, c.made, default_action, prior_tries)[0]
        grown_for = (node_id, live, parent)
        if not changed and c.node is not None and c.node[0] == grown_for:
            for below_path in c.node[2]:
                carry(below_path)
            return c.node[1]
        node, paths = _grow(c, subset, depth, path, grown_for)
        c.node = (grown_for, node, paths)
        return node

    def _grow(
        c: _Counted,
        subset: Sequence[Labelled],
        depth: int,
        path: Path,
        grown_for: tuple[str, tuple[tuple[int, str], ...], str | None],
    ) -> tuple[Node, tuple[Path, ...]]:
        """grow's node, made from the counts `c` over `subset`, and the paths of the nodes it grew;
        `grown_for`: the node's id, live features and inherited action, as grow was given them."""
        node_id, live, parent = grown_for
        action, wins = _best_of(c.tries, c.made, parent, prior_tries)
        if wins == 0:
            action = _moving_instead(c.tries, c.stayed, action) or action
        size = sum(c.tries.values())
        leaf = Leaf(node_id, action, size, wins)
        if depth >= max_depth or size < 2 * min_samples:
            return leaf, ()
        base = entropy(c.labels)
        best: tuple[float, int, str, dict[Value, int]] | None = None
        varied: list[tuple[int, str]] = []  # the live features that stay live below
        for index, name in live:
            groups, totals = c.feature(index, subset)
            if sum(1 for t in totals.values() if t >= min_samples) < 2:
                continue
            varied.append((index, name))
            remainder = sum(totals[v] / size * entropy(counts) for v, counts in groups.items())
            gain = base - remainder
            if gain >= min_gain and (best is None or gain > best[0] + 1e-12):
                best = (gain, index, name, totals)
        if best is None:
            return leaf, ()
        _, index, name, sizes = best
        below = tuple(f for f in varied if f[0] != index)
        parts: dict[Value, list[Labelled]] = {}
        for item in subset:
            parts.setdefault(item[0].state[index], []).append(item)
        values = sorted(parts, key=lambda x: (isinstance(x, str), str(x)))
        branches: list[tuple[Value, Node]] = []
        paths: list[Path] = []
        for i, value in enumerate(values, start=1):
            if sizes[value] < min_samples:  # the tries of the part
                continue
            below_path = path + ((index, value),)
            child = grow(parts[value], depth + 1, f"{node_id}.{i}", below, action, below_path)
            branches.append((value, child))
            paths.append(below_path)
        if all(isinstance(child, Leaf) and child.action == action for _, child in branches):
            return leaf, tuple(paths)
        default = Leaf(f"{node_id}.0", action, size, wins)
        return Split(node_id, name, tuple(branches), default, size), tuple(paths)

    labelled = [(r, n, f"{r.action}:{int(r.success)}") for r, n in distinct]
    root = grow(labelled, 0, "1", tuple(features), default_action, ())
    if memo is not None:
        memo.paths = kept
    table, _ = tree_tables(root, {name: i for i, name in features})
    correct = sum(n for r, n in distinct if r.success and _walk(table, r.state)[0] == r.action)
    positives = sum(n for r, n in distinct if r.success)
    return Tree(pattern, root, sum(n for _, n in distinct), correct / positives if positives else 0.0)


# The tables of reflexc.runtime.trees: a walk row is (state position, {value: child position},
# default child position) for a split and (None, action) for a leaf; a node row is (node id,
# parent position, (the parent's state position, whether this is its default branch) or None).
WalkRow = Union[tuple[int, dict[Value, int], int], tuple[None, Union[str, None]]]
NodeRow = tuple[str, int, Union[tuple[int, bool], None]]


def tree_tables(root: Node, index: Mapping[str, int]) -> tuple[tuple[WalkRow, ...], tuple[NodeRow, ...]]:
    """A tree as the tables a controller reads (reflexc.runtime.trees): the rows for _walk() and
    for _path(), both by position in preorder (0: the root; a split's branches, then its default).

    `index` maps a sensor name to its position in the states walked. A branch value a split
    repeats is never reached (the first branch that names a value wins), so it gets no row.
    Built without recursion: no tree is too deep for it.
    """
    tested: list[int | None] = []  # per position: the state position its split tests; None: a leaf
    children: list[dict[Value, int]] = []
    defaults: list[int] = []
    actions: list[str | None] = []
    nodes: list[NodeRow] = []
    # (node, parent position or -1, the parent's state position, the parent's branch value that
    # leads here, None for its default branch)
    work: list[tuple[Node, int, int, Value | None]] = [(root, -1, -1, None)]
    while work:
        node, parent, sensor, value = work.pop()
        position = len(nodes)
        if parent < 0:
            nodes.append((node.node_id, -1, None))
        else:
            nodes.append((node.node_id, parent, (sensor, value is None)))
            if value is None:
                defaults[parent] = position
            else:
                children[parent][value] = position
        children.append({})
        defaults.append(-1)
        if isinstance(node, Leaf):
            tested.append(None)
            actions.append(node.action)
            continue
        tested.append(index[node.sensor])
        actions.append(None)
        branches: dict[Value, Node] = {}
        for branch_value, child in node.branches:
            branches.setdefault(branch_value, child)
        work.append((node.default, position, index[node.sensor], None))
        work.extend((child, position, index[node.sensor], v) for v, child in reversed(branches.items()))
    walk = tuple(
        (None, action) if at is None else (at, kids, default)
        for at, kids, default, action in zip(tested, children, defaults, actions)
    )
    return walk, tuple(nodes)


def decide_tree(tree: Tree, state: Sequence[Value], features: Sequence[tuple[int, str]]) -> str | None:
    """The action of the leaf a state reaches, walked as a controller walks a tree (_walk)."""
    table, _ = tree_tables(tree.root, {name: i for i, name in features})
    action: str | None = _walk(table, state)[0]
    return action
