"""Review of a re-learned controller: what changed between two reflexion networks, as readable lines.

Layers are matched by name (a compiled layer is named after its subgoal, "achieve s=v"), so a
layer that moved is reported as moved, not as one removed and one added. Tree nodes are matched
by their path from the root ("tactile=1 > prev_move=(other)"), not by node id: ids are
renumbered whenever a tree is re-learned, paths only when what the tree tests changes.

`review_diff` adds what a reviewer acts on: the chain's completeness before and after, the
verification results when the caller verified both, and per layer how the states it is active
in changed: how many quantized states now get a different action, with examples.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from reflexc.ir import Layer, Leaf, Literal, Network, Node, Pattern, Split, State, Tree, Value
from reflexc.plan.executor import Executor
from reflexc.plan.verify import Verification


def diff_networks(a: Network, b: Network) -> list[str]:
    """The changes from `a` (old) to `b` (new), in a fixed order; [] when they behave alike.

    Order: goal, fallback, sensors, actions; layers removed, added, moved; then, per layer in
    b's order, its subgoal, operator, condition, how it acts, and its tree. Evidence counts
    (samples, successes, training accuracy) and node ids are not compared: they change with
    every re-learning without changing what the controller does.
    """
    out: list[str] = []
    if a.goal.literals != b.goal.literals:
        out.append(f"goal: {a.goal} -> {b.goal}")
    if a.fallback != b.fallback:
        out.append(f"fallback: {a.fallback} -> {b.fallback}")
    out += _names("sensor", [s.name for s in a.sensors], [s.name for s in b.sensors])
    for sa in a.sensors:
        sb = next((s for s in b.sensors if s.name == sa.name), None)
        if sb is not None and (sa.domain, sa.quantization) != (sb.domain, sb.quantization):
            out.append(
                f"sensor {sa.name}: values or quantization changed ({list(sa.domain)} -> {list(sb.domain)})"
            )
    out += _names("action", list(a.actions), list(b.actions))

    keys_a, keys_b = _layer_keys(a.layers), _layer_keys(b.layers)
    common = [k for k in keys_b if k in keys_a]
    for k in keys_a:
        if k not in keys_b:
            out.append(f"layer removed: {_name(k)} (was #{keys_a[k][0]})")
    for k in keys_b:
        if k not in keys_a:
            layer = keys_b[k][1]
            out.append(f"layer added: {_name(k)} at #{keys_b[k][0]}, IF {layer.condition} by {_how(layer)}")
    out += _moves(common, keys_a, keys_b)
    for k in common:
        la, lb = keys_a[k][1], keys_b[k][1]
        out += [f"layer {_name(k)}: {change}" for change in _layer_changes(la, lb)]
    return out


def _names(kind: str, a: Sequence[str], b: Sequence[str]) -> list[str]:
    out = [f"{kind} removed: {n}" for n in a if n not in b]
    out += [f"{kind} added: {n}" for n in b if n not in a]
    common_a = [n for n in a if n in b]
    common_b = [n for n in b if n in a]
    if common_a != common_b:
        out.append(f"{kind}s reordered: {', '.join(common_a)} -> {', '.join(common_b)}")
    return out


# A layer's key: its name, and which occurrence of that name it is (hand-made networks may
# repeat a name; compiled ones never do).
LayerKey = tuple[str, int]


def _layer_keys(layers: Sequence[Layer]) -> dict[LayerKey, tuple[int, Layer]]:
    seen: dict[str, int] = {}
    keys: dict[LayerKey, tuple[int, Layer]] = {}
    for position, layer in enumerate(layers):
        n = seen.get(layer.name, 0)
        seen[layer.name] = n + 1
        keys[(layer.name, n)] = (position, layer)
    return keys


def _name(key: LayerKey) -> str:
    return repr(key[0]) if key[1] == 0 else f"{key[0]!r} (#{key[1] + 1} of that name)"


def _how(layer: Layer) -> str:
    if layer.action is not None:
        return f"action {layer.action}"
    return "tree" if layer.tree is not None else "no action"


def _moves(
    common: list[LayerKey],
    keys_a: dict[LayerKey, tuple[int, Layer]],
    keys_b: dict[LayerKey, tuple[int, Layer]],
) -> list[str]:
    """The fewest layers whose move explains the new order: those off a longest run of layers
    that kept their relative order (a longest increasing subsequence of old positions)."""
    old = [keys_a[k][0] for k in common]  # old positions, in the new order
    # O(n^2) is plenty: networks have tens of layers.
    best = [1] * len(old)
    back = [-1] * len(old)
    for i in range(len(old)):
        for j in range(i):
            if old[j] < old[i] and best[j] + 1 > best[i]:
                best[i], back[i] = best[j] + 1, j
    kept: set[int] = set()
    i = max(range(len(old)), key=lambda n: (best[n], -n), default=-1)
    while i >= 0:
        kept.add(i)
        i = back[i]
    out = []
    for i, k in enumerate(common):
        if i in kept:
            continue
        above = common[i - 1] if i > 0 else None
        where = f"below {_name(above)}" if above is not None else "to the top"
        out.append(f"layer moved: {_name(k)} #{keys_a[k][0]} -> #{keys_b[k][0]} (now {where})")
    return out


def _layer_changes(a: Layer, b: Layer) -> list[str]:
    out = []
    if a.subgoal != b.subgoal:
        out.append(f"subgoal {a.subgoal} -> {b.subgoal}")
    if a.operator != b.operator:
        out.append(f"operator {a.operator} -> {b.operator}")
    out += _condition_changes(a.condition, b.condition)
    if _how(a) != _how(b):
        out.append(f"acts by {_how(a)} -> {_how(b)}")
    if a.tree is not None and b.tree is not None:
        out += _tree_changes(a.tree, b.tree)
    return out


def _condition_changes(a: Pattern, b: Pattern) -> list[str]:
    def by_sensor(p: Pattern) -> dict[str, list[Literal]]:
        out: dict[str, list[Literal]] = {}
        for lit in p.literals:
            out.setdefault(lit.sensor, []).append(lit)
        return out

    sa, sb = by_sensor(a), by_sensor(b)
    out = []
    for sensor in [*sa, *(s for s in sb if s not in sa)]:
        old, new = sa.get(sensor, []), sb.get(sensor, [])
        if old == new:
            continue
        if not old:
            out.append(f"condition added {', '.join(map(str, new))}")
        elif not new:
            out.append(f"condition removed {', '.join(map(str, old))}")
        else:
            out.append(f"condition {', '.join(map(str, old))} -> {', '.join(map(str, new))}")
    return out


_OTHER = "(other)"


def _step(sensor: str, value: Value | None) -> str:
    return f"{sensor}={_OTHER if value is None else value}"


def _path(path: tuple[str, ...]) -> str:
    return "root" if not path else " > ".join(path)


def _what(node: Node) -> str:
    if isinstance(node, Leaf):
        return f"leaf {node.action if node.action is not None else '(no action needed)'}"
    return f"split on {node.sensor}"


def _split(node: Node) -> str:
    """A node with, for a split, its branches one level down: "split on s (s=0: leaf TL, ...)"."""
    if isinstance(node, Leaf):
        return _what(node)
    branches = [f"{_step(node.sensor, v)}: {_what(c)}" for v, c in node.branches]
    branches.append(f"{_step(node.sensor, None)}: {_what(node.default)}")
    return f"{_what(node)} ({'; '.join(branches)})"


def _value_key(value: Value) -> tuple[str, str]:
    # 1 and "1" are different branch values; keep them apart.
    return (type(value).__name__, str(value))


def _tree_changes(a: Tree, b: Tree) -> list[str]:
    """Tree differences by node path, walked with an explicit stack (trees can be deep)."""
    out = []
    stack: list[tuple[tuple[str, ...], Node, Node]] = [((), a.root, b.root)]
    while stack:
        path, na, nb = stack.pop()
        where = f"tree at {_path(path)}"
        if isinstance(na, Leaf) and isinstance(nb, Leaf):
            if na.action != nb.action:
                out.append(f"{where}: {_what(na)} -> {_what(nb)}")
            continue
        if isinstance(na, Leaf) or isinstance(nb, Leaf):
            kind = "split added" if isinstance(na, Leaf) else "split removed"
            out.append(f"{where}: {kind}, {_split(na)} -> {_split(nb)}")
            continue
        assert isinstance(na, Split) and isinstance(nb, Split)
        if na.sensor != nb.sensor:
            out.append(f"{where}: {_what(na)} -> {_split(nb)} (the subtree below is replaced)")
            continue
        ba = {_value_key(v): (v, c) for v, c in na.branches}
        bb = {_value_key(v): (v, c) for v, c in nb.branches}
        children: list[tuple[tuple[str, ...], Node, Node]] = []
        for key, (value, child) in ba.items():
            if key not in bb:
                out.append(f"{where}: branch {_step(na.sensor, value)} removed (was {_split(child)})")
            else:
                children.append(((*path, _step(na.sensor, value)), child, bb[key][1]))
        for key, (value, child) in bb.items():
            if key not in ba:
                out.append(f"{where}: branch {_step(nb.sensor, value)} added ({_split(child)})")
        children.append(((*path, _step(na.sensor, None)), na.default, nb.default))
        stack.extend(reversed(children))
    return out


# ---- what a reviewer acts on -------------------------------------------------------------------

# Behaviour is compared on every combination of sensor values up to this many; beyond, only on
# the states the caller gives (e.g. those of the logs).
MAX_STATES = 200_000
EXAMPLES = 3


@dataclass(frozen=True)
class ChainStatus:
    complete: bool
    missing: tuple[str, ...]
    problems: tuple[str, ...]


@dataclass(frozen=True)
class LayerChange:
    """How one layer's behaviour changed over the compared states."""

    layer: str
    active_before: int  # states where it was the active layer
    active_after: int
    changed: int  # states where it is active before or after and the action differs
    examples: tuple[tuple[str, str | None, str | None], ...]  # (state, action before, after)


