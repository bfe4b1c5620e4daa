"""Tests of the network diff (reflexc/emit/diff.py) and the `diff` command, on hand-modified toy networks."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import pytest

from reflexc.cli.review import add_commands
from reflexc.emit.diff import (
    ChainStatus,
    behaviour_changes,
    diff_networks,
    review_diff,
    review_json,
    review_lines,
)
from reflexc.ir import EQ, NE, Layer, Leaf, Literal, Network, Pattern, Split, Tree
from reflexc.pipeline import compile_records
from reflexc.plan.store import knowledge_to_json
from tests.test_dot import hand_toy
from tests.toy import toy_records, toy_spec


@pytest.fixture(scope="module")
def net() -> Network:
    """Toy layers: 0 achieve distance=0 (IF bump=0, angle=0), 1 achieve angle=0 (IF bump=0,
    a split on angle), 2 achieve bump=0 (any state); built by hand, so the learner cannot move it."""
    return hand_toy().network


def _with_layer(net: Network, i: int, **changes: object) -> Network:
    layers = list(net.layers)
    layers[i] = replace(layers[i], **changes)  # type: ignore[arg-type]
    return replace(net, layers=tuple(layers))


def _tree(net: Network, i: int) -> Tree:
    tree = net.layers[i].tree
    assert tree is not None
    return tree


def test_equal_networks_have_no_changes(net: Network) -> None:
    assert diff_networks(net, hand_toy().network) == []
    compiled = compile_records(toy_spec(), toy_records(600, 1)).network
    assert diff_networks(compiled, compile_records(toy_spec(), toy_records(600, 1)).network) == []
    # Evidence counts and node ids are not behaviour.
    root = _tree(net, 1).root
    assert isinstance(root, Split) and isinstance(root.default, Leaf)
    relabelled = replace(root, node_id="x", samples=1, default=replace(root.default, node_id="y", samples=9))
    assert diff_networks(net, _with_layer(net, 1, tree=replace(_tree(net, 1), root=relabelled))) == []


def test_goal_fallback_and_actions(net: Network) -> None:
    other = replace(
        net,
        goal=Pattern((Literal("distance", EQ, ("0",)), Literal("bump", EQ, (0,)))),
        fallback="MB",
        actions=(*net.actions, "PB"),
    )
    assert diff_networks(net, other) == [
        "goal: distance=0 -> distance=0, bump=0",
        "fallback: None -> MB",
        "action added: PB",
    ]


def test_layer_removed_and_added(net: Network) -> None:
    fewer = replace(net, layers=net.layers[:2])
    assert diff_networks(net, fewer) == ["layer removed: 'achieve bump=0' (was #2)"]
    assert diff_networks(fewer, net) == ["layer added: 'achieve bump=0' at #2, IF any state by tree"]


def test_layer_moved_is_one_move_not_many(net: Network) -> None:
    a, b, c = net.layers
    moved = replace(net, layers=(c, a, b))
    assert diff_networks(net, moved) == ["layer moved: 'achieve bump=0' #2 -> #0 (now to the top)"]
    swapped = replace(net, layers=(b, a, c))
    assert diff_networks(net, swapped) == [
        "layer moved: 'achieve distance=0' #0 -> #1 (now below 'achieve angle=0')"
    ]


def test_condition_changes_per_literal(net: Network) -> None:
    cond = Pattern((Literal("bump", NE, (1,)), Literal("distance", EQ, ("+",))))
    other = _with_layer(net, 0, condition=cond)
    assert diff_networks(net, other) == [
        "layer 'achieve distance=0': condition bump=0 -> bump!=1",
        "layer 'achieve distance=0': condition removed angle=0",
        "layer 'achieve distance=0': condition added distance=+",
    ]


def test_action_and_tree_swaps(net: Network) -> None:
    other = _with_layer(net, 2, tree=None, action="MB")
    assert diff_networks(net, other) == ["layer 'achieve bump=0': acts by tree -> action MB"]
    other = _with_layer(net, 2, operator="bump=0 (given)")
    assert diff_networks(net, other) == ["layer 'achieve bump=0': operator bump=0 -> bump=0 (given)"]


def test_tree_changes_by_path(net: Network) -> None:
    tree = _tree(net, 1)
    root = tree.root
    assert isinstance(root, Split) and root.sensor == "angle"
    (v1, leaf1), (v2, leaf2) = root.branches
    assert (v1, v2) == ("+", "-") and isinstance(leaf1, Leaf) and isinstance(root.default, Leaf)
    grown = Split("g", "bump", ((1, Leaf("g1", "MB")),), replace(leaf1, action="TR"))
    new_root = replace(
        root,
        branches=((v1, grown), ("0", Leaf("z", None))),
        default=replace(root.default, action="MF"),
    )
    other = _with_layer(net, 1, tree=replace(tree, root=new_root))
    assert diff_networks(net, other) == [
        "layer 'achieve angle=0': tree at root: branch angle=- removed (was leaf TR)",
        "layer 'achieve angle=0': tree at root: branch angle=0 added (leaf (no action needed))",
        # A new split shows its branches.
        "layer 'achieve angle=0': tree at angle=+: split added, leaf TL -> "
        "split on bump (bump=1: leaf MB; bump=(other): leaf TR)",
        "layer 'achieve angle=0': tree at angle=(other): leaf TL -> leaf MF",
    ]
    # The other way round: the split is removed.
    assert (
        diff_networks(other, net)[2] == "layer 'achieve angle=0': tree at angle=+: split removed, "
        "split on bump (bump=1: leaf MB; bump=(other): leaf TR) -> leaf TL"
    )


def test_tree_nested_leaf_and_resplit(net: Network) -> None:
    def tree(inner_sensor: str, action: str) -> Tree:
        inner = Split("2", inner_sensor, ((0, Leaf("3", action)), ("+", Leaf("4", "TL"))), Leaf("5", "MF"))
        return Tree("p", Split("1", "bump", ((1, inner),), Leaf("6", "MB")))

    a = _with_layer(net, 2, tree=tree("prev", "TR"))
    b = _with_layer(net, 2, tree=tree("prev", "TL"))
    c = _with_layer(net, 2, tree=tree("angle", "TR"))
    assert diff_networks(a, b) == ["layer 'achieve bump=0': tree at bump=1 > prev=0: leaf TR -> leaf TL"]
    assert diff_networks(a, c) == [
        "layer 'achieve bump=0': tree at bump=1: split on prev -> "
        "split on angle (angle=0: leaf TR; angle=+: leaf TL; angle=(other): leaf MF) (the subtree below is replaced)"
    ]


def test_branch_values_of_different_types_differ(net: Network) -> None:
    a = _with_layer(net, 2, tree=Tree("p", Split("1", "bump", ((1, Leaf("2", "MB")),), Leaf("3", "MF"))))
    b = _with_layer(net, 2, tree=Tree("p", Split("1", "bump", (("1", Leaf("2", "MB")),), Leaf("3", "MF"))))
    assert diff_networks(a, b) == [
        "layer 'achieve bump=0': tree at root: branch bump=1 removed (was leaf MB)",
        "layer 'achieve bump=0': tree at root: branch bump=1 added (leaf MB)",
    ]


def test_deep_trees_do_not_recurse(net: Network) -> None:
    def deep(action: str) -> Tree:
        node: Leaf | Split = Leaf("end", action)
        for k in range(3000):
            node = Split(f"n{k}", "bump", ((0, Leaf(f"l{k}", "MB")),), node)
        return Tree("p", node)

    changes = diff_networks(_with_layer(net, 2, tree=deep("TL")), _with_layer(net, 2, tree=deep("TR")))
    assert len(changes) == 1 and changes[0].endswith("leaf TL -> leaf TR")


def test_duplicate_layer_names_are_matched_in_order() -> None:
    layer = Layer(0, "same", Pattern(), Literal("s", EQ, (1,)), "op", action="A")
    a = Network((), ("A", "B"), Pattern(), (layer, replace(layer, index=1, action="B")))
    b = Network((), ("A", "B"), Pattern(), (layer, replace(layer, index=1, action="A")))
    assert diff_networks(a, b) == ["layer 'same' (#2 of that name): acts by action B -> action A"]


def test_order_is_deterministic(net: Network) -> None:
    a, b, c = net.layers
    other = replace(net, fallback="MF", layers=(replace(c, action="MB", tree=None), a))
    first = diff_networks(net, other)
    assert first == diff_networks(net, other)
    assert first[0].startswith("fallback") and first[1].startswith("layer removed")


# --- the diff command ---------------------------------------------------------------------


def _dir(tmp_path: Path, name: str) -> Path:
    out = tmp_path / name
    out.mkdir()
    (out / "knowledge.json").write_text(knowledge_to_json(hand_toy()))
    return out


def _diff(a: Path, b: Path) -> int:
    parser = argparse.ArgumentParser(prog="reflexc")
    add_commands(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["diff", str(a), str(b)])
    return int(args.func(args))


def test_diff_through_cli_main(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from reflexc.cli import main

    a = _dir(tmp_path, "a")
    assert main(["diff", str(a), str(_dir(tmp_path, "b"))]) == 0
    assert main(["diff", str(a), str(tmp_path / "missing")]) == 2  # an error, not "they differ"
    assert "nosuchfile" in "".join(capsys.readouterr().err.split())


def test_diff_command_exit_codes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a = _dir(tmp_path, "a")
    same = _dir(tmp_path, "same")
    assert _diff(a, same) == 0
    assert "no differences" in " ".join(capsys.readouterr().out.split())  # rich may wrap long paths
    text = (a / "knowledge.json").read_text().replace('"fallback": null', '"fallback": "MB"')
    changed = tmp_path / "changed"
    changed.mkdir()
    (changed / "knowledge.json").write_text(text)
    assert _diff(a, changed) == 1
    assert "fallback: None -> MB" in capsys.readouterr().out


def test_diff_command_prints_names_as_text(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # Rich markup in a name must be printed, not interpreted.
    a = _dir(tmp_path, "a")
    text = (a / "knowledge.json").read_text().replace('"fallback": null', '"fallback": "[bold]x[/bold]"')
    b = tmp_path / "b"
    b.mkdir()
    (b / "knowledge.json").write_text(text)
    assert _diff(a, b) == 1
    assert "fallback: None -> [bold]x[/bold]" in capsys.readouterr().out


# --- what a reviewer acts on ---------------------------------------------------------------------


def test_behaviour_counts_the_states_that_get_another_action(net: Network) -> None:
    # Layer 0 (achieve distance=0, IF bump=0, angle=0) issues MB instead of MF: it is active in
    # every state with bump=0, angle=0 and distance=+, 5 values of prev: 5 states change.
    other = _with_layer(net, 0, tree=None, action="MB")
    n, basis, layers = behaviour_changes(net, other)
    assert n == 5 * 2 * 3 * 2 and basis == "every combination of sensor values"
    assert [(c.layer, c.active_before, c.active_after, c.changed) for c in layers] == [
        ("achieve distance=0", 5, 5, 5)
    ]
    assert layers[0].examples[0] == ("prev=0, bump=0, angle=0, distance=+", "MF", "MB")
    assert behaviour_changes(net, hand_toy().network)[2] == ()


def test_review_says_the_chain_went_from_incomplete_to_complete(net: Network) -> None:
    old = {
        "chain": {
            "steps": [],
            "complete": False,
            "missing": [{"subgoal": "bump=0"}],
            "problems": ["cycle: x"],
        }
    }
    new = {"chain": {"steps": [], "complete": True, "missing": [], "problems": []}}
    review = review_diff(old, net, new, net)
    assert review.differs and review.changes == ()
    assert review.chain_before == ChainStatus(False, ("bump=0",), ("cycle: x",))
    lines = review_lines(review)
    assert lines[0] == "chain: INCOMPLETE (no operator achieves bump=0) -> complete"
    assert "chain problem gone: cycle: x" in lines
    assert review_json(review)["chain"]["after"] == {"complete": True, "missing": [], "problems": []}
    assert not review_diff(new, net, new, net).differs


def test_diff_json_and_exit_codes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from reflexc.cli import main

    a = _dir(tmp_path, "a")
    changed = tmp_path / "changed"
    changed.mkdir()
    text = (a / "knowledge.json").read_text().replace('"fallback": null', '"fallback": "MB"')
    (changed / "knowledge.json").write_text(text)
    capsys.readouterr()
    assert main(["diff", str(a), str(changed), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["same"] is False and "fallback: None -> MB" in doc["changes"]
    assert doc["chain"]["before"] == doc["chain"]["after"]
    assert main(["diff", str(a), str(a), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["same"] is True
    assert main(["diff", str(a), str(tmp_path / "nowhere"), "--json"]) == 2
