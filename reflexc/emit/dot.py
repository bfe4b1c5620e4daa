"""Graphviz diagrams of a compiled controller: the network wired as in Fig. 13 and as a compact
priority list, its trees (Fig. 11), the plan (Fig. 12).

The `*_dot` builders are pure: they return DOT text and touch nothing; reflexc.pipeline writes
the files and runs Graphviz's `dot`. Node ids come from layer positions, tree
node ids and literal text, never from object identity or hash order, so the same knowledge gives
byte-identical DOT and two versions of a controller diff line by line.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from reflexc.ir import EQ, IN, NE, Layer, Leaf, Literal, Network, Node, Split, Tree, Value
from reflexc.plan.backward import Chain

INSTALL_HINT = "install Graphviz (apt-get install graphviz, or brew install graphviz)"

# Fills by operator source, the same in the plan and the network so the two read together.
SOURCE_FILL = {"learned": "#dbe9f6", "known": "#e3f2d9", "given": "#f3e6c8", "event": "#eeeeee"}
ACTIVATION_COLOR = "#2b6cb0"
SUPPRESSION_COLOR = "#c53030"
TRACE_COLOR = "#2f855a"


# --- escaping -------------------------------------------------------------------------------

# Record labels give these characters a meaning (fields, ports, nesting); a name must not.
_RECORD_SPECIAL = re.compile(r"([{}|<>])")
_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f]")


def _text(value: object) -> str:
    """Text for inside a double-quoted DOT string: backslashes and quotes escaped, a newline a
    centred line break, other control characters shown as \\xNN rather than passed to Graphviz."""
    text = str(value).replace("\\", "\\\\").replace('"', '\\"')
    text = text.replace("\r\n", "\n").replace("\r", "\n").replace("\n", "\\n")
    return _CONTROL.sub(lambda m: f"\\\\x{ord(m.group()):02x}", text)


def _record_text(value: object) -> str:
    """Like `_text`, for one field of a record label: `{}|<>` escaped so they stay characters."""
    return _RECORD_SPECIAL.sub(r"\\\1", _text(value))


def _label(*lines: object) -> str:
    return '"' + "\\n".join(_text(line) for line in lines) + '"'


def _record(*fields: Sequence[object]) -> str:
    """A vertical record label: one field per item, each field's lines stacked."""
    parts = ["\\n".join(_record_text(line) for line in field) for field in fields]
    return '"{' + "|".join(parts) + '}"'


# Characters kept as they are in node ids; anything else is written %XX (UTF-8), which keeps
# ids readable ("s:tactile!=-1"), distinct for distinct texts, and free of quotes and backslashes.
_ID_SAFE = re.compile(r"[A-Za-z0-9_.:=!+\-]")


def _id(prefix: str, text: object) -> str:
    out = [prefix]
    for ch in str(text):
        out.append(ch if _ID_SAFE.fullmatch(ch) else "".join(f"%{b:02X}" for b in ch.encode("utf-8")))
    return '"' + "".join(out) + '"'


def _comment(text: str) -> str:
    """A `//` comment line; ascii() keeps a hostile spec name from ending it early."""
    return "// " + (text if re.fullmatch(r"[ -~]*", text) else ascii(text))


def _attrs(**attrs: str) -> str:
    """An attribute list; values are already quoted or plain words, in keyword order."""
    return "[" + ", ".join(f"{k}={v}" for k, v in attrs.items()) + "]"


def _header(kind: str, metadata: Mapping[str, object], graph: Sequence[str]) -> list[str]:
    lines = [_comment(f"reflexc {kind} diagram. Generated; rebuild with `reflexc render DIR`, do not edit.")]
    for key, what in (("spec", "spec"), ("spec_sha256", "spec sha256")):
        if metadata.get(key):
            lines.append(_comment(f"{what}: {metadata[key]}"))
    lines.append("digraph reflexc {")
    lines.extend(f"  {line}" for line in graph)
    return lines


