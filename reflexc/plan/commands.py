"""The inspection commands `reflexc inspect` and `reflexc explain`, registered on the CLI's subparsers.

Both read only a compiled directory's knowledge.json. `explain` runs the in-memory Executor,
so what it prints is what the network decides (docs/semantics.md), not a re-derivation.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console, Group, RenderableType
from rich.table import Table
from rich.text import Text
from rich.tree import Tree as RichTree

from reflexc.errors import ReflexcError
from reflexc.ir import Layer, Leaf, Network, Node, SensorIR, State, Value, quantize_readings
from reflexc.learn.trees import tree_size
from reflexc.plan import store
from reflexc.plan.executor import Decision, Executor

out = Console()


def read_knowledge(directory: str | Path) -> tuple[Network, dict[str, Any]]:
    """The network of DIR/knowledge.json and the document's chain section."""
    doc, network = store.read_knowledge(directory, need_chain=True)
    return network, doc["chain"]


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
    network, chain = read_knowledge(args.dir)
    out.print(Group(*inspect_renderables(network, chain)))
    return 0


# ---- explain ---------------------------------------------------------------------------


def _items(text: str, flag: str, sensors: Sequence[SensorIR]) -> dict[str, str]:
    """`k=v,k=v` as a dict; each sensor exactly once, every one named."""
    names = [s.name for s in sensors]
    listing = ", ".join(names)
    pairs: dict[str, str] = {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            raise ReflexcError(f"{flag}: an empty item in {text!r}; write k=v,k=v with one item per sensor")
        key, sep, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value:
            raise ReflexcError(f"{flag}: {item!r} is not sensor=value")
        if key not in names:
            raise ReflexcError(f"{flag}: unknown sensor {key!r}; the sensors are {listing}")
        if key in pairs:
            raise ReflexcError(f"{flag}: sensor {key!r} is given twice")
        pairs[key] = value
    for name in names:
        if name not in pairs:
            raise ReflexcError(f"{flag}: no value for sensor {name!r}; give each of {listing} once")
    return pairs


def _symbol(sensor: SensorIR, text: str) -> Value:
    domain = sensor.domain
    values = ", ".join(map(str, domain))
    bad = ReflexcError(f"--state: sensor {sensor.name!r} has no value {text!r}; its values are {values}")
    if all(isinstance(v, int) for v in domain):
        try:
            number = int(text)
        except ValueError:
            raise bad from None
        if number not in domain:
            raise bad
        return number
    for v in domain:
        if str(v) == text:
            return v
    raise bad


def parse_state(network: Network, text: str) -> State:
    """A quantized state from `k=v,...`: ints for discrete and bool sensors, class labels otherwise."""
    pairs = _items(text, "--state", network.sensors)
    return tuple(_symbol(s, pairs[s.name]) for s in network.sensors)


def parse_readings(network: Network, text: str) -> State:
    """Raw numeric readings `k=x,...`, quantized by the network's sensors."""
    pairs = _items(text, "--readings", network.sensors)
    readings: dict[str, float] = {}
    for name, raw in pairs.items():
        try:
            number = float(raw)
        except ValueError:
            raise ReflexcError(f"--readings: sensor {name!r}: {raw!r} is not a number") from None
        if math.isnan(number):
            raise ReflexcError(f"--readings: sensor {name!r}: a reading must be a number, not nan")
        readings[name] = number
    try:
        return quantize_readings(network.sensors, readings)
    except (KeyError, ValueError) as exc:
        raise ReflexcError(f"--readings: {exc.args[0]}") from None


@dataclass(frozen=True)
class Verdict:
    """What one layer did in the cycle, and why."""

    index: int
    name: str
    status: str  # active, suppressed, stepped aside, not matched, subgoal holds, not scanned
    reason: str


@dataclass(frozen=True)
class Explanation:
    state: tuple[tuple[str, Value], ...]
    decision: Decision
    verdicts: tuple[Verdict, ...]
    fallback_used: bool


def explain_state(network: Network, state: State) -> Explanation:
    """Run the Executor on the state and say, for every layer, why it fired or did not."""
    decision = Executor(network).decide_state(state)
    index = {s.name: i for i, s in enumerate(network.sensors)}
    verdicts = []
    for layer in network.layers:
        failing = next(
            (lit for lit in layer.condition.literals if not lit.holds(state[index[lit.sensor]])), None
        )
        if decision.goal_reached:
            status, reason = "not scanned", f"the goal holds ({network.goal})"
        elif failing is not None:
            status, reason = (
                "not matched",
                f"{failing} does not hold ({failing.sensor}={state[index[failing.sensor]]})",
            )
        elif layer.subgoal.holds(state[index[layer.subgoal.sensor]]):
            status, reason = "subgoal holds", f"subgoal already holds ({layer.subgoal})"
        elif layer.name == decision.layer:
            how = f"tree path {' -> '.join(decision.path)}" if decision.path else "its fixed action"
            status, reason = "active", f"{decision.action} by {how}"
        elif layer.name in decision.suppressed:
            status, reason = "suppressed", f"matched, but {decision.layer} comes first"
        else:
            # Matched yet neither active nor suppressed: the executor went past it, which it
            # does only when the layer's tree reaches a "no action needed" leaf.
            status, reason = "stepped aside", "matched, but its tree says no action is needed here"
        verdicts.append(Verdict(layer.index, layer.name, status, reason))
    named = tuple((s.name, state[i]) for i, s in enumerate(network.sensors))
    fallback_used = not decision.goal_reached and decision.layer is None
    return Explanation(named, decision, tuple(verdicts), fallback_used)


def explanation_dict(e: Explanation) -> dict[str, Any]:
    d = e.decision
    return {
        "state": dict(e.state),
        "goal_reached": d.goal_reached,
        "action": d.action,
        "fallback_used": e.fallback_used,
        "layer": d.layer,
        "subgoal": d.subgoal,
        "path": list(d.path),
        "suppressed": list(d.suppressed),
        "layers": [
            {"index": v.index, "name": v.name, "status": v.status, "reason": v.reason} for v in e.verdicts
        ],
    }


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
    network, _ = read_knowledge(args.dir)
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


def add_commands(sub: Any) -> None:
    """Register `inspect` and `explain` on the subparsers object of reflexc.cli.build_parser()."""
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
            "did not match (docs/semantics.md)."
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
