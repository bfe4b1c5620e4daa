"""The review commands: `inspect`, `explain`, `render` and `diff` of a compiled directory.

All four read only the directory's knowledge.json, so they work without the spec or the logs.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from rich.console import Group, RenderableType
from rich.table import Table
from rich.text import Text
from rich.tree import Tree as RichTree

from reflexc.cli.console import console, out, warning
from reflexc.emit.diff import diff_networks
from reflexc.emit.dot import trace_dot
from reflexc.errors import Position, ReflexcError
from reflexc.files import read_knowledge
from reflexc.ir import Layer, Leaf, Network, Node, tree_size
from reflexc.pipeline import render, write_diagrams
from reflexc.plan.explain import Explanation, explain_state, explanation_dict, parse_readings, parse_state

# ---- inspect ---------------------------------------------------------------------------


def _leaves(node: Node) -> int:
    if isinstance(node, Leaf):
        return 1
    return sum(_leaves(child) for _, child in node.branches) + _leaves(node.default)


def _by(layer: Layer) -> str:
    if layer.action is not None:
        return layer.action
    if layer.tree is None:
        return "no action"
    nodes, leaves = tree_size(layer.tree.root), _leaves(layer.tree.root)
    return f"tree ({nodes} node{'s' * (nodes != 1)}, {leaves} lea{'ves' if leaves != 1 else 'f'})"


def network_table(network: Network) -> Table:
    table = Table(title=f"reflexion network ({len(network.layers)} layers, goal {network.goal})")
    for column in ("#", "layer", "IF", "subgoal", "by"):
        table.add_column(column)
    for layer in network.layers:
        # Text, not markup: sensor and layer names may hold "[...]".
        table.add_row(
            str(layer.index),
            Text(layer.name),
            Text(str(layer.condition)),
            Text(str(layer.subgoal)),
            Text(_by(layer)),
        )
    return table


def _node_label(node: Node) -> str:
    if isinstance(node, Leaf):
        if node.action is None:
            return f"no action needed ({node.successes}/{node.samples}) #{node.node_id}"
        return f"-> {node.action} ({node.successes}/{node.samples} succeeded) #{node.node_id}"
    return f"split on {node.sensor} ({node.samples} rows) #{node.node_id}"


def _add_children(parent: RichTree, node: Node) -> None:
    if isinstance(node, Leaf):
        return
    for value, child in node.branches:
        _add_children(parent.add(Text(f"{node.sensor}={value}: {_node_label(child)}")), child)
    default = node.default
    _add_children(parent.add(Text(f"{node.sensor}=other (default): {_node_label(default)}")), default)


def tree_view(layer: Layer) -> RichTree | None:
    """The layer's decision tree as a rich Tree, or None for a fixed-action layer."""
    if layer.tree is None:
        return None
    tree = layer.tree
    head = (
        f"layer {layer.index}: {layer.name} (tree for {tree.pattern}, {tree.training_rows} rows, "
        f"training accuracy {tree.training_accuracy:.0%})"
    )
    view = RichTree(Text(head))
    root = view.add(Text(_node_label(tree.root)))
    _add_children(root, tree.root)
    return view


def chain_summary(chain: dict[str, Any]) -> Text:
    steps = chain.get("steps", [])
    text = Text(f"chain: {'complete' if chain.get('complete') else 'INCOMPLETE'}, {len(steps)} steps\n")
    for i, step in enumerate(steps):
        text.append(
            f"  {i}. {step.get('subgoal')} by {step.get('operator')} "
            f"(needed by {step.get('needed_by') or 'the goal'})\n"
        )
    for missing in chain.get("missing", []):
        text.append(
            f"  missing: no operator achieves {missing.get('subgoal')} "
            f"(needed by {missing.get('needed_by') or 'the goal'})\n"
        )
    problems = chain.get("problems", [])
    text.append(f"chain problems: {len(problems) or 'none'}\n")
    for problem in problems:
        text.append(f"  - {problem}\n")
    return text


def inspect_renderables(network: Network, chain: dict[str, Any]) -> list[RenderableType]:
    """What `reflexc inspect` prints: the layer table, one tree per tree layer, the chain."""
    items: list[RenderableType] = [network_table(network)]
    if network.fallback is not None:
        items.append(Text(f"fallback when no layer is active: {network.fallback}"))
    for layer in network.layers:
        view = tree_view(layer)
        if view is not None:
            items.append(view)
    items.append(chain_summary(chain))
    return items