# --- the reflexion network as a priority list (the compact view) ------------------------------


def _satisfying(lit: Literal, domain: Sequence[Value]) -> set[Value]:
    return {v for v in domain if lit.holds(v)}


def implies(subgoal: Literal, condition: Literal, network: Network) -> bool:
    """Whether reaching `subgoal` makes `condition` true (so that layer achieves the condition).

    Over the sensor's domain when the network knows it, so `tactile=0` achieves `tactile!=-1`;
    for a sensor it does not know, only the very same literal does.
    """
    if subgoal.sensor != condition.sensor:
        return False
    domain = next((s.domain for s in network.sensors if s.name == subgoal.sensor), None)
    if not domain or subgoal.op not in (EQ, NE, IN) or condition.op not in (EQ, NE, IN):
        return subgoal == condition
    reached = _satisfying(subgoal, domain)
    return bool(reached) and reached <= _satisfying(condition, domain)


def _layer_id(position: int) -> str:
    return f'"layer{position}"'


def _how(layer: Layer) -> str:
    if layer.action is not None:
        return f"action {layer.action}"
    if layer.tree is not None:
        n = _count_leaves(layer.tree.root)
        actions = ", ".join(a if a is not None else "no action" for a, _ in leaf_actions(layer.tree.root))
        return f"tree ({n} {'leaf' if n == 1 else 'leaves'}): {actions}"
    return "no action"


def _count_leaves(root: Node) -> int:
    count, stack = 0, [root]
    while stack:
        node = stack.pop()
        if isinstance(node, Leaf):
            count += 1
        else:
            stack.extend(child for _, child in node.branches)
            stack.append(node.default)
    return count


@dataclass(frozen=True)
class _Annotation:
    """What a trace adds to the network: steps per node, and the numbered path of visits."""

    steps: Mapping[str, int]  # node id -> steps active there
    path: tuple[str, ...]  # node ids of the runs of steps, in order


GOAL_ID = '"goal"'
NONE_ID = '"none"'


def _network_lines(network: Network, annotation: _Annotation | None) -> list[str]:
    kind = "reflexion network" if annotation is None else "trace"
    lines = _header(
        kind,
        network.metadata,
        [
            "rankdir=TB;",
            'fontname="Helvetica";',
            'node [fontname="Helvetica", fontsize=11];',
            'edge [fontname="Helvetica", fontsize=9];',
        ],
    )
    lines += _network_nodes(network, annotation)
    lines += _suppression_edges(network, annotation)
    lines += _activation_edges(network, annotation)
    lines += _trace_edges(annotation)
    legend = [
        "red tee edge: suppresses the layers below",
        "blue dashed edge: activates the layer that achieves that condition",
    ]
    if annotation is not None:
        legend.append("green numbered edges: the order in which layers were active")
    lines.append(f'  "legend" {_attrs(shape="plaintext", fontsize="9", label=_label(*legend))};')
    lines.append("}")
    return lines


def _active(annotation: _Annotation | None, node_id: str) -> list[str]:
    """On a trace, the line saying how many steps the node was active."""
    if annotation is None:
        return []
    n = annotation.steps.get(node_id, 0)
    return [f"active {n} step{'' if n == 1 else 's'}"]


def _network_nodes(network: Network, annotation: _Annotation | None) -> list[str]:
    """The goal, one record per layer (its subgoal, condition and action or tree), the fallback."""
    goal_lines = ["GOAL", str(network.goal), *_active(annotation, GOAL_ID)]
    lines = [f"  {GOAL_ID} {_attrs(shape='doubleoctagon', label=_label(*goal_lines))};"]
    for i, layer in enumerate(network.layers):
        fill = SOURCE_FILL["known"] if layer.action is not None else SOURCE_FILL["learned"]
        label = _record(
            [f"{i}  achieve {layer.subgoal}"],
            [f"IF {layer.condition}"],
            [_how(layer), *_active(annotation, _layer_id(i))],
        )
        lines.append(
            f"  {_layer_id(i)} {_attrs(shape='record', style='filled', fillcolor=_label(fill), label=label)};"
        )
    if network.fallback is not None or annotation is not None:
        what = f"fallback {network.fallback}" if network.fallback is not None else "no action (no fallback)"
        label = _label("no layer matched", what, *_active(annotation, NONE_ID))
        lines.append(f"  {NONE_ID} {_attrs(shape='note', label=label)};")
    return lines


