"""The target-neutral lowering of a Network that every code emitter renders: validated, indexed, flat."""

from __future__ import annotations

import keyword
import math
import unicodedata
from dataclasses import dataclass
from typing import Mapping, Union

from reflexc.ir import ANY, EQ, NE, OPS, UNCHANGED, Leaf, Literal, Network, Pattern, Split, Value
from reflexc.spec.model import DEFAULTS

DISCRETE = "discrete"  # the raw reading is an integer in the domain
SIGN = "sign"  # "-", "0" or "+" around a dead band
BINS = "bins"  # the first label whose threshold the reading is below, else the last label

# A value a code emitter can write as a literal of its target (metadata, prediction tables).
Datum = Union[None, bool, int, float, str, list, tuple, dict]


@dataclass(frozen=True)
class SensorCode:
    """One sensor, ready to quantize: its position in the state and how a reading becomes a value."""

    index: int
    name: str
    kind: str  # DISCRETE, SIGN or BINS
    domain: tuple[int, ...] = ()  # DISCRETE: the allowed readings, in declaration order
    deadband: float = 0.0  # SIGN
    bins: tuple[tuple[float, str], ...] = ()  # BINS: (threshold, label), tried in order
    last_label: str = ""  # BINS: the label of a reading below no threshold
    history: bool = False  # a change of this sensor alone does not end a movement

    @property
    def values(self) -> tuple[Value, ...]:
        """The symbolic values a reading of this sensor can quantize to, in declaration order."""
        if self.kind == DISCRETE:
            return self.domain
        if self.kind == SIGN:
            return ("-", "0", "+")
        return tuple(label for _, label in self.bins) + (self.last_label,)


@dataclass(frozen=True)
class CheckCode:
    """What the knowledge predicts for one sensor after one action: per value before, the values allowed after.

    It is the "predictions" metadata table ("action|sensor|value before" -> values after) keyed by
    the typed values a state holds, so that a controller looks it up without formatting a key.
    """

    action: str
    sensor: int
    allowed: tuple[tuple[Value, tuple[Value, ...]], ...]  # (value before, the allowed values after)
    # An entry for every value before, each allowing every value after: a check that always holds.
    always_holds: bool = False


@dataclass(frozen=True)
class Test:
    """A literal that can fail: the value of sensor `sensor` compared by `op` (EQ, NE or IN) with `values`."""

    sensor: int
    op: str
    values: tuple[Value, ...]
    text: str  # str() of the Literal it came from


@dataclass(frozen=True)
class NodeCode:
    """One tree node at `position` of its tree's preorder table; `sensor` is None for a leaf."""

    position: int
    node_id: str
    depth: int  # tests from the root to this node
    parent: int  # the parent's position; -1 for the root
    via: Value | None  # the parent's branch value that leads here; None: its default (or the root)
    sensor: int | None = None
    branches: tuple[tuple[Value, int], ...] = ()  # (value, child position); first match wins
    default: int = -1  # child position for a value not in `branches`
    action: str | None = None  # leaf only
    samples: int = 0
    successes: int = 0


@dataclass(frozen=True)
class TreeCode:
    """A decision tree flattened to a preorder node table (position 0 is the root)."""

    pattern: str
    nodes: tuple[NodeCode, ...]
    depth: int  # most tests on a root-to-leaf path
    sensors: tuple[int, ...]  # the sensors it tests, ascending

    @property
    def may_decline(self) -> bool:
        """Whether some leaf says "no action needed" (action None)."""
        return any(n.sensor is None and n.action is None for n in self.nodes)


@dataclass(frozen=True)
class LayerCode:
    """One layer: it matches when all of `condition` holds and `subgoal` does not."""

    position: int  # in priority order, 0 first
    name: str
    condition: tuple[Test, ...]  # ANY and UNCHANGED literals dropped: they always hold
    subgoal: Test | None  # None: the subgoal always holds, so the layer never matches
    subgoal_text: str
    operator: str
    action: str | None  # a high-level action that achieves the subgoal, or None: `tree` chooses
    tree: TreeCode | None


@dataclass(frozen=True)
class Program:
    """Everything a controller needs, checked: what emitters render instead of the Network."""

    sensors: tuple[SensorCode, ...]
    actions: tuple[str, ...]
    goal: tuple[Test, ...]  # empty: the goal always holds
    goal_text: str
    layers: tuple[LayerCode, ...]
    fallback: str | None
    metadata: tuple[tuple[str, Datum], ...]  # sorted by key; "predictions" left out, layer_count added
    predictions: tuple[tuple[str, tuple[Value, ...]], ...]  # "action|sensor|value_before" -> allowed after
    restart_fraction: float
    min_checks: int = 20
    # needs_relearning's second test (None: none): the mean contradicted share of the last
    # episode_window episodes with episode_min_checks checks, once episodes_needed had them.
    relearn_fraction: float | None = None
    episode_window: int = 10
    episode_min_checks: int = 5
    episodes_needed: int = 5
    checks: tuple[CheckCode, ...] = ()  # `predictions` by action (in `actions` order), then sensor
    cycle_escape: str | None = None  # Controller.act: the action that breaks a limit cycle
    escape: TreeCode | None = None  # ...or the escape tree learned from the data, when none is named
    cycle_escape_moves: int = 2
    cycle_repeats: int = 3