def cmd_inspect(args: argparse.Namespace) -> int:
    doc, network = read_knowledge(args.dir, need_chain=True)
    chain = doc["chain"]
    out.print(Group(*inspect_renderables(network, chain)))
    return 0


# ---- explain ---------------------------------------------------------------------------


def explanation_renderables(e: Explanation) -> list[RenderableType]:
    d = e.decision
    lines = [f"state: {', '.join(f'{k}={v}' for k, v in e.state)}"]
    if d.goal_reached:
        lines.append("the goal holds: no action")
    elif d.layer is None:
        lines.append("no layer is active")
        lines.append(
            f"action: {d.action} (the fallback)"
            if d.action is not None
            else "action: none (no fallback given)"
        )
    else:
        index = next(v.index for v in e.verdicts if v.name == d.layer)
        lines.append(f"fires: layer {index}, {d.layer}")
        lines.append(f"subgoal: {d.subgoal}")
        lines.append(f"action: {d.action}")
        lines.append(f"path: {' -> '.join(d.path)}" if d.path else "path: none (a fixed action, no tree)")
    if not d.goal_reached:
        lines.append(f"suppressed: {', '.join(d.suppressed) or 'none'}")
    items: list[RenderableType] = [Text("\n".join(lines))]
    table = Table(title="every layer, in priority order")
    for column in ("#", "layer", "verdict", "why"):
        table.add_column(column)
    for v in e.verdicts:
        table.add_row(str(v.index), Text(v.name), Text(v.status), Text(v.reason))
    items.append(table)
    return items


def cmd_explain(args: argparse.Namespace) -> int:
    _, network = read_knowledge(args.dir)
    state_text = getattr(args, "state", None)
    readings_text = getattr(args, "readings", None)
    if (state_text is None) == (readings_text is None):
        raise ReflexcError("give exactly one of --state k=v,... (quantized) or --readings k=x,... (raw)")
    if state_text is not None:
        state = parse_state(network, str(state_text))
    else:
        state = parse_readings(network, str(readings_text))
    explanation = explain_state(network, state)
    if getattr(args, "json", False):
        out.print(
            json.dumps(explanation_dict(explanation), indent=1), markup=False, highlight=False, soft_wrap=True
        )
    else:
        out.print(Group(*explanation_renderables(explanation)))
    return 0


# ---- render and diff ------------------------------------------------------------------


def read_trace(path: str | Path, network: Network) -> tuple[list[str | None], list[bool]]:
    """The active layer of each step of a JSON Lines trace, and whether the goal held then.

    Each line is an object with "layer" (a layer name, or null when none was active), as
    Controller(trace=...) passes them; "goal": true marks a step at the goal. Blank lines
    are skipped. An error names the file and line.
    """
    names = {layer.name for layer in network.layers}
    layers: list[str | None] = []
    at_goal: list[bool] = []
    try:
        handle = open(path, encoding="utf-8")
    except OSError as exc:
        raise ReflexcError(f"{path}: cannot read the trace ({exc.strerror or exc})") from None
    with handle:
        for number, line in enumerate(handle, start=1):
            where = Position(str(path), number, 1)
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError as exc:
                raise ReflexcError(
                    f"not a JSON object ({exc.msg}); each line must be one step's record",
                    Position(str(path), number, exc.colno),
                    line,
                ) from None
            if not isinstance(record, dict) or "layer" not in record:
                raise ReflexcError('a step record needs a "layer" key (a layer name or null)', where, line)
            layer = record["layer"]
            if layer is not None and not isinstance(layer, str):
                raise ReflexcError(f'"layer" must be a layer name or null, not {layer!r}', where, line)
            if layer is not None and layer not in names:
                raise ReflexcError(
                    f"layer {layer!r} is not in this knowledge.json; was the trace made by another controller?",
                    where,
                    line,
                )
            layers.append(layer)
            at_goal.append(record.get("goal") is True)
    return layers, at_goal