def _suppression_edges(network: Network, annotation: _Annotation | None) -> list[str]:
    # Priority runs top to bottom: goal, layer 0, ..., the fallback. The suppression chain
    # carries the layout; a layer suppresses every layer below it, which the chain shows once
    # between neighbours (suppression is transitive) instead of as n^2 crossing edges.
    lines = []
    order = [GOAL_ID] + [_layer_id(i) for i in range(len(network.layers))]
    if len(order) > 1:
        lines.append(f"  {GOAL_ID} -> {order[1]} {_attrs(style='invis', weight='10')};")
    for upper, lower in zip(order[1:], order[2:]):
        lines.append(
            f"  {upper} -> {lower} "
            + _attrs(
                color=_label(SUPPRESSION_COLOR),
                fontcolor=_label(SUPPRESSION_COLOR),
                arrowhead="tee",
                penwidth="1.6",
                label='"suppresses"',
                weight="10",
            )
            + ";"
        )
    if network.fallback is not None or annotation is not None:
        lines.append(f"  {order[-1]} -> {NONE_ID} {_attrs(style='dotted', arrowhead='none', weight='10')};")
    return lines


def _activation_edges(network: Network, annotation: _Annotation | None) -> list[str]:
    """A layer (or the goal) activates the layers that achieve its conditions. On a trace the
    path is the point; the activation edges step back."""
    activation = ACTIVATION_COLOR if annotation is None else "#a8bfd8"
    sources = [(GOAL_ID, network.goal.literals)]
    sources += [(_layer_id(i), layer.condition.literals) for i, layer in enumerate(network.layers)]
    lines = []
    for source, literals in sources:
        for lit in literals:
            for j, other in enumerate(network.layers):
                if implies(other.subgoal, lit, network):
                    lines.append(
                        f"  {source} -> {_layer_id(j)} "
                        + _attrs(
                            color=_label(activation),
                            fontcolor=_label(activation),
                            style="dashed",
                            label=_label(str(lit)),
                            constraint="false",
                        )
                        + ";"
                    )
    return lines


def _trace_edges(annotation: _Annotation | None) -> list[str]:
    """On a trace, numbered edges through the layers in the order they were active."""
    if annotation is None or not annotation.path:
        return []
    lines = [f'  "start" {_attrs(shape="point", width="0.12")};']
    previous = '"start"'
    for number, node in enumerate(annotation.path, start=1):
        lines.append(
            f"  {previous} -> {node} "
            + _attrs(
                color=_label(TRACE_COLOR),
                fontcolor=_label(TRACE_COLOR),
                penwidth="2",
                label=f'"{number}"',
                constraint="false",
            )
            + ";"
        )
        previous = node
    return lines


def priority_dot(network: Network) -> str:
    """The compact view of the network: goal on top, layers below by priority, each suppressing
    the next, and dashed edges to the layers that achieve a condition (priority.svg)."""
    return "\n".join(_network_lines(network, None)) + "\n"


def trace_dot(network: Network, steps: Sequence[str | None], at_goal: Sequence[bool] | None = None) -> str:
    """The network with how many steps each layer was active, and the layers' order as a path.

    `steps` holds the active layer's name per control step (None: no layer was active);
    `at_goal`, parallel to it, marks the steps where the goal held, drawn at the goal node.
    A name the network has no layer for raises KeyError (the caller says where it came from).
    """
    by_name: dict[str, str] = {}
    for i, layer in enumerate(network.layers):
        by_name.setdefault(layer.name, _layer_id(i))
    counts: dict[str, int] = {}
    path: list[str] = []
    for k, name in enumerate(steps):
        if name is None:
            node = GOAL_ID if at_goal is not None and k < len(at_goal) and at_goal[k] else NONE_ID
        else:
            node = by_name[name]
        counts[node] = counts.get(node, 0) + 1
        if not path or path[-1] != node:
            path.append(node)
    return "\n".join(_network_lines(network, _Annotation(counts, tuple(path)))) + "\n"


