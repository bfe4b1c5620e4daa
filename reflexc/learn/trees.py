"""Step 3: ID3 decision trees that choose the action which makes a transition from the current state.

Written here rather than taken from a library: the trees need multiway splits on categorical
values (ints and class labels mixed), a default branch per node, leaves that carry their
evidence for the emitted comments, and output that is identical run to run. scikit-learn's
CART is binary and numeric-only; the small ID3 implementations on PyPI are unmaintained.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

from reflexc.ir import Leaf, Node, Split, Tree, Value


@dataclass(frozen=True)
class Row:
    """One try: the quantized state before, the action, and whether it made the change."""

    state: tuple[Value, ...]
    action: str
    success: bool


def _entropy(counts: Counter[str]) -> float:
    total = sum(counts.values())
    return -sum(c / total * math.log2(c / total) for c in counts.values() if c)


def _best_action(rows: Sequence[Row], fallback: str | None) -> tuple[str | None, int]:
    """The action with the best smoothed success rate among these rows (ties: most successes, name)."""
    tries: Counter[str] = Counter(r.action for r in rows)
    wins: Counter[str] = Counter(r.action for r in rows if r.success)
    if not wins:
        return fallback, 0
    best = min(tries, key=lambda a: (-(wins[a] + 0.5) / (tries[a] + 1.0), -wins[a], a))
    return best, wins[best]


def learn_tree(
    pattern: str,
    features: Sequence[tuple[int, str]],
    rows: Sequence[Row],
    max_depth: int,
    min_samples: int,
) -> Tree:
    """Grow a tree over `rows`; `features` are (state index, sensor name) pairs it may test.

    Splits are chosen by information gain over the successful tries' actions (ID3, as in the
    paper: which action made this change from here); each leaf then names the action with the
    best success rate among all tries that reach it, so failed tries count against an action.
    """
    overall, _ = _best_action(rows, None)

    def grow(
        subset: Sequence[Row], depth: int, node_id: str, used: frozenset[int], parent: str | None
    ) -> Node:
        action, wins = _best_action(subset, parent)
        positives = [r for r in subset if r.success]
        labels = Counter(r.action for r in positives)
        if depth >= max_depth or len(positives) < min_samples or len(labels) <= 1:
            return Leaf(node_id, action, len(subset), wins)
        base = _entropy(labels)
        best: tuple[float, int, str] | None = None
        for index, name in features:
            if index in used:
                continue
            groups: dict[Value, Counter[str]] = {}
            for r in positives:
                groups.setdefault(r.state[index], Counter())[r.action] += 1
            if len(groups) < 2:
                continue
            remainder = sum(sum(c.values()) / len(positives) * _entropy(c) for c in groups.values())
            gain = base - remainder
            if gain > 1e-9 and (best is None or gain > best[0] + 1e-12):
                best = (gain, index, name)
        if best is None:
            return Leaf(node_id, action, len(subset), wins)
        _, index, name = best
        values = sorted({r.state[index] for r in subset}, key=lambda x: (isinstance(x, str), str(x)))
        branches: list[tuple[Value, Node]] = []
        for i, value in enumerate(values, start=1):
            part = [r for r in subset if r.state[index] == value]
            branches.append((value, grow(part, depth + 1, f"{node_id}.{i}", used | {index}, action)))
        default = Leaf(f"{node_id}.0", action, len(subset), wins)
        return Split(node_id, name, tuple(branches), default, len(subset))

    root = grow(rows, 0, "1", frozenset(), overall)
    tree = Tree(pattern, root, len(rows), 0.0)
    correct = sum(1 for r in rows if r.success and decide_tree(tree, r.state, features) == r.action)
    positives = sum(1 for r in rows if r.success)
    return Tree(pattern, root, len(rows), correct / positives if positives else 0.0)


def decide_tree(tree: Tree, state: Sequence[Value], features: Sequence[tuple[int, str]]) -> str | None:
    """Walk the tree for a state (iteratively: a deep tree cannot overflow the stack)."""
    index = {name: i for i, name in features}
    node: Node = tree.root
    while isinstance(node, Split):
        value = state[index[node.sensor]]
        for branch_value, child in node.branches:
            if branch_value == value:
                node = child
                break
        else:
            node = node.default
    return node.action


def tree_size(node: Node) -> int:
    if isinstance(node, Leaf):
        return 1
    return 1 + sum(tree_size(c) for _, c in node.branches) + tree_size(node.default)