def cmd_render(args: argparse.Namespace) -> int:
    doc, network = read_knowledge(args.dir, need_chain=True)
    directory = Path(args.dir)
    dot = getattr(args, "dot", "dot")
    warned: list[str] = []

    def warn(message: str) -> None:
        warned.append(message)
        warning(message)

    written = write_diagrams((network, doc), directory, warn, dot=dot)
    if args.trace is not None:
        layers, at_goal = read_trace(args.trace, network)
        svg = directory / "trace.svg"
        ok = render(trace_dot(network, layers, at_goal), svg, dot)
        written.append(svg.with_suffix(".dot"))
        if ok:
            written.append(svg)
        elif not warned:
            warn(
                f"Graphviz `{dot}` not found: wrote trace.dot only; install Graphviz (apt-get install graphviz)"
            )
    console.print(f"wrote {len(written)} files under {directory}", highlight=False)
    return 0


def cmd_diff(args: argparse.Namespace) -> int:
    _, a = read_knowledge(args.dir_a, need_chain=True)
    _, b = read_knowledge(args.dir_b, need_chain=True)
    changes = diff_networks(a, b)
    if not changes:
        out.print(f"{args.dir_a} and {args.dir_b}: no differences", highlight=False, markup=False)
        return 0
    out.print(f"{len(changes)} changes from {args.dir_a} to {args.dir_b}:", highlight=False, markup=False)
    for change in changes:
        # Text, not markup: layer and sensor names may hold "[...]".
        style = "green" if " added" in change else "red" if " removed" in change else "yellow"
        out.print(Text("  " + change, style=style), highlight=False)
    return 1


def add_commands(sub: Any) -> None:
    """Register `inspect`, `explain`, `render` and `diff` on the `reflexc` subparsers object."""
    p = sub.add_parser(
        "inspect",
        help="print a compiled network: its layers, each layer's tree and the subgoal chain",
        description="Read DIR/knowledge.json and print the layer table, every tree and the chain with its problems.",
    )
    p.add_argument("dir", metavar="DIR", help="a directory written by `reflexc compile`")
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser(
        "explain",
        help="trace one control cycle: which layer fires in a state, by which tree path, and why not the others",
        description=(
            "Run the compiled network of DIR/knowledge.json on one state and print the active layer, "
            "its subgoal, the tree path to the action, the suppressed layers, and why every other layer "
            "did not match (docs/reference/semantics.md)."
        ),
    )
    p.add_argument("dir", metavar="DIR", help="a directory written by `reflexc compile`")
    given = p.add_mutually_exclusive_group(required=True)
    given.add_argument(
        "--state",
        metavar="K=V,...",
        help="the quantized state, every sensor once: ints for discrete/bool sensors, labels (0,+,-) otherwise",
    )
    given.add_argument(
        "--readings",
        metavar="K=X,...",
        help="raw numeric readings, every sensor once; quantized as the network does",
    )
    p.add_argument("--json", action="store_true", help="print the explanation as JSON")
    p.set_defaults(func=cmd_explain)

    p = sub.add_parser(
        "render",
        help="draw the network, plan and trees of a compiled directory as Graphviz .dot and .svg",
        description=(
            "Write network, plan and trees/<layer> diagrams (.dot, and .svg when Graphviz's dot is "
            "installed) from DIR/knowledge.json. See docs/guides/diagrams.md."
        ),
    )
    p.add_argument("dir", metavar="DIR", help="a directory written by `reflexc compile`")
    p.add_argument(
        "--trace",
        metavar="FILE.jsonl",
        help='a JSON Lines trace, one {"layer": name or null} per step: also draw DIR/trace.dot/.svg',
    )
    p.set_defaults(func=cmd_render, dot="dot")

    p = sub.add_parser(
        "diff",
        help="list what changed between two compiled controllers (exit 0: same, 1: different)",
        description=(
            "Compare DIR_A/knowledge.json with DIR_B/knowledge.json: layers added, removed or moved, "
            "condition and action changes, tree changes by node path, goal and fallback. "
            "Exit status 0 when the networks are the same, 1 when they differ (or on an error, "
            "which is printed as `error: ...`)."
        ),
    )
    p.add_argument("dir_a", metavar="DIR_A", help="the old compiled directory")
    p.add_argument("dir_b", metavar="DIR_B", help="the new compiled directory")
    p.set_defaults(func=cmd_diff)