# --- the reflexion network as the paper wires it (Fig. 13) -----------------------------------

SENSOR_FILL = "#f7f7f7"
WIRE_COLOR = "#9a9a9a"

# Chain notes that are problems: a cycle, subgoals that defeat each other, a layer that may undo
# what one above needs. The chain's other notes ("order: ...", "dropped ...") say how a conflict
# was resolved and mark no layer.
_CHAIN_PROBLEM = re.compile(
    r"^(cycle:|self-defeating)|may undo .*, which a layer above needs|, but a layer above needs "
)


def layer_problems(
    network: Network, chain_problems: Sequence[str] = (), verification: object | None = None
) -> dict[int, list[str]]:
    """The problems found in each layer, by layer position.

    From the chain: its cycles, self-defeating subgoals and undone needs that name the layer's
    subgoals (or, for an undone need, its operator). From `verification` (a reflexc.plan.verify.Verification, read by its
    fields, so that fields added later do no harm): the cycles with no way to the goal the layer
    is active in, through the outcomes seen and under the learned model, and whether it is never
    active in the states the data visited.
    """
    found: dict[int, list[str]] = {}

    def add(position: int, text: str) -> None:
        if text not in found.setdefault(position, []):
            found[position].append(text)

    for problem in chain_problems:
        text = str(problem)
        if not _CHAIN_PROBLEM.search(text):
            continue
        tokens = [token.strip(",;:()") for token in text.split()]
        undo = " may undo " in text  # names the operator that undoes; the others, subgoals
        for i, layer in enumerate(network.layers):
            if (layer.operator == tokens[0]) if undo else (str(layer.subgoal) in tokens):
                add(i, text)
    if verification is not None:
        positions: dict[str, list[int]] = {}
        for i, layer in enumerate(network.layers):
            positions.setdefault(layer.name, []).append(i)

        def mark_cycles(traps: Any, where: str) -> None:
            for trap in traps or ():
                n = int(getattr(trap, "states", 0))
                actions = ", ".join(map(str, getattr(trap, "actions", ()))) or "none"
                text = f"{where}active in a cycle of {n} state{'s' * (n != 1)} with no way to the goal (actions {actions})"
                for name in getattr(trap, "layers", ()) or ():
                    for i in positions.get(str(name), []):
                        add(i, text)

        mark_cycles(getattr(verification, "traps", ()), "")
        for name in getattr(verification, "never_active", ()) or ():
            for i in positions.get(str(name), []):
                add(i, "never active in any state the data visited")
        mark_cycles(getattr(getattr(verification, "model", None), "traps", ()), "under the learned model, ")
    return found


def leaf_actions(root: Node) -> list[tuple[str | None, list[str]]]:
    """A tree's leaves grouped by the action they issue (None: no action needed): each action
    with its leaves' node ids, in the order the tree lists them (branches, then the default)."""
    groups: dict[str | None, list[str]] = {}
    stack: list[Node] = [root]
    while stack:
        node = stack.pop()
        if isinstance(node, Leaf):
            groups.setdefault(node.action, []).append(node.node_id)
            continue
        stack.append(node.default)
        stack.extend(child for _, child in reversed(node.branches))
    return list(groups.items())