@dataclass(frozen=True)
class Review:
    """Everything `reflexc diff` reports."""

    changes: tuple[str, ...]
    chain_before: ChainStatus | None
    chain_after: ChainStatus | None
    verification_before: str | None  # the verification's summary, when the caller verified
    verification_after: str | None
    states: int  # states compared for behaviour (0: not compared)
    basis: str  # which states, or why none
    layers: tuple[LayerChange, ...]

    @property
    def differs(self) -> bool:
        chain = self.chain_before != self.chain_after
        return bool(self.changes or self.layers or chain)


def chain_status(doc: Mapping[str, Any]) -> ChainStatus | None:
    """The chain of a knowledge.json document (or its "chain" object), None without one."""
    chain = doc.get("chain", doc)
    if not isinstance(chain, Mapping) or "steps" not in chain:
        return None
    missing = tuple(str(m.get("subgoal")) for m in chain.get("missing", []) if isinstance(m, Mapping))
    problems = tuple(str(p) for p in chain.get("problems", []))
    return ChainStatus(bool(chain.get("complete")), missing, problems)


def _all_states(net: Network) -> list[State] | None:
    sizes = [len(s.domain) for s in net.sensors]
    if math.prod(sizes) > MAX_STATES:
        return None
    return [tuple(combo) for combo in itertools.product(*(s.domain for s in net.sensors))]


