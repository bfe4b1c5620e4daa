"""A tree grown again with its memo over rows that have grown is the tree grown afresh over them.

`reflexc learn` grows every tree again each round over a fold of its tally, whose rows only grow
(a row added at the end, a count raised); reflexc.learn.trees.TreeMemo keeps what the last tree
counted at each path so that only the change is counted. These tests hold the memo's trees
against trees grown without it, node for node, on random rows that grow the way a tally's do,
and on rows that do not (which the memo must notice and count afresh).
"""

from __future__ import annotations

import random

from hypothesis import given, settings
from hypothesis import strategies as st

from reflexc.ir import Leaf, Tally
from reflexc.learn.trees import Row, TreeMemo, learn_counted_tree

FEATURES = [(0, "a"), (1, "b"), (2, "c"), (3, "d")]
ACTIONS = ("L", "R", "F")


def _row(rng: random.Random) -> Row:
    state = (rng.randrange(3), rng.choice(("-", "0", "+")), rng.randrange(2), rng.randrange(4))
    action = rng.choice(ACTIONS)
    # Which action succeeds depends on the state, with noise: trees with several levels.
    success = (action == "L") == (state[0] == 1) if rng.random() < 0.85 else rng.random() < 0.5
    return Row(state, action, success, stayed=rng.random() < 0.1)


def _grow(rows: dict[Row, int], memo: TreeMemo | None, default: str | None = "F"):
    return learn_counted_tree("p", FEATURES, list(rows.items()), 5, 3, default, 0.01, 2.0, memo)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 40), st.integers(2, 12))
def test_the_memo_grows_what_growing_afresh_grows_as_the_rows_grow(seed: int, step: int, rounds: int) -> None:
    rng = random.Random(seed)
    pool = [_row(rng) for _ in range(60)]
    rows: dict[Row, int] = {}
    memo = TreeMemo()
    for _ in range(rounds):
        for _ in range(step):  # as a tally's fold grows: a row added at the end, or a count raised
            row = rng.choice(pool)
            rows[row] = rows.get(row, 0) + 1
        assert _grow(rows, memo) == _grow(rows, None)


def test_rows_that_did_not_only_grow_are_counted_afresh() -> None:
    rng = random.Random(7)
    pool = [_row(rng) for _ in range(80)]
    rows = {row: rng.randrange(1, 9) for row in pool}
    memo = TreeMemo()
    grown = _grow(rows, memo)
    assert not isinstance(grown.root, Leaf)  # a tree with splits, so that the memo holds paths
    fewer = dict(list(rows.items())[1:])  # the first row gone: every path's rows moved up
    assert _grow(fewer, memo) == _grow(fewer, None)
    lower = {row: max(1, n - 1) for row, n in fewer.items()}  # counts lowered
    assert _grow(lower, memo) == _grow(lower, None)
    reordered = dict(reversed(list(lower.items())))
    assert _grow(reordered, memo) == _grow(reordered, None)
    # equal rows that are other objects: the memo cannot tell they are the same, so it counts afresh
    copies = {Row(r.state, r.action, r.success, r.stayed): n for r, n in reordered.items()}
    assert _grow(copies, memo) == _grow(copies, None)


def test_rows_that_did_not_change_give_the_last_trees_nodes_again() -> None:
    rng = random.Random(3)
    rows = {_row(rng): rng.randrange(1, 5) for _ in range(120)}
    memo = TreeMemo()
    first = _grow(rows, memo)
    assert _grow(rows, memo).root is first.root  # counted nowhere again
    rows[next(iter(rows))] += 1  # one count raised: the root is grown again, equal to afresh
    again = _grow(rows, memo)
    assert again.root is not first.root
    assert again == _grow(rows, None)


def test_a_tally_keeps_one_memo_per_key_and_owner() -> None:
    tally = Tally()
    owner, other = object(), object()
    first = tally.kept(owner, ("rows", 1), TreeMemo)
    assert tally.kept(owner, ("rows", 1), TreeMemo) is first
    assert tally.kept(owner, ("rows", 2), TreeMemo) is not first
    assert tally.kept(other, ("rows", 1), TreeMemo) is not first  # another owner: made again