def _issues(layer: Layer) -> list[str]:
    """What a layer's box says it issues: its fixed action, or each action of its tree with the
    ids of the leaves that issue it (the node ids explain() and controller.py use)."""
    if layer.action is not None:
        return [f"action {layer.action}"]
    if layer.tree is None:
        return ["no action"]
    lines = [f"tree for {layer.tree.pattern}:"]
    for action, ids in leaf_actions(layer.tree.root):
        what = action if action is not None else "no action needed"
        marks = [f"#{node_id}" for node_id in ids]
        for start in range(0, len(marks), 6):  # six ids a line keeps a wide tree's box narrow
            lead = f"{what}: " if start == 0 else "  "
            lines.append(lead + " ".join(marks[start : start + 6]))
    return lines


def _reads(layer: Layer) -> list[str]:
    """The sensors a layer reads: its condition's, its subgoal's and its tree's splits'."""
    names = [lit.sensor for lit in layer.condition.literals] + [layer.subgoal.sensor]
    stack: list[Node] = [layer.tree.root] if layer.tree is not None else []
    while stack:
        node = stack.pop()
        if isinstance(node, Split):
            names.append(node.sensor)
            stack.append(node.default)
            stack.extend(child for _, child in node.branches)
    return list(dict.fromkeys(names))


def _html_text(value: object) -> str:
    """Text for an HTML-like label: markup characters as entities, a newline a line break,
    other control characters shown as \\xNN."""
    text = str(value).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")
    text = _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", text)
    return text.replace("\r\n", "\n").replace("\r", "\n").replace("\n", "<BR/>")


def _table(fill: str, border: int, color: str, *fields: Sequence[object]) -> str:
    """An HTML-like label: one cell per field, stacked, each field's lines one under another.
    Not a record: Graphviz keeps a column of records in order only with HTML-like labels."""
    rows = "".join(
        f"<TR><TD>{'<BR/>'.join(_html_text(line) for line in field)}</TD></TR>" for field in fields
    )
    return (
        f'<<TABLE BORDER="{border}" CELLBORDER="1" CELLSPACING="0" CELLPADDING="3" '
        f'BGCOLOR="{fill}" COLOR="{color}">{rows}</TABLE>>'
    )


def _sensor_id(name: str) -> str:
    return _id("sensor:", name)


def _small_circle(text: str) -> str:
    return _attrs(shape="circle", label=_label(text), width="0.32", fixedsize="true")