def behaviour_changes(
    a: Network, b: Network, states: Sequence[State] | None = None
) -> tuple[int, str, tuple[LayerChange, ...]]:
    """Per layer (by name, in b's order, then those only in a), the states where it is active
    in a or in b and the action differs; over `states`, or every combination of sensor values
    when there are at most MAX_STATES. Returns (states compared, which states, changes)."""
    if [(s.name, s.domain) for s in a.sensors] != [(s.name, s.domain) for s in b.sensors]:
        return 0, "not compared: the sensors or their values differ", ()
    basis = "the states given"
    if states is None:
        states = _all_states(b)
        basis = "every combination of sensor values"
        if states is None:
            return 0, f"not compared: more than {MAX_STATES} combinations of sensor values", ()
    ea, eb = Executor(a), Executor(b)
    before: dict[str, int] = {}
    after: dict[str, int] = {}
    changed: dict[str, list[tuple[State, str | None, str | None]]] = {}
    names = [s.name for s in b.sensors]
    for state in states:
        da, db = ea.decide_state(state), eb.decide_state(state)
        for name, counts in ((da.layer, before), (db.layer, after)):
            if name is not None:
                counts[name] = counts.get(name, 0) + 1
        if da.action != db.action:
            for name in dict.fromkeys(n for n in (da.layer, db.layer) if n is not None):
                changed.setdefault(name, []).append((state, da.action, db.action))
    order = list(dict.fromkeys([layer.name for layer in b.layers] + [layer.name for layer in a.layers]))
    out = []
    for name in order:
        diffs = changed.get(name, [])
        if not diffs and before.get(name, 0) == after.get(name, 0):
            continue
        examples = tuple(
            (", ".join(f"{n}={v}" for n, v in zip(names, st)), x, y) for st, x, y in diffs[:EXAMPLES]
        )
        out.append(LayerChange(name, before.get(name, 0), after.get(name, 0), len(diffs), examples))
    return len(states), basis, tuple(out)


