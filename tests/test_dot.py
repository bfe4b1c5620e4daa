"""Tests of the Graphviz diagrams (reflexc/emit/dot.py) and the `render` command.

The golden files tests/golden/toy_network.dot (Fig. 13's wiring), toy_priority.dot (the compact
view), toy_tree.dot and toy_plan.dot are the diagrams
of `hand_toy()`: the toy robot's network and chain as docs/reference/semantics.md states them, built by
hand so that a change in the learner does not move them (the compiled toy is still drawn, and
checked for determinism). After an intended change of the output, regenerate them with

    REFLEXC_REGEN_GOLDEN=1 .venv/bin/pytest tests/test_dot.py

and review the diff.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from reflexc.cli.review import add_commands, cmd_render, read_trace
from reflexc.emit.dot import (
    implies,
    layer_problems,
    leaf_actions,
    network_dot,
    plan_dot,
    priority_dot,
    trace_dot,
    tree_dot,
    tree_file_stems,
)
from reflexc.errors import ReflexcError
from reflexc.files import read_knowledge
from reflexc.ir import (
    EQ,
    IN,
    NE,
    UNCHANGED,
    Layer,
    Leaf,
    Literal,
    Network,
    Operator,
    Pattern,
    SensorIR,
    Split,
    Tree,
)
from reflexc.learn.generalize import Generalization
from reflexc.pipeline import compile_records, render, write_diagrams
from reflexc.plan.backward import Chain, ChainStep
from reflexc.plan.network import Knowledge
from reflexc.plan.store import knowledge_to_json
from tests.toy import NEAR, SIGN, toy_records, toy_spec

GOLDEN = Path(__file__).parent / "golden"
HAS_DOT = shutil.which("dot") is not None
needs_dot = pytest.mark.skipif(not HAS_DOT, reason="Graphviz dot is not installed")


def _lit(sensor: str, value: object, op: str = EQ) -> Literal:
    return Literal(sensor, op, (value,))  # type: ignore[arg-type]


def hand_toy() -> Knowledge:
    """The toy robot of tests/toy.py as docs/reference/semantics.md gives its network:
    0 achieve distance=0 IF bump=0, angle=0 (MF); 1 achieve angle=0 IF bump=0 (TL/TR by the
    angle's sign); 2 achieve bump=0 in any state (MB); distance=0 needs both, angle=0 bump=0."""
    bump, angle, distance = _lit("bump", 0), _lit("angle", "0"), _lit("distance", "0")

    def op(effect: Literal, pre: tuple[Literal, ...], actions: tuple[str, ...], support: int) -> Operator:
        post = Pattern((effect, *(Literal(p.sensor, UNCHANGED) for p in pre)))
        return Operator(str(effect), effect, Pattern(pre), post, actions, "learned", support, 2 * support)

    ops = (
        op(distance, (bump, angle), ("MF",), 31),
        op(angle, (bump,), ("TL", "TR"), 58),
        op(bump, (), ("MB",), 55),
    )
    steps = (
        ChainStep(distance, ops[0], Pattern((bump, angle)), 0, None, 0),
        ChainStep(angle, ops[1], Pattern((bump,)), 1, "distance=0", 2),
        ChainStep(bump, ops[2], Pattern(), 1, "distance=0", 1),
    )
    turn = Split(
        "1",
        "angle",
        (("+", Leaf("1.1", "TL", 137, 32)), ("-", Leaf("1.2", "TR", 127, 26))),
        Leaf("1.0", "TL", 264, 32),
        264,
    )
    layers = (
        Layer(
            0,
            "achieve distance=0",
            Pattern((bump, angle)),
            distance,
            "distance=0",
            Tree("distance=0", Leaf("1", "MF", 108, 31), 108, 1.0),
        ),
        Layer(1, "achieve angle=0", Pattern((bump,)), angle, "angle=0", Tree("angle=0", turn, 264, 1.0)),
        Layer(
            2, "achieve bump=0", Pattern(), bump, "bump=0", Tree("bump=0", Leaf("1", "MB", 228, 55), 228, 1.0)
        ),
    )
    sensors = (
        SensorIR("prev", (0, 1, 2, 3, 4), history=True),
        SensorIR("bump", (0, 1)),
        SensorIR("angle", SIGN.classes, SIGN),
        SensorIR("distance", NEAR.classes, NEAR, goal=True),
    )
    net = Network(sensors, ("TL", "TR", "MF", "MB"), Pattern((distance,)), layers, None, {"spec": "toy"})
    return Knowledge("toy", "", 600, Generalization(ops, (), 0, 0), Chain(steps, (), ()), net, ())


@pytest.fixture(scope="module")
def toy() -> Knowledge:
    return hand_toy()


def _tree_layer(k: Knowledge) -> Layer:
    """The toy layer whose tree has a split (turn left or right by the angle's sign)."""
    return next(layer for layer in k.network.layers if layer.tree and isinstance(layer.tree.root, Split))


def _golden(name: str, text: str) -> None:
    path = GOLDEN / name
    if os.environ.get("REFLEXC_REGEN_GOLDEN"):
        path.write_text(text, encoding="utf-8")
    assert path.read_text(encoding="utf-8") == text, f"{path} differs; see this file's docstring"


def test_golden_network(toy: Knowledge) -> None:
    _golden("toy_network.dot", network_dot(toy.network))


def test_golden_priority(toy: Knowledge) -> None:
    _golden("toy_priority.dot", priority_dot(toy.network))


def test_golden_tree(toy: Knowledge) -> None:
    layer = _tree_layer(toy)
    assert layer.tree is not None
    _golden("toy_tree.dot", tree_dot(layer.tree, f"layer {layer.index}: {layer.name}"))


def test_golden_plan(toy: Knowledge) -> None:
    _golden("toy_plan.dot", plan_dot(toy.chain, str(toy.network.goal)))


def test_plan_from_knowledge_json_matches_chain(toy: Knowledge) -> None:
    # The plan needs no logs: knowledge.json alone draws the same diagram as the Chain.
    doc = json.loads(knowledge_to_json(toy))
    assert plan_dot(doc) == plan_dot(toy.chain, str(toy.network.goal))
    # The bare "chain" object has no operator table: sources show as "?", the shape stays.
    bare = plan_dot(doc["chain"])
    assert bare.count("->") == plan_dot(doc).count("->")
    assert "\\n?" in bare


def test_compiled_toy_is_drawn_deterministically() -> None:
    first = compile_records(toy_spec(), toy_records(600, 1))
    again = compile_records(toy_spec(), toy_records(600, 1))
    assert network_dot(first.network) == network_dot(again.network)
    assert plan_dot(first.chain) == plan_dot(again.chain)
    assert plan_dot(json.loads(knowledge_to_json(first))) == plan_dot(first.chain, str(first.network.goal))
    for (la, sa), (lb, sb) in zip(tree_file_stems(first.network), tree_file_stems(again.network)):
        assert sa == sb and la.tree is not None and lb.tree is not None
        assert tree_dot(la.tree) == tree_dot(lb.tree)
    assert "0x" not in network_dot(first.network)  # no id()-derived names


def test_priority_edges(toy: Knowledge) -> None:
    text = priority_dot(toy.network)
    # Toy chain: distance=0 needs bump=0 and angle=0; angle=0 needs bump=0.
    assert '"layer0" -> "layer1"' in text and '"layer1" -> "layer2"' in text
    suppress = [line for line in text.splitlines() if "arrowhead=tee" in line]
    activate = [line for line in text.splitlines() if "style=dashed" in line]
    assert len(suppress) == len(toy.network.layers) - 1
    assert {line.split(" [")[0].strip() for line in activate} == {
        '"goal" -> "layer0"',
        '"layer0" -> "layer1"',
        '"layer0" -> "layer2"',
        '"layer1" -> "layer2"',
    }


def test_implies_uses_the_domain() -> None:
    net = Network((SensorIR("t", (-1, 0, 1)),), (), Pattern(), ())
    assert implies(Literal("t", EQ, (0,)), Literal("t", NE, (-1,)), net)
    assert implies(Literal("t", IN, (0, 1)), Literal("t", NE, (-1,)), net)
    assert not implies(Literal("t", NE, (0,)), Literal("t", NE, (-1,)), net)
    assert not implies(Literal("u", EQ, (0,)), Literal("u", NE, (-1,)), net)  # unknown sensor


# Every character DOT or record labels give a meaning to, plus a newline and non-ASCII.
HOSTILE = 'a"b\\c{d}|e<f>g\\nh'


def _hostile_network() -> Network:
    sensors = (SensorIR(HOSTILE, (0, 1)), SensorIR("s\nt", (0, 1)), SensorIR("ü]", (0, 1)))
    tree = Tree(
        HOSTILE,
        Split(
            '1"',
            HOSTILE,
            ((0, Leaf("x\\", HOSTILE, 3, 2)), (1, Leaf("1", None))),
            Leaf("1", "s\nt"),  # a repeated node id must still be its own node
        ),
    )
    layers = (
        Layer(0, HOSTILE, Pattern((Literal("s\nt", EQ, (1,)),)), Literal(HOSTILE, EQ, (1,)), "op", tree=tree),
        Layer(1, "achieve s\nt=1", Pattern(), Literal("s\nt", EQ, (1,)), "op2", action="A]"),
    )
    return Network(sensors, (HOSTILE, "A]"), Pattern((Literal(HOSTILE, EQ, (1,)),)), layers, HOSTILE)


def _rendered_texts(dot_text: str) -> tuple[list[str], int, int]:
    """What Graphviz draws as text, and how many nodes and edges it parsed."""
    done = subprocess.run(["dot", "-Tjson"], input=dot_text.encode(), capture_output=True, check=True)
    doc = json.loads(done.stdout)
    texts = []
    for obj in doc.get("objects", []) + doc.get("edges", []):
        for key in ("_ldraw_", "_tldraw_", "_hldraw_"):
            texts += [op["text"] for op in obj.get(key, []) if op.get("op") == "T"]
    texts += [op["text"] for op in doc.get("_ldraw_", []) if op.get("op") == "T"]
    return texts, len(doc.get("objects", [])), len(doc.get("edges", []))


@needs_dot
def test_hostile_names_parse_and_show_as_written() -> None:
    net = _hostile_network()
    assert net.layers[0].tree is not None
    for text, nodes, edges, lines in (
        # goal, 2 layers, fallback, legend; layout, suppression, fallback and 2 activation edges
        (priority_dot(net), 5, 5, ["IF s", "t=1"]),
        # 3 sensors, goal, 2 layers, fallback, S0, S1, I, actuators, legend, and 3 subgraphs
        # (the sensors' cluster, two ranks); 3 sensor wires, the line's 6 edges, the inhibition,
        # 3 invisible edges keeping the layer column in order
        (network_dot(net), 15, 13, ["IF s", "t=1"]),
        (tree_dot(net.layers[0].tree), 4, 3, ["s", "t"]),
    ):
        canon = subprocess.run(["dot", "-Tcanon"], input=text.encode(), capture_output=True, check=False)
        assert canon.returncode == 0 and not canon.stderr, canon.stderr.decode()
        texts, n_nodes, n_edges = _rendered_texts(text)
        assert (n_nodes, n_edges) == (nodes, edges)  # nothing leaked into the graph's structure
        # The hostile name comes out character for character (its backslash-n stays two
        # characters), and a real newline in a name is a line break.
        assert any(HOSTILE in t for t in texts), texts
        assert all(line in texts for line in lines), texts


def test_hostile_names_without_dot() -> None:
    net = _hostile_network()
    text = network_dot(net) + priority_dot(net)
    assert '\\"' in text and "\\{" in text and "\\|" in text and "\\<" in text
    # Node ids are quoted words of safe characters, derived from positions and node ids.
    assert '"n:1%22"' in tree_dot(net.layers[0].tree)  # type: ignore[arg-type]
    assert '"n:1#2"' not in tree_dot(net.layers[0].tree)  # type: ignore[arg-type]
    assert '"n:1%232"' in tree_dot(net.layers[0].tree)  # type: ignore[arg-type]
    for line in text.splitlines():
        assert "\n" not in line and "\r" not in line


def test_deep_tree_has_no_recursion_limit() -> None:
    node: Leaf | Split = Leaf("leaf", "A")
    for depth in range(3000):
        node = Split(f"n{depth}", "s", ((0, Leaf(f"l{depth}", "B")),), node)
    text = tree_dot(Tree("s=1", node))
    assert text.count("->") == 6000


def test_tree_file_names_are_safe_and_distinct() -> None:
    tree = Tree("p", Leaf("1", "A"))
    layers = tuple(
        Layer(i, name, Pattern(), Literal("s", EQ, (1,)), "op", tree=tree)
        for i, name in enumerate(["achieve s=1", "achieve s!=1", "../../etc", "", "ACHIEVE S=1"])
    )
    stems = [stem for _, stem in tree_file_stems(Network((), (), Pattern(), layers))]
    assert stems == ["achieve_s_1", "achieve_s_1-2", "etc", "layer3", "ACHIEVE_S_1-3"]


def test_trace_counts_and_path(toy: Knowledge) -> None:
    names = [layer.name for layer in toy.network.layers]
    text = trace_dot(toy.network, [names[2], names[2], names[1], None, names[0], None], [False] * 5 + [True])
    assert "active 2 steps" in text and "active 1 step" in text and "active 1 steps" not in text
    lines = [line for line in text.splitlines() if "penwidth=2" in line]
    assert [line.split(" [")[0].strip() for line in lines] == [
        '"start" -> "layer2"',
        '"layer2" -> "layer1"',
        '"layer1" -> "none"',
        '"none" -> "layer0"',
        '"layer0" -> "goal"',
    ]
    assert [line.split('label="')[1].split('"')[0] for line in lines] == ["1", "2", "3", "4", "5"]
    with pytest.raises(KeyError):
        trace_dot(toy.network, ["no such layer"])


# --- files ------------------------------------------------------------------------------


@needs_dot
def test_render_writes_dot_and_svg(tmp_path: Path) -> None:
    assert render("digraph { a -> b }\n", tmp_path / "x.svg") is True
    assert (tmp_path / "x.dot").read_text() == "digraph { a -> b }\n"
    assert (tmp_path / "x.svg").read_text().lstrip().startswith("<?xml")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.dot", "x.svg"]  # no temp files left


def test_render_without_dot_writes_only_dot(tmp_path: Path) -> None:
    assert render("digraph { }\n", tmp_path / "x.svg", path=str(tmp_path / "empty")) is False
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.dot"]
    assert render("digraph { }\n", tmp_path / "y.svg", dot="no-such-dot-binary") is False


def test_write_diagrams_without_dot_warns_once(toy: Knowledge, tmp_path: Path) -> None:
    warnings: list[str] = []
    written = write_diagrams(toy, tmp_path, warnings.append, path=str(tmp_path / "nowhere"))
    assert len(warnings) == 1 and "apt-get install graphviz" in warnings[0]
    names = sorted(str(p.relative_to(tmp_path)) for p in written)
    stems = [f"trees/{stem}.dot" for _, stem in tree_file_stems(toy.network)]
    assert names == sorted(["network.dot", "plan.dot", "priority.dot", *stems])
    assert all(p.exists() for p in written)
    assert not list(tmp_path.rglob("*.svg"))


@needs_dot
def test_write_diagrams_with_dot_and_stale_trees(toy: Knowledge, tmp_path: Path) -> None:
    (tmp_path / "trees").mkdir()
    (tmp_path / "trees" / "achieve_gone_1.svg").write_text("old")
    (tmp_path / "trees" / "notes.txt").write_text("mine")
    warnings: list[str] = []
    written = write_diagrams(json.loads(knowledge_to_json(toy)), tmp_path, warnings.append)
    assert warnings == []
    assert len(written) == 2 * (3 + len(tree_file_stems(toy.network)))
    assert not (tmp_path / "trees" / "achieve_gone_1.svg").exists()
    assert (tmp_path / "trees" / "notes.txt").exists()
    # The same knowledge from the document and from Knowledge gives the same files.
    assert (tmp_path / "network.dot").read_text() == network_dot(toy.network)


# --- the render command -------------------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="reflexc")
    add_commands(parser.add_subparsers(dest="command"))
    return parser


@pytest.fixture()
def compiled(toy: Knowledge, tmp_path: Path) -> Path:
    out = tmp_path / "toy"
    out.mkdir()
    (out / "knowledge.json").write_text(knowledge_to_json(toy))
    return out


def _run(argv: list[str], **overrides: Any) -> int:
    args = _parser().parse_args(argv)
    for key, value in overrides.items():
        setattr(args, key, value)
    return int(args.func(args))


def test_render_command_with_trace(
    toy: Knowledge, compiled: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    names = [layer.name for layer in toy.network.layers]
    trace = compiled / "trace.jsonl"
    trace.write_text(
        "".join(json.dumps({"layer": n, "action": "X"}) + "\n" for n in [names[2], names[1], names[1]])
        + "\n"
        + json.dumps({"layer": None, "goal": True})
        + "\n"
    )
    assert _run(["render", str(compiled), "--trace", str(trace)], dot="no-such-dot-binary") == 0
    err = "".join(capsys.readouterr().err.split())
    assert err.count("warning:") == 1 and "apt-getinstallgraphviz" in err
    assert not list(compiled.rglob("*.svg"))
    text = (compiled / "trace.dot").read_text()
    assert "active 2 steps" in text and '"layer0" -> "layer1"' in text
    assert '"layer1" -> "goal"' in text
    assert (compiled / "network.dot").exists() and (compiled / "plan.dot").exists()


def test_cli_main_runs_render_and_reports_errors(compiled: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # reflexc.cli.build_parser() registers these commands through add_commands.
    from reflexc.cli import build_parser, main

    args = build_parser().parse_args(["render", "d", "--trace", "t.jsonl"])
    assert args.func is cmd_render and args.trace == "t.jsonl"
    assert main(["render", str(compiled)]) == 0
    assert (compiled / "network.dot").exists()
    assert main(["render", str(compiled / "nowhere")]) == 1
    err = "".join(capsys.readouterr().err.split())  # rich wraps long lines, even inside words
    assert "error:" in err and "knowledge.json:nosuchfile;run`reflexccompile" in err


def test_missing_knowledge_says_what_to_do(tmp_path: Path) -> None:
    with pytest.raises(ReflexcError, match=r"knowledge.json: no such file; run `reflexc compile"):
        read_knowledge(tmp_path, need_chain=True)
    (tmp_path / "knowledge.json").write_text('{"reflexc_knowledge": 1,\n "network": [}')
    with pytest.raises(ReflexcError) as info:
        read_knowledge(tmp_path, need_chain=True)
    assert info.value.render().startswith(f"{tmp_path / 'knowledge.json'}:2:")
    (tmp_path / "knowledge.json").write_text('{"reflexc_knowledge": 99}')
    with pytest.raises(ReflexcError, match="version 99 is not supported"):
        read_knowledge(tmp_path, need_chain=True)
    (tmp_path / "knowledge.json").write_text('{"reflexc_knowledge": 1, "network": {}}')
    with pytest.raises(ReflexcError, match="not a reflexc knowledge file"):
        read_knowledge(tmp_path, need_chain=True)


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("{not json", "not a JSON object"),
        ('{"action": "MF"}', 'needs a "layer" key'),
        ('{"layer": 3}', "must be a layer name or null"),
        ('{"layer": "achieve nothing"}', "is not in this knowledge.json"),
        ("[1, 2]", 'needs a "layer" key'),
    ],
)
def test_bad_trace_line_names_file_and_line(toy: Knowledge, tmp_path: Path, line: str, message: str) -> None:
    trace = tmp_path / "t.jsonl"
    trace.write_text(json.dumps({"layer": None}) + "\n\n" + line + "\n")
    with pytest.raises(ReflexcError, match=message) as info:
        read_trace(trace, toy.network)
    assert info.value.render().startswith(f"{trace}:3:")


def test_missing_trace(toy: Knowledge, tmp_path: Path) -> None:
    with pytest.raises(ReflexcError, match="cannot read the trace"):
        read_trace(tmp_path / "none.jsonl", toy.network)


def test_changed_action_changes_only_its_line(toy: Knowledge) -> None:
    # Stable ids: a one-layer change is a one-line change of the DOT text.
    layers = list(toy.network.layers)
    layers[0] = replace(layers[0], tree=None, action="MF")
    before = network_dot(toy.network).splitlines()
    after = network_dot(replace(toy.network, layers=tuple(layers))).splitlines()
    assert len(before) == len(after)
    assert [i for i, (x, y) in enumerate(zip(before, after)) if x != y] == [
        next(i for i, line in enumerate(before) if line.startswith('  "layer0" ['))
    ]


# --- Fig. 13's wiring -----------------------------------------------------------------------


def test_wiring_feeds_each_layer_from_the_sensors_it_reads(toy: Knowledge) -> None:
    text = network_dot(toy.network)
    wires = {line.split(" [")[0].strip() for line in text.splitlines() if line.strip().startswith('"sensor:')}
    wires = {w for w in wires if "->" in w}
    assert wires == {
        '"sensor:bump" -> "layer0"',
        '"sensor:angle" -> "layer0"',
        '"sensor:distance" -> "layer0"',
        '"sensor:bump" -> "layer1"',
        '"sensor:angle" -> "layer1"',
        '"sensor:bump" -> "layer2"',
    }
    # The line: layer 2 enters at S1, which layer 1 suppresses; S1 runs up to S0, which layer 0
    # suppresses, then through the goal's inhibitor to the actuators.
    for edge in ('"layer2" -> "s1";', '"layer1" -> "s1" [', '"s0" -> "s1" [dir=back]', '"layer0" -> "s0" ['):
        assert edge in text
    assert '"inhibit" -> "s0" [dir=back]' in text and '"inhibit" -> "actuators"' in text


def test_wiring_names_every_leaf_with_its_node_id(toy: Knowledge) -> None:
    layer = _tree_layer(toy)
    assert layer.tree is not None
    assert leaf_actions(layer.tree.root) == [("TL", ["1.1", "1.0"]), ("TR", ["1.2"])]
    assert "TL: #1.1 #1.0<BR/>TR: #1.2" in network_dot(toy.network)


def test_wiring_marks_the_layers_with_problems(toy: Knowledge) -> None:
    from reflexc.plan.verify import Trap, Verification

    net = toy.network
    chain = [
        "cycle: angle=0 needs bump=0, which needs it back; the need was ignored",
        "order: angle=0 before bump=0 (bump=0 may undo angle=0)",  # a resolution, not a problem
    ]
    trap = Trap(3, ("achieve angle=0",), ("TL",), (("bump", 0),))
    checked = Verification(10, 7, 0, 0, (trap,), ("achieve distance=0",))
    problems = layer_problems(net, chain, checked)
    assert problems == {
        0: ["never active in any state the data visited"],
        1: [chain[0], "active in a cycle of 3 states with no way to the goal (actions TL)"],
        2: [chain[0]],
    }
    text = network_dot(net, problems)
    layer1 = next(line for line in text.splitlines() if line.startswith('  "layer1" ['))
    assert 'BORDER="4"' in layer1 and "problem P2, P3" in layer1
    assert "P1: layer 0, never active in any state the data visited" in text
    assert "red border" in text and "red border" not in network_dot(net)