def network_dot(network: Network, problems: Mapping[int, Sequence[str]] | None = None) -> str:
    """The reflexion network wired as the paper's Fig. 13.

    The sensors, on the left, feed each layer that reads them. One box per layer gives its
    subgoal, its condition, and its action or its tree's actions with the ids of the leaves that
    issue them. Each layer's output enters the output line at a suppression node S, where it
    replaces what comes from the layers below while the layer is active; the highest layer
    enters last, nearest the actuators, and the goal inhibits the line (I). `problems`, from
    `layer_problems`, marks layers in red and lists each problem in the legend.
    """
    problems = problems or {}
    layers = network.layers
    lines = _header(
        "reflexion network",
        network.metadata,
        [
            "rankdir=LR;",
            "newrank=true;",
            "nodesep=0.3;",
            "ranksep=0.8;",
            'fontname="Helvetica";',
            'node [fontname="Helvetica", fontsize=11];',
            'edge [fontname="Helvetica", fontsize=9];',
        ],
    )
    lines += ["  subgraph cluster_sensors {", '    label="sensors";', '    color="#999999";']
    for s in network.sensors:
        kind = ["goal sensor"] if s.goal else ["history"] if s.history else []
        label = _label(s.name, "{" + ", ".join(map(str, s.domain)) + "}", *kind)
        style = _attrs(shape="box", style='"rounded,filled"', fillcolor=_label(SENSOR_FILL), label=label)
        lines.append(f"    {_sensor_id(s.name)} {style};")
    lines.append("  }")

    legend_problems: list[str] = []
    numbers: dict[int, list[int]] = {}
    for i in sorted(problems):
        for text in problems[i]:
            legend_problems.append(f"P{len(legend_problems) + 1}: layer {i}, {text}")
            numbers.setdefault(i, []).append(len(legend_problems))
    goal = _attrs(shape="doubleoctagon", label=_label("GOAL", str(network.goal)))
    lines.append(f"  {GOAL_ID} {goal};")
    for i, layer in enumerate(layers):
        fill = SOURCE_FILL["known"] if layer.action is not None else SOURCE_FILL["learned"]
        fields = [[f"{i}  achieve {layer.subgoal}"], [f"IF {layer.condition}"], _issues(layer)]
        border, color = 1, "#000000"
        if i in numbers:
            fields.append(["problem " + ", ".join(f"P{n}" for n in numbers[i])])
            border, color = 4, SUPPRESSION_COLOR
        label = _table(fill, border, color, *fields)
        lines.append(f"  {_layer_id(i)} {_attrs(shape='plaintext', margin='0', label=label)};")
    if network.fallback is not None:
        lines.append(
            f"  {NONE_ID} {_attrs(shape='note', label=_label('no layer active', f'fallback {network.fallback}'))};"
        )

    # The output line: S_i beside layer i (one for every layer but the lowest, which only the
    # fallback lies below), then the goal's inhibitor I, then the actuators.
    s_ids = [f'"s{i}"' for i in range(len(layers))]
    lowest_s = len(layers) - 1 if network.fallback is not None else len(layers) - 2
    for i in range(lowest_s + 1):
        lines.append(f"  {s_ids[i]} {_small_circle('S')};")
    lines.append(f'  "inhibit" {_small_circle("I")};')
    lines.append(
        f'  "actuators" {_attrs(shape="box3d", label=_label("actuators", ", ".join(network.actions)))};'
    )

    column = [GOAL_ID, *(_layer_id(i) for i in range(len(layers)))]
    column += [NONE_ID] if network.fallback is not None else []
    lines.append("  { rank=same; " + " ".join(f"{n};" for n in column) + " }")
    for upper, lower in zip(column, column[1:]):  # keeps the column in priority order
        lines.append(f"  {upper} -> {lower} {_attrs(style='invis')};")
    lines.append("  { rank=same; " + " ".join(f"{n};" for n in ['"inhibit"', *s_ids[: lowest_s + 1]]) + " }")

    for i, layer in enumerate(layers):
        for name in _reads(layer):
            if any(s.name == name for s in network.sensors):
                lines.append(
                    f"  {_sensor_id(name)} -> {_layer_id(i)} {_attrs(color=_label(WIRE_COLOR), arrowsize='0.5')};"
                )
    # The line runs upward, from the lowest source to the actuators; an edge up the line is
    # written downward with dir=back, so that the layout keeps layer 0 on top.
    red = _label(SUPPRESSION_COLOR)
    if lowest_s >= 0:
        base = NONE_ID if network.fallback is not None else _layer_id(len(layers) - 1)
        lines.append(f"  {base} -> {s_ids[lowest_s]};")
        for i in range(lowest_s, -1, -1):
            lines.append(f"  {_layer_id(i)} -> {s_ids[i]} {_attrs(color=red, penwidth='1.6')};")
            above = s_ids[i - 1] if i > 0 else '"inhibit"'
            lines.append(f"  {above} -> {s_ids[i]} {_attrs(dir='back')};")
    elif layers:
        lines.append(f'  {_layer_id(0)} -> "inhibit";')
    elif network.fallback is not None:
        lines.append(f'  {NONE_ID} -> "inhibit";')
    lines.append(f'  {GOAL_ID} -> "inhibit" {_attrs(arrowhead="odot", color=red, style="dashed")};')
    lines.append('  "inhibit" -> "actuators";')

    legend = [
        "grey: the sensors each layer reads (condition, subgoal, tree)",
        "a layer is active when its condition holds and its subgoal does not",
        "S: suppression node; an active layer's action replaces what comes from below",
        "I: while the goal holds, no action goes out",
        "#id: the tree leaves issuing an action (node ids of explain() and controller.py)",
    ]
    if legend_problems:
        legend.append("red border: a problem found in the chain or by verification")
        legend += legend_problems
    lines.append(f'  "legend" {_attrs(shape="note", fontsize="9", label=_label(*legend))};')
    lines.append("}")
    return "\n".join(lines) + "\n"