def review_diff(
    doc_a: Mapping[str, Any],
    a: Network,
    doc_b: Mapping[str, Any],
    b: Network,
    verified: tuple[Verification | None, Verification | None] = (None, None),
    states: Sequence[State] | None = None,
) -> Review:
    """The review of b (new) against a (old): diff_networks' changes, both chains, the
    verifications' summaries (`verified`: reflexc.plan.verify results, or None), and the
    layers whose behaviour changed (`behaviour_changes`)."""
    n, basis, layers = behaviour_changes(a, b, states)

    def summary(v: Verification | None) -> str | None:
        return None if v is None else v.summary()

    return Review(
        tuple(diff_networks(a, b)),
        chain_status(doc_a),
        chain_status(doc_b),
        summary(verified[0]),
        summary(verified[1]),
        n,
        basis,
        layers,
    )


def _chain_text(c: ChainStatus | None) -> str:
    if c is None:
        return "no chain"
    text = "complete" if c.complete else "INCOMPLETE"
    if c.missing:
        text += f" (no operator achieves {', '.join(c.missing)})"
    return text


def review_lines(r: Review) -> list[str]:
    """The review as the lines `reflexc diff` prints, in a fixed order."""
    out = [f"chain: {_chain_text(r.chain_before)} -> {_chain_text(r.chain_after)}"]
    before = set(r.chain_before.problems if r.chain_before else ())
    after = r.chain_after.problems if r.chain_after else ()
    out += [f"chain problem new: {p}" for p in after if p not in before]
    out += [f"chain problem gone: {p}" for p in sorted(before - set(after))]
    if r.verification_before is not None or r.verification_after is not None:
        out.append(f"verification before: {r.verification_before or 'not verified'}")
        out.append(f"verification after: {r.verification_after or 'not verified'}")
    out += list(r.changes)
    if r.states == 0:
        out.append(f"behaviour: {r.basis}")
    elif not r.layers:
        out.append(f"behaviour: the same action in all {r.states} states ({r.basis})")
    else:
        n = len(r.layers)
        out.append(f"behaviour over {r.states} states ({r.basis}): {n} layer{'s' * (n != 1)} changed")
        for c in r.layers:
            out.append(
                f"layer {c.layer!r}: active in {c.active_before} -> {c.active_after} states; "
                f"{c.changed} of its states now get a different action"
            )
            out += [f"  e.g. {state}: {x} -> {y}" for state, x, y in c.examples]
    return out


def review_json(r: Review) -> dict[str, Any]:
    def chain(c: ChainStatus | None) -> dict[str, Any] | None:
        return (
            None
            if c is None
            else {"complete": c.complete, "missing": list(c.missing), "problems": list(c.problems)}
        )

    return {
        "same": not r.differs,
        "changes": list(r.changes),
        "chain": {"before": chain(r.chain_before), "after": chain(r.chain_after)},
        "verification": {"before": r.verification_before, "after": r.verification_after},
        "behaviour": {
            "states": r.states,
            "basis": r.basis,
            "layers": [
                {
                    "layer": c.layer,
                    "active_before": c.active_before,
                    "active_after": c.active_after,
                    "changed": c.changed,
                    "examples": [{"state": s, "before": x, "after": y} for s, x, y in c.examples],
                }
                for c in r.layers
            ],
        },
    }
