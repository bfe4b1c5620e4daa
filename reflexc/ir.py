"""The shared intermediate representation: symbolic states, patterns, operators, trees, layers, network.

Every stage after the spec speaks in these plain frozen dataclasses. This module imports
nothing of reflexc, so the learner, the planner and every code emitter can depend on it
without depending on each other.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Hashable, Iterable, Mapping, Sequence, TypeVar, Union

# A symbolic sensor value: an int for discrete and boolean sensors, a class label
# ("-", "0", "+", or a bin name) for quantized continuous sensors.
Value = Union[int, str]

# A quantized state: one value per sensor, in spec order.
State = tuple[Value, ...]

ANY = "*"  # pattern: any value
UNCHANGED = "**"  # post pattern: same value as before

# Literal operators.
EQ = "="
NE = "!="
IN = "in"
OPS = (EQ, NE, IN, ANY, UNCHANGED)


@dataclass(frozen=True)
class Quantization:
    """How a continuous reading becomes a class label.

    kind "sign": "-" below -deadband, "0" within [-deadband, deadband], "+" above.
    kind "bins": labels[i] for thresholds[i-1] <= x < thresholds[i]
    (len(labels) == len(thresholds) + 1, thresholds strictly increasing).
    """

    kind: str
    deadband: float = 0.0
    thresholds: tuple[float, ...] = ()
    labels: tuple[str, ...] = ()

    @property
    def classes(self) -> tuple[str, ...]:
        if self.kind == "sign":
            return ("-", "0", "+")
        return self.labels

    def classify(self, x: float) -> str:
        if self.kind == "sign":
            if x < -self.deadband:
                return "-"
            if x > self.deadband:
                return "+"
            return "0"
        for threshold, label in zip(self.thresholds, self.labels):
            if x < threshold:
                return label
        return self.labels[-1]


@dataclass(frozen=True)
class SensorIR:
    """What a controller needs to know about one sensor: its name, domain and quantization."""

    name: str
    domain: tuple[Value, ...]  # symbolic values, in declaration order
    quantization: Quantization | None = None  # None: the raw reading is an integer in domain
    goal: bool = False
    history: bool = False  # records the last movement; never ends an action, never a subgoal

    def quantize(self, raw: float) -> Value:
        if self.quantization is not None:
            return self.quantization.classify(float(raw))
        value = int(raw)
        if value != raw or value not in self.domain:
            raise ValueError(f"sensor {self.name!r}: reading {raw!r} is not one of {list(self.domain)}")
        return value


def quantize_readings(sensors: Sequence[SensorIR], readings: Mapping[str, float]) -> State:
    """Raw readings (sensor name -> number) to a symbolic state; errors name the sensor."""
    missing = [s.name for s in sensors if s.name not in readings]
    if missing:
        raise KeyError(f"missing reading for sensor {missing[0]!r}")
    known = {s.name for s in sensors}
    unknown = sorted(k for k in readings if k not in known)
    if unknown:
        raise KeyError(f"unknown sensor {unknown[0]!r}")
    out = []
    for s in sensors:
        raw = readings[s.name]
        if isinstance(raw, bool) or not isinstance(raw, (int, float)) or math.isnan(raw):
            raise ValueError(f"sensor {s.name!r}: reading {raw!r} is not a number")
        out.append(s.quantize(raw))
    return tuple(out)


@dataclass(frozen=True)
class Literal:
    """One sensor's condition in a pattern: `s = v`, `s != v`, `s in {..}`, `s = *`, `s = **`."""

    sensor: str
    op: str
    values: tuple[Value, ...] = ()

    def holds(self, value: Value, before: Value | None = None) -> bool:
        if self.op == EQ:
            return value == self.values[0]
        if self.op == NE:
            return value != self.values[0]
        if self.op == IN:
            return value in self.values
        if self.op == UNCHANGED:
            return before is None or value == before
        return True

    def __str__(self) -> str:
        if self.op in (ANY, UNCHANGED):
            return f"{self.sensor}={self.op}"
        if self.op == IN:
            return f"{self.sensor} in {{{', '.join(map(str, self.values))}}}"
        return f"{self.sensor}{self.op}{self.values[0]}"


@functools.lru_cache(maxsize=64)
def sensor_index(sensors: tuple[str, ...]) -> Mapping[str, int]:
    """Sensor name -> position in a state, built once per sensor tuple (patterns are tested per record)."""
    return {name: i for i, name in enumerate(sensors)}


@dataclass(frozen=True)
class Pattern:
    """A conjunction of literals; a sensor that is not named is `*` (pre) or `**` (post)."""

    literals: tuple[Literal, ...] = ()

    def get(self, sensor: str) -> Literal | None:
        for lit in self.literals:
            if lit.sensor == sensor:
                return lit
        return None

    def holds(self, sensors: Sequence[str], state: State) -> bool:
        index = sensor_index(tuple(sensors))
        return all(lit.holds(state[index[lit.sensor]]) for lit in self.literals)

    def __str__(self) -> str:
        return ", ".join(str(lit) for lit in self.literals) or "any state"


@dataclass(frozen=True)
class Operator:
    """A generalized transition: the movement that makes `effect` true, with its conditions.

    source: "learned" (from logged movements), "known" (a high-level action's known
    transition), "event" (an exogenous event, never chosen by a controller) or "given"
    (designer knowledge from the spec).
    """

    name: str
    effect: Literal
    pre: Pattern
    post: Pattern
    actions: tuple[str, ...]
    source: str
    support: int = 0  # positive records
    tries: int = 0  # records of these actions from states where the effect did not hold
    contradictions: int = 0
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class Leaf:
    """A tree leaf: the action to issue (None: no action needed), with its evidence."""

    node_id: str
    action: str | None
    samples: int = 0
    successes: int = 0