def node_name(node_id: str) -> str:
    """The name tree_dot gives a tree node in the DOT text (and Graphviz puts in the SVG's
    <title>), unquoted; for the first node of that id when a hand-made tree repeats one."""
    return _id("n:", node_id)[1:-1]


# --- one decision tree (Fig. 11) ----------------------------------------------------------------


def tree_dot(tree: Tree, title: str | None = None) -> str:
    """A layer's decision tree in the style of Fig. 11: splits by sensor, branches by value.

    Leaves show the action (or "no action needed") with samples and successes; the default
    branch (a value no branch names) is dashed. Walked with an explicit stack: learned trees
    can be deeper than Python's recursion limit.
    """
    caption = _label(
        title or f"tree for {tree.pattern}",
        f"{tree.training_rows} training rows, accuracy {tree.training_accuracy:.2f}",
    )
    lines = _header(
        "decision tree",
        {},
        [
            "rankdir=TB;",
            'fontname="Helvetica";',
            'node [fontname="Helvetica", fontsize=11];',
            'edge [fontname="Helvetica", fontsize=10];',
            f"label={caption};",
            "labelloc=t;",
        ],
    )
    used: dict[str, int] = {}

    def node_id(node: Node) -> str:
        # A hand-made tree may repeat a node id; the later ones get #2, #3 in walk order.
        n = used.get(node.node_id, 0) + 1
        used[node.node_id] = n
        return _id("n:", node.node_id if n == 1 else f"{node.node_id}#{n}")

    edges: list[str] = []
    stack: list[tuple[Node, str]] = [(tree.root, node_id(tree.root))]
    while stack:
        node, ident = stack.pop()
        if isinstance(node, Leaf):
            action = node.action if node.action is not None else "no action needed"
            label = _label(action, f"samples {node.samples}, successes {node.successes}")
            fill = SOURCE_FILL["given"] if node.action is None else SOURCE_FILL["known"]
            lines.append(
                f"  {ident} {_attrs(shape='box', style='filled', fillcolor=_label(fill), label=label)};"
            )
            continue
        lines.append(
            f"  {ident} {_attrs(shape='ellipse', label=_label(node.sensor, f'{node.samples} samples'))};"
        )
        children: list[tuple[Node, str]] = []
        for value, child in node.branches:
            child_id = node_id(child)
            edges.append(f"  {ident} -> {child_id} {_attrs(label=_label(f'= {value}'))};")
            children.append((child, child_id))
        default_id = node_id(node.default)
        edges.append(f"  {ident} -> {default_id} {_attrs(label=_label('other'), style='dashed')};")
        children.append((node.default, default_id))
        stack.extend(reversed(children))
    lines.extend(edges)
    lines.append("}")
    return "\n".join(lines) + "\n"


# --- the subgoal chain (Fig. 12) ------------------------------------------------------------


@dataclass(frozen=True)
class PlanStep:
    """One step of the chain as the plan diagram needs it, from a Chain or from knowledge.json."""

    subgoal: str
    operator: str
    source: str  # learned, known, given, or "?" when the document does not say
    actions: tuple[str, ...]
    needed_by: str | None