def identifier(name: str, what: str) -> str:
    """`name` if it can stand as an identifier in generated code as it is, else ValueError."""
    if (
        type(name) is not str
        or not name.isidentifier()
        or keyword.iskeyword(name)
        or unicodedata.normalize("NFKC", name) != name
    ):
        raise ValueError(
            f"{what} {name!r} is not a plain identifier; it cannot name a variable in generated code"
        )
    return name


def _text(value: object, what: str) -> str:
    if not isinstance(value, str):
        raise ValueError(f"{what} {value!r} is not a string")
    return str.__str__(value)


def _value(value: object, what: str) -> Value:
    if isinstance(value, bool):
        return bool(value)
    if isinstance(value, int):
        return int.__index__(value)
    if isinstance(value, str):
        return str.__str__(value)
    raise ValueError(f"{what}: {value!r} is not a symbolic value (an int or a string)")


def _number(value: object, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
        raise ValueError(f"{what}: {value!r} is not a number")
    return float(value)


def _datum(value: object, what: str) -> Datum:
    """A plain copy of a metadata value, or ValueError if it is not a literal of basic types."""
    if value is None or isinstance(value, bool):
        return value
    if isinstance(value, int):
        return int.__index__(value)
    if isinstance(value, float):
        return float.__float__(value)
    if isinstance(value, str):
        return str.__str__(value)
    if isinstance(value, (list, tuple)):
        items = [_datum(item, what) for item in value]
        return items if isinstance(value, list) else tuple(items)
    if isinstance(value, Mapping):
        out = {}
        for key in value:
            if not isinstance(key, str):
                raise ValueError(f"{what}: key {key!r} is not a string")
            out[str.__str__(key)] = _datum(value[key], f"{what}[{key!r}]")
        return dict(sorted(out.items()))
    raise ValueError(f"{what}: {value!r} ({type(value).__name__}) cannot be written as a literal")


class _Lowering:
    def __init__(self, network: Network):
        self.network = network
        self.actions = tuple(_text(a, "action") for a in network.actions)
        self.index: dict[str, int] = {}
        for i, s in enumerate(network.sensors):
            name = identifier(s.name, "sensor name")
            if name in self.index:
                raise ValueError(f"sensor {name!r} is declared twice")
            self.index[name] = i

    def sensor(self, name: str, where: str) -> int:
        if name not in self.index:
            raise ValueError(f"{where}: unknown sensor {name!r}")
        return self.index[name]

    def action(self, action: object, where: str) -> str:
        text = _text(action, f"{where}: action")
        if text not in self.actions:
            raise ValueError(
                f"{where}: action {text!r} is not one of the network's actions {list(self.actions)}"
            )
        return text

    def test(self, lit: Literal, where: str) -> Test | None:
        """The literal as a Test, or None when it always holds (ANY, UNCHANGED)."""
        sensor = self.sensor(lit.sensor, where)
        if lit.op not in OPS:
            raise ValueError(f"{where}: unknown operator {lit.op!r} on sensor {lit.sensor!r}")
        if lit.op in (ANY, UNCHANGED):
            return None
        values = tuple(_value(v, f"{where}: literal on {lit.sensor!r}") for v in lit.values)
        if lit.op in (EQ, NE):
            if not values:
                raise ValueError(f"{where}: literal on {lit.sensor!r} has no value")
            values = values[:1]
        return Test(sensor, lit.op, values, _text(str(lit), "literal"))

    def pattern(self, pattern: Pattern, where: str) -> tuple[Test, ...]:
        tests = (self.test(lit, where) for lit in pattern.literals)
        return tuple(t for t in tests if t is not None)

    def sensors(self) -> tuple[SensorCode, ...]:
        out = []
        for i, s in enumerate(self.network.sensors):
            where = f"sensor {s.name!r}"
            q = s.quantization
            if q is None:
                domain = tuple(_value(v, f"{where}: domain") for v in s.domain)
                if any(isinstance(v, str) for v in domain):
                    raise ValueError(f"{where}: a discrete domain holds only integers, not {list(s.domain)}")
                out.append(SensorCode(i, s.name, DISCRETE, tuple(int(v) for v in domain), history=s.history))
            elif q.kind == SIGN:
                out.append(
                    SensorCode(i, s.name, SIGN, deadband=_number(q.deadband, where), history=s.history)
                )
            elif q.kind == BINS:
                labels = tuple(_text(label, f"{where}: label") for label in q.labels)
                if not labels:
                    raise ValueError(f"{where}: bins without labels")
                bins = tuple(
                    (_number(t, f"{where}: threshold"), label) for t, label in zip(q.thresholds, labels)
                )
                out.append(SensorCode(i, s.name, BINS, bins=bins, last_label=labels[-1], history=s.history))
            else:
                raise ValueError(f"{where}: unknown quantization {q.kind!r}")
        return tuple(out)

    # Long on purpose: one walk over the tree with an explicit stack (no tree is too deep for it)
    # that numbers the nodes and checks each as it lowers it.
    def tree(self, pattern: str, root: Split | Leaf, where: str) -> TreeCode:
        """Flatten a tree into preorder without recursion, so no depth breaks the compiler."""
        # Work items: (node, depth, parent position, slot in the parent: branch number or -1, branch value).
        work: list[tuple[object, int, int, int, Value | None]] = [(root, 0, -1, -1, None)]
        found: list[tuple[object, int, int, Value | None]] = []
        children: list[list[int]] = []
        defaults: list[int] = []
        kept: list[tuple[Value, ...]] = []
        while work:
            node, depth, parent, slot, via = work.pop()
            position = len(found)
            found.append((node, depth, parent, via))
            children.append([])
            defaults.append(-1)
            kept.append(())
            if parent >= 0:
                if slot < 0:
                    defaults[parent] = position
                else:
                    children[parent][slot] = position
            if isinstance(node, Leaf):
                continue
            if not isinstance(node, Split):
                raise ValueError(f"{where}: {node!r} is neither a Split nor a Leaf")
            self.sensor(node.sensor, f"{where}, node {node.node_id!r}")
            reachable: list[tuple[Value, object]] = []
            for raw, child in node.branches:
                value = _value(raw, f"{where}, node {node.node_id!r}: branch")
                if value not in [v for v, _ in reachable]:  # a repeated value is never reached
                    reachable.append((value, child))
            kept[position] = tuple(v for v, _ in reachable)
            children[position] = [-1] * len(reachable)
            work.append((node.default, depth + 1, position, -1, None))
            for slot_, (value, kid) in reversed(list(enumerate(reachable))):
                work.append((kid, depth + 1, position, slot_, value))
        nodes: list[NodeCode] = []
        for position, (item, depth, parent, via) in enumerate(found):
            node_id = _text(getattr(item, "node_id", None), f"{where}: node id")
            if isinstance(item, Leaf):
                action = (
                    None if item.action is None else self.action(item.action, f"{where}, node {node_id!r}")
                )
                nodes.append(
                    NodeCode(
                        position,
                        node_id,
                        depth,
                        parent,
                        via,
                        action=action,
                        samples=int(item.samples),
                        successes=int(item.successes),
                    )
                )
            else:
                assert isinstance(item, Split)
                nodes.append(
                    NodeCode(
                        position,
                        node_id,
                        depth,
                        parent,
                        via,
                        sensor=self.index[item.sensor],
                        branches=tuple(zip(kept[position], children[position])),
                        default=defaults[position],
                        samples=int(item.samples),
                    )
                )
        depth = max(n.depth for n in nodes)
        sensors = tuple(sorted({n.sensor for n in nodes if n.sensor is not None}))
        return TreeCode(pattern, tuple(nodes), depth, sensors)

    def layers(self) -> tuple[LayerCode, ...]:
        out = []
        for position, layer in enumerate(self.network.layers):
            name = _text(layer.name, "layer name")
            where = f"layer {position} {name!r}"
            condition = self.pattern(layer.condition, where)
            subgoal = self.test(layer.subgoal, where)
            action = None if layer.action is None else self.action(layer.action, where)
            tree = None
            if action is None:
                if layer.tree is None:
                    raise ValueError(f"{where}: neither an action nor a tree")
                tree = self.tree(_text(layer.tree.pattern, f"{where}: tree"), layer.tree.root, where)
            out.append(
                LayerCode(
                    position,
                    name,
                    condition,
                    subgoal,
                    _text(str(layer.subgoal), "literal"),
                    _text(layer.operator, f"{where}: operator"),
                    action,
                    tree,
                )
            )
        return tuple(out)

    def predictions(self) -> tuple[tuple[str, tuple[Value, ...]], ...]:
        table = self.network.metadata.get("predictions", {})
        if not isinstance(table, Mapping):
            raise ValueError(f"metadata 'predictions': {table!r} is not a mapping")
        out = []
        for key in table:
            where = f"metadata 'predictions'[{key!r}]"
            key = _text(key, f"{where}: key")
            allowed = table[key]
            if isinstance(allowed, (str, bytes)) or not isinstance(allowed, (list, tuple)):
                raise ValueError(f"{where}: {allowed!r} is not a list of values")
            out.append((key, tuple(_value(v, where) for v in allowed)))
        return tuple(sorted(out))

    def checks(
        self, sensors: tuple[SensorCode, ...], predictions: tuple[tuple[str, tuple[Value, ...]], ...]
    ) -> tuple[CheckCode, ...]:
        """`predictions` as CheckCodes: the table's entries that a state can look up, typed.

        A controller looks up "action|sensor|value before" for the values a state holds and
        compares the value after by its text, so an entry is found here the same way: by
        formatting each (action, sensor, value) a state can hold. An entry no state can look
        up is never consulted, so it is left out; a value after becomes the state's value whose
        text it has (in the table's order), and one that no state holds can never match, so it
        is left out too.
        """
        table = dict(predictions)
        out = []
        for action in self.actions:
            for s in sensors:
                by_text: dict[str, Value] = {}  # a state's value by its text; the first of equal texts wins
                for value in s.values:
                    by_text.setdefault(str(value), value)
                allowed = []
                for text, before in by_text.items():
                    after = table.get(f"{action}|{s.name}|{text}")
                    if after is not None:
                        found = (by_text[str(v)] for v in after if str(v) in by_text)
                        allowed.append((before, tuple(dict.fromkeys(found))))
                if allowed:
                    values = set(by_text.values())
                    always = len(allowed) == len(values) and all(set(a) == values for _, a in allowed)
                    out.append(CheckCode(action, s.index, tuple(allowed), always))
        return tuple(out)


def lower(network: Network) -> Program:
    """Check `network` and lower it to a Program; ValueError says what a code emitter cannot write."""
    lowering = _Lowering(network)
    sensors = lowering.sensors()
    goal = lowering.pattern(network.goal, "goal")
    layers = lowering.layers()
    fallback = None if network.fallback is None else lowering.action(network.fallback, "fallback")
    predictions = lowering.predictions()
    metadata = {}
    for key in network.metadata:
        if not isinstance(key, str):
            raise ValueError(f"metadata key {key!r} is not a string")
        if key != "predictions":
            metadata[str.__str__(key)] = _datum(network.metadata[key], f"metadata {key!r}")
    metadata["layer_count"] = len(layers)
    fraction = _number(
        network.metadata.get("restart_fraction", DEFAULTS.restart_fraction), "metadata 'restart_fraction'"
    )
    escape = network.metadata.get("cycle_escape") or None
    if escape is not None and escape not in lowering.actions:
        raise ValueError(f"metadata 'cycle_escape' {escape!r} is not one of the network's actions")
    moves = network.metadata.get("cycle_escape_moves", DEFAULTS.cycle_escape_moves)
    repeats = network.metadata.get("cycle_repeats", DEFAULTS.cycle_repeats)
    relearn = network.metadata.get("relearn_fraction")
    relearn_fraction = None if relearn is None else _number(relearn, "metadata 'relearn_fraction'")
    episodes = network.metadata.get("check_episodes", DEFAULTS.check_episodes)
    episode_min = network.metadata.get("check_episode_min", DEFAULTS.check_episode_min)
    needed = network.metadata.get("check_episodes_needed", DEFAULTS.check_episodes_needed)
    for name, value in (
        ("cycle_escape_moves", moves),
        ("cycle_repeats", repeats),
        ("check_episodes", episodes),
        ("check_episode_min", episode_min),
        ("check_episodes_needed", needed),
    ):
        if type(value) is not int or value < 1:
            raise ValueError(f"metadata {name!r} must be a positive int, not {value!r}")
    return Program(
        sensors=sensors,
        actions=lowering.actions,
        goal=goal,
        goal_text=_text(str(network.goal), "goal"),
        layers=layers,
        fallback=fallback,
        metadata=tuple(sorted(metadata.items())),
        predictions=predictions,
        restart_fraction=fraction,
        relearn_fraction=relearn_fraction,
        episode_window=int(episodes),  # type: ignore[call-overload]
        episode_min_checks=int(episode_min),  # type: ignore[call-overload]
        episodes_needed=int(needed),  # type: ignore[call-overload]
        checks=lowering.checks(sensors, predictions),
        cycle_escape=None if escape is None else str.__str__(escape),
        escape=None
        if network.escape is None
        else lowering.tree(network.escape.pattern, network.escape.root, "the escape tree"),
        cycle_escape_moves=int(moves),  # type: ignore[call-overload]
        cycle_repeats=int(repeats),  # type: ignore[call-overload]
    )
