"""knowledge.json: the compiled network, operators and chain as versioned JSON, and back."""

from __future__ import annotations

import json
from typing import Any

from reflexc.errors import Position, ReflexcError
from reflexc.ir import (
    Layer,
    Leaf,
    Literal,
    Network,
    Node,
    Operator,
    Pattern,
    Quantization,
    SensorIR,
    Split,
    Tree,
)
from reflexc.plan.network import Knowledge

KNOWLEDGE_VERSION = 1


def _lit(lit: Literal) -> dict[str, Any]:
    return {"sensor": lit.sensor, "op": lit.op, "values": list(lit.values)}


def _pat(p: Pattern) -> list[dict[str, Any]]:
    return [_lit(lit) for lit in p.literals]


def _node(n: Node) -> dict[str, Any]:
    if isinstance(n, Leaf):
        return {"id": n.node_id, "action": n.action, "samples": n.samples, "successes": n.successes}
    return {
        "id": n.node_id,
        "sensor": n.sensor,
        "samples": n.samples,
        "branches": [[v, _node(c)] for v, c in n.branches],
        "default": _node(n.default),
    }


def _operator(op: Operator) -> dict[str, Any]:
    return {
        "name": op.name,
        "effect": _lit(op.effect),
        "pre": _pat(op.pre),
        "post": _pat(op.post),
        "actions": list(op.actions),
        "source": op.source,
        "support": op.support,
        "tries": op.tries,
        "contradictions": op.contradictions,
    }


def network_to_dict(net: Network) -> dict[str, Any]:
    return {
        "sensors": [
            {
                "name": s.name,
                "domain": list(s.domain),
                "goal": s.goal,
                "history": s.history,
                "quantization": None
                if s.quantization is None
                else {
                    "kind": s.quantization.kind,
                    "deadband": s.quantization.deadband,
                    "thresholds": list(s.quantization.thresholds),
                    "labels": list(s.quantization.labels),
                },
            }
            for s in net.sensors
        ],
        "actions": list(net.actions),
        "goal": _pat(net.goal),
        "fallback": net.fallback,
        "layers": [
            {
                "index": layer.index,
                "name": layer.name,
                "condition": _pat(layer.condition),
                "subgoal": _lit(layer.subgoal),
                "operator": layer.operator,
                "action": layer.action,
                "tree": _tree(layer.tree),
            }
            for layer in net.layers
        ],
        "escape": _tree(net.escape),
        "metadata": dict(net.metadata),
    }


def _tree(tree: Tree | None) -> dict[str, Any] | None:
    if tree is None:
        return None
    return {
        "pattern": tree.pattern,
        "training_rows": tree.training_rows,
        "training_accuracy": tree.training_accuracy,
        "root": _node(tree.root),
    }


def knowledge_to_json(k: Knowledge) -> str:
    doc = {
        "reflexc_knowledge": KNOWLEDGE_VERSION,
        "spec": k.spec_name,
        "spec_sha256": k.spec_sha256,
        "transitions": k.transitions,
        "operators": [_operator(op) for op in k.generalization.operators],
        "chain": {
            "complete": k.chain.complete,
            "steps": [
                {"subgoal": str(s.literal), "operator": s.operator.name, "needed_by": s.needed_by}
                for s in k.chain.steps
            ],
            "missing": [{"subgoal": str(lit), "needed_by": by} for lit, by in k.chain.missing],
            "problems": list(k.chain.problems),
        },
        "network": network_to_dict(k.network),
    }
    if k.policy is not None:
        doc["policy"] = {
            "states": k.policy.states,
            "goal_states": k.policy.goal_states,
            "solved": k.policy.solved,
            "visited": k.policy.visited,
            "visited_solved": k.policy.visited_solved,
        }
    return json.dumps(doc, indent=1, sort_keys=True) + "\n"


def _unlit(d: dict[str, Any]) -> Literal:
    return Literal(d["sensor"], d["op"], tuple(d["values"]))


def _unpat(items: list[dict[str, Any]]) -> Pattern:
    return Pattern(tuple(_unlit(d) for d in items))


def _unnode(d: dict[str, Any]) -> Node:
    if "sensor" not in d:
        return Leaf(d["id"], d["action"], d["samples"], d["successes"])
    return Split(
        d["id"],
        d["sensor"],
        tuple((v, _unnode(c)) for v, c in d["branches"]),
        _unnode(d["default"]),
        d["samples"],
    )


def network_from_dict(d: dict[str, Any]) -> Network:
    sensors = []
    for s in d["sensors"]:
        q = s["quantization"]
        quant = (
            None
            if q is None
            else Quantization(q["kind"], q["deadband"], tuple(q["thresholds"]), tuple(q["labels"]))
        )
        sensors.append(SensorIR(s["name"], tuple(s["domain"]), quant, s["goal"], s["history"]))
    layers = []
    for layer in d["layers"]:
        tree = _untree(layer["tree"])
        layers.append(
            Layer(
                layer["index"],
                layer["name"],
                _unpat(layer["condition"]),
                _unlit(layer["subgoal"]),
                layer["operator"],
                tree,
                layer["action"],
            )
        )
    return Network(
        tuple(sensors),
        tuple(d["actions"]),
        _unpat(d["goal"]),
        tuple(layers),
        d["fallback"],
        d["metadata"],
        _untree(d.get("escape")),
    )


def _untree(t: dict[str, Any] | None) -> Tree | None:
    if t is None:
        return None
    return Tree(t["pattern"], _unnode(t["root"]), t["training_rows"], t["training_accuracy"])


def parse_knowledge(
    text: str, source: str = "knowledge.json", again: str = "recompile it"
) -> tuple[dict[str, Any], Network]:
    """A knowledge.json text as its document and network; a ReflexcError naming `source` and
    ending in `again` (what to do) for anything else."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ReflexcError(
            f"not a reflexc knowledge file: not valid JSON ({exc.msg}); {again}",
            Position(source, exc.lineno, exc.colno),
        ) from None
    if not isinstance(doc, dict):
        raise ReflexcError(f"{source}: not a reflexc knowledge file (a JSON object was expected); {again}")
    if doc.get("reflexc_knowledge") != KNOWLEDGE_VERSION:
        raise ReflexcError(
            f"{source}: knowledge version {doc.get('reflexc_knowledge')!r} is not supported "
            f"(expected {KNOWLEDGE_VERSION}); {again}"
        )
    try:
        return doc, network_from_dict(doc["network"])
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
        raise ReflexcError(f"{source}: not a reflexc knowledge file (bad {exc}); {again}") from None


def load_network(text: str, source: str = "knowledge.json") -> Network:
    return parse_knowledge(text, source)[1]