def plan_steps(chain: Chain | Mapping[str, Any]) -> tuple[list[PlanStep], list[tuple[str, str | None]]]:
    """The steps and missing subgoals of a Chain, a knowledge.json document or its "chain" object."""
    if isinstance(chain, Chain):
        steps = [
            PlanStep(str(s.literal), s.operator.name, s.operator.source, s.operator.actions, s.needed_by)
            for s in chain.steps
        ]
        return steps, [(str(lit), by) for lit, by in chain.missing]
    operators: dict[str, Mapping[str, Any]] = {}
    doc: Mapping[str, Any] = chain
    if "chain" in chain:
        operators = {op["name"]: op for op in chain.get("operators", [])}
        doc = chain["chain"]
    steps = []
    for s in doc["steps"]:
        op = operators.get(s["operator"], {})
        steps.append(
            PlanStep(
                str(s["subgoal"]),
                str(s["operator"]),
                str(op.get("source", "?")),
                tuple(str(a) for a in op.get("actions", ())),
                None if s.get("needed_by") is None else str(s["needed_by"]),
            )
        )
    missing = [
        (str(m["subgoal"]), None if m.get("needed_by") is None else str(m["needed_by"]))
        for m in doc.get("missing", [])
    ]
    return steps, missing


def plan_dot(chain: Chain | Mapping[str, Any], goal: str | None = None) -> str:
    """The subgoal chain in the style of Fig. 12: from the goal down to what each subgoal needs.

    `chain` is a Chain, a knowledge.json document or its "chain" object (so a plan can be
    drawn with no logs). Each step shows its priority number, operator and source.
    """
    steps, missing = plan_steps(chain)
    if goal is None and isinstance(chain, Mapping) and "network" in chain:
        goal = ", ".join(
            str(Literal(d["sensor"], d["op"], tuple(d["values"]))) for d in chain["network"].get("goal", [])
        )
    lines = _header(
        "subgoal chain",
        {},
        [
            "rankdir=TB;",
            'fontname="Helvetica";',
            'node [fontname="Helvetica", fontsize=11];',
            'edge [fontname="Helvetica", fontsize=9];',
        ],
    )
    lines.append(f"  {GOAL_ID} {_attrs(shape='doubleoctagon', label=_label('GOAL', goal or 'goal'))};")
    known_ids: dict[str, str] = {}
    for k, step in enumerate(steps):
        ident = _id("s:", step.subgoal)
        known_ids.setdefault(step.subgoal, ident)
        how = f"{step.source}: {', '.join(step.actions)}" if step.actions else step.source
        fill = SOURCE_FILL.get(step.source, "#ffffff")
        label = _label(f"{k}  {step.subgoal}", f"by {step.operator}", how)
        lines.append(f"  {ident} {_attrs(shape='box', style='filled', fillcolor=_label(fill), label=label)};")
    for subgoal, _ in missing:
        ident = _id("m:", subgoal)
        label = _label(subgoal, "no operator achieves it")
        lines.append(
            f"  {ident} {_attrs(shape='box', style='dashed', color=_label(SUPPRESSION_COLOR), label=label)};"
        )

    def parent(needed_by: str | None) -> str:
        return GOAL_ID if needed_by is None else known_ids.get(needed_by, GOAL_ID)

    for step in steps:
        lines.append(
            f"  {parent(step.needed_by)} -> {known_ids[step.subgoal]} {_attrs(label=_label('needs'))};"
        )
    for subgoal, needed_by in missing:
        lines.append(
            f"  {parent(needed_by)} -> {_id('m:', subgoal)} "
            + _attrs(label=_label("needs"), style="dashed", color=_label(SUPPRESSION_COLOR))
            + ";"
        )
    lines.append("}")
    return "\n".join(lines) + "\n"


_FILE_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def tree_file_stems(network: Network) -> list[tuple[Layer, str]]:
    """The layers with a tree and their file names: the layer name made filename-safe, with
    -2, -3 added (in layer order) where two names come out the same."""
    out: list[tuple[Layer, str]] = []
    seen: set[str] = set()
    for i, layer in enumerate(network.layers):
        if layer.tree is None:
            continue
        stem = _FILE_UNSAFE.sub("_", layer.name).strip("._") or f"layer{i}"
        candidate, n = stem, 1
        while candidate.lower() in seen:  # lower(): case-insensitive file systems collide too
            n += 1
            candidate = f"{stem}-{n}"
        seen.add(candidate.lower())
        out.append((layer, candidate))
    return out