@dataclass(frozen=True)
class Split:
    """An internal node: test one sensor; a value not listed goes to `default`."""

    node_id: str
    sensor: str
    branches: tuple[tuple[Value, Union[Split, Leaf]], ...]
    default: Union[Split, Leaf]
    samples: int = 0


Node = Union[Split, Leaf]


@dataclass(frozen=True)
class Tree:
    """One decision tree: which action makes `pattern` happen from the current state."""

    pattern: str  # the operator name it serves, e.g. "target_distance=0"
    root: Node
    training_rows: int = 0
    training_accuracy: float = 0.0


@dataclass(frozen=True)
class Layer:
    """One reflexion layer: IF condition (and subgoal not yet true) -> achieve subgoal.

    `action` is set when a single high-level action achieves the subgoal (a known
    transition); otherwise `tree` chooses among learned actions.
    """

    index: int  # 0 = highest priority (nearest the goal)
    name: str
    condition: Pattern
    subgoal: Literal
    operator: str
    tree: Tree | None = None
    action: str | None = None


@dataclass(frozen=True)
class Network:
    """The compiled reflexion network, layers in priority order, plus what it was built from."""

    sensors: tuple[SensorIR, ...]
    actions: tuple[str, ...]
    goal: Pattern
    layers: tuple[Layer, ...]
    fallback: str | None = None  # action when no layer matches and the goal does not hold
    metadata: Mapping[str, object] = field(default_factory=dict)
    # Controller.act's limit-cycle escape learned from the data (reflexc.learn.escape), when the
    # spec names no cycle_escape; None: the named one, or none.
    escape: Tree | None = None


@dataclass(frozen=True, slots=True)  # slots: a log holds many of them
class Record:
    """One logged movement, quantized: the state before, the action, the state after."""

    before: State
    action: str
    after: State
    episode: int = 0
    step: int = 0
    line: int = 0  # line in the log it came from (0: not from a file)


# A movement as the learner counts it: (state before, action, state after).
Move = tuple[State, str, State]
_T = TypeVar("_T")


class Tally:
    """Records as every learning stage counts them: each distinct movement with how many times
    it was made, in the order each first occurs, and how many records there are in all.

    Each figure the stages take from the data is a count of movements, and each tie is met in
    the order the movements first occur, so a tally gives what its records one by one give.
    `reflexc learn` keeps one up to date as it moves (`add`), and the stages' running
    aggregates on it (`fold`) take in only the records added since they last looked, so that
    re-learning every round does not count every record made so far again. Unlike the rest of
    this module it is not frozen: it grows with the records, and only `add` changes what it counts.
    """

    __slots__ = ("moves", "records", "_log", "_folds", "_kept")

    def __init__(self, records: Iterable[Record] = (), growing: bool = False) -> None:
        """`growing`: records will be added after the folds are taken, so each record's
        movement is kept for the folds to catch up with (otherwise a fold that finds records
        added since starts again)."""
        self.moves: dict[Move, int] = {}
        self.records = 0
        self._log: list[Move] | None = [] if growing else None
        # Per fold's key: (its owner, the records folded in, the aggregate).
        self._folds: dict[Hashable, tuple[object, int, Any]] = {}
        self._kept: dict[Hashable, tuple[object, Any]] = {}  # per key: (its owner, the object)
        for record in records:
            self.add(record)

    def add(self, record: Record) -> None:
        key = (record.before, record.action, record.after)
        self.moves[key] = self.moves.get(key, 0) + 1
        self.records += 1
        if self._log is not None:
            self._log.append(key)

    def fold(
        self, owner: object, key: Hashable, start: Callable[[], _T], step: Callable[[_T, Move, int], None]
    ) -> _T:
        """The aggregate `start()` with every record folded in by `step(aggregate, movement,
        times)`: each distinct movement once with its count, in the order each first occurs,
        which gives what folding the records one by one gives as long as `step` only adds up
        counts. Kept under `key`, which must name everything `step` depends on besides the
        records and `owner` (the spec, say; a fold is reused only for the same object), and
        brought up to date with the records added since. The aggregate is the tally's: read it,
        never change it."""
        held = self._folds.get(key)
        if held is not None and held[0] is owner:
            _, folded, aggregate = held
            if folded == self.records:
                return aggregate  # type: ignore[no-any-return]
            if self._log is not None:
                for move in self._log[folded:]:
                    step(aggregate, move, 1)
                self._folds[key] = (owner, self.records, aggregate)
                return aggregate  # type: ignore[no-any-return]
        aggregate = start()
        for move, n in self.moves.items():
            step(aggregate, move, n)
        self._folds[key] = (owner, self.records, aggregate)
        return aggregate

    def kept(self, owner: object, key: Hashable, make: Callable[[], _T]) -> _T:
        """An object kept with the tally under `key` for `owner` (made by `make()` the first
        time): what a stage remembers of what it computed from this tally's folds, which
        only grow (a row added, a count raised) while the tally lives, so that the next round
        can reuse what the records added since left as it was. `key` must name everything that
        memory depends on besides the records and `owner`, as for `fold`."""
        held = self._kept.get(key)
        if held is not None and held[0] is owner:
            return held[1]  # type: ignore[no-any-return]
        made = make()
        self._kept[key] = (owner, made)
        return made


# What a learning stage takes: the records, or their tally.
Records = Union[Sequence[Record], Tally]


def tally_of(records: Records) -> Tally:
    """The tally of `records` (itself, when it is one)."""
    return records if isinstance(records, Tally) else Tally(records)


def tree_size(node: Node) -> int:
    """The number of nodes of the tree under `node`, leaves included."""
    if isinstance(node, Leaf):
        return 1
    return 1 + sum(tree_size(c) for _, c in node.branches) + tree_size(node.default)
