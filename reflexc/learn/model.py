"""A learned outcome model: from a quantized state and an action, the states a movement may end in.

The policy planner (reflexc.plan.policy) plans on it. One small ID3 tree per (action, sensor)
predicts the sensor's value after the movement from the whole state before it, the sensor's
own value included: "turn left reaches ahead from to-the-left" is a split on the sensor
itself. A tree generalizes to states the data never visited, which a table of seen outcomes
cannot. The designer's knowledge is laid over what was learned: a high-level action acts
only where its known `pre` holds and sets what its `post` names; a given "achieves" is the
only way its action makes its effect; a given invariant holds after every movement (one that
sets a value, `s = v`, is made to hold; one that rules values out, `s != v` or `s in {...}`,
leaves out the guessed outcomes that break it). A state that breaks an invariant is no state
the robot can be in (`possible`).

History sensors are left out unless asked for: they record the last movement and never
decide one in a policy.
"""

from __future__ import annotations

import itertools
import operator
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from operator import itemgetter
from typing import Union

from reflexc.ir import ANY, EQ, UNCHANGED, Pattern, Records, State, Value, tally_of
from reflexc.learn.trees import entropy
from reflexc.spec.model import HIGH, Given, KnownTransition, Spec

# A model state: one value per modelled (non-history) sensor, in spec order.
ModelState = tuple[Value, ...]

# The weight, in movements, of "nothing changed" in every prediction: a change seen once is
# not yet certain, and an action never tried from a state is believed to do nothing there.
STAY_PRIOR = 1.0
# Outcomes less likely than this are dropped from a prediction (and the rest renormalized).
MIN_OUTCOME = 1e-3
# The most outcomes one prediction keeps.
MAX_OUTCOMES = 32
# From a state the data left by this action, the seen outcomes (jointly: the sensors that
# change together) count as they were seen, and the per-sensor trees as this many movements
# more: the trees take sensors as independent, which a grasp that also switches the target
# is not, and they speak alone only for what the data never tried.
TREE_WEIGHT = 2.0

# A change the model gives less than this chance is left out of a prediction (`likely`), and the
# outcomes kept share the whole chance: the trees' guess leaks a little chance everywhere, so a
# cycle that leaks out by a few percent a turn is still a cycle the robot circles (verify), and
# an action whose likely outcomes all leave the state as it was is no way to the goal (the
# policy planner). The leak is no more a failure than a success, or every movement would
# discount the chance it passes on and a task many movements deep would look out of reach from
# all but its last steps.
MIN_EDGE = 0.1


@dataclass(frozen=True)
class _Leaf:
    counts: tuple[tuple[Value, int], ...]
    support: tuple[frozenset[Value], ...]  # per model sensor: the values its rows had


@dataclass(frozen=True)
class _Split:
    position: int  # in the model state
    branches: Mapping[Value, _Node]
    default: _Leaf  # the node's own rows

    @property
    def support(self) -> tuple[frozenset[Value], ...]:
        return self.default.support


_Node = Union[_Leaf, _Split]


def _grow(
    rows: Sequence[tuple[tuple[ModelState, Value], int]],
    used: frozenset[int],
    min_rows: int,
    min_gain: float,
    own: int,
) -> _Node:
    """ID3 over (state, value after), each distinct row once with how many times it occurs (in
    the order each first occurs): multiway splits by information gain; a value seen in fewer
    than `min_rows` rows has no branch of its own (it takes the node's own counts), but in a
    split on the predicted sensor's own value (`own`) every value seen has its branch: a change
    is from one value, and rows that started from another are no evidence of it."""
    counts: Counter[Value] = Counter()
    for (_, after), n in rows:
        counts[after] += n
    size = sum(n for _, n in rows)
    support = tuple(frozenset(column) for column in zip(*(state for (state, _), _ in rows)))
    leaf = _Leaf(tuple(sorted(counts.items(), key=lambda kv: str(kv[0]))), support)
    if len(counts) < 2 or size < 2 * min_rows:
        return leaf
    base = entropy(counts)
    best: tuple[float, int] | None = None
    width = len(rows[0][0][0])
    for position in range(width):
        if position in used:
            continue
        groups: dict[Value, dict[Value, int]] = {}
        for (state, after), n in rows:
            counts_here = groups.get(state[position])
            if counts_here is None:
                counts_here = groups[state[position]] = {}
            counts_here[after] = counts_here.get(after, 0) + n
        if len(groups) < 2:
            continue
        remainder = sum(sum(c.values()) / size * entropy(c) for c in groups.values())
        gain = base - remainder
        if gain >= min_gain and (best is None or gain > best[0] + 1e-12):
            best = (gain, position)
    if best is None:
        return leaf
    position = best[1]
    parts: dict[Value, list[tuple[tuple[ModelState, Value], int]]] = {}
    for row in rows:
        parts.setdefault(row[0][0][position], []).append(row)
    branches = {
        value: _grow(part, used | {position}, min_rows, min_gain, own)
        for value, part in sorted(parts.items(), key=lambda kv: str(kv[0]))
        if position == own or sum(n for _, n in part) >= min_rows
    }
    if not branches:
        return leaf
    return _Split(position, branches, leaf)


def _counts(node: _Node, state: ModelState, own: int) -> tuple[tuple[Value, int], ...]:
    """The counts of the deepest node on the state's path whose rows saw every value of the
    state: below it, the rows all differ from the state somewhere, so what they show of their
    own corner says nothing of this state's (the broader node speaks for it, as in back-off).
    A split on the predicted sensor's own value (`own`) is always followed: a change is from
    one value, and rows that started from another are no evidence of it (from a value no row
    started from, there is no evidence: no counts)."""
    while isinstance(node, _Split):
        child = node.branches.get(state[node.position])
        if child is None:
            return () if node.position == own else node.default.counts
        if node.position != own and not all(map(frozenset.__contains__, child.support, state)):
            return node.default.counts
        node = child
    return node.counts


@dataclass(frozen=True)
class OutcomeModel:
    """Per (action, modelled sensor): a tree of the value after a movement (see the module)."""

    spec: Spec
    positions: tuple[int, ...]  # the modelled sensors' positions in a full state
    domains: tuple[tuple[Value, ...], ...]
    trees: Mapping[tuple[str, int], _Node]
    tries: Mapping[str, int]  # records of each action
    seen: Mapping[tuple[ModelState, str], Mapping[ModelState, int]]  # (state, action) -> states after
    # Read off the spec once (a prediction asks them for every sensor), and the predictions made.
    names: tuple[str, ...] = field(init=False, repr=False, compare=False)
    _index: dict[str, int] = field(init=False, repr=False, compare=False)
    _known: dict[str, KnownTransition] = field(init=False, repr=False, compare=False)
    _achieves: dict[str, tuple[Given, ...]] = field(init=False, repr=False, compare=False)
    _invariant_rules: tuple[Given, ...] = field(init=False, repr=False, compare=False)
    _exclusions: tuple[Given, ...] = field(init=False, repr=False, compare=False)
    _cache: dict[tuple[str, ModelState], tuple[tuple[ModelState, float], ...]] = field(
        init=False, repr=False, compare=False
    )
    # Per model state, the invariants' state and the text it is ranked by: the same outcomes
    # come up in prediction after prediction.
    _held: dict[ModelState, ModelState] = field(init=False, repr=False, compare=False)
    _texts: dict[ModelState, tuple[str, ...]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = tuple(self.spec.sensors[p].name for p in self.positions)
        known = {
            a.name: a.transition for a in self.spec.actions if a.level == HIGH and a.transition is not None
        }
        achieves = {
            a.name: tuple(
                g
                for g in self.spec.givens
                if g.kind == "achieves" and g.action == a.name and g.effect is not None
            )
            for a in self.spec.actions
        }
        # The invariants on modelled sensors: one that sets a value (`s = v`) is made to hold; one
        # that rules values out (`s != v`, `s in {...}`) says which outcomes cannot be.
        given = [
            g
            for g in self.spec.givens
            if g.kind == "invariant" and g.effect is not None and g.effect.sensor in names
        ]
        invariants = tuple(g for g in given if g.effect is not None and g.effect.op == EQ)
        exclusions = tuple(g for g in given if g.effect is not None and g.effect.op != EQ)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "_index", {name: i for i, name in enumerate(names)})
        object.__setattr__(self, "_known", known)
        object.__setattr__(self, "_achieves", achieves)
        object.__setattr__(self, "_invariant_rules", invariants)
        object.__setattr__(self, "_exclusions", exclusions)
        object.__setattr__(self, "_cache", {})
        object.__setattr__(self, "_held", {})
        object.__setattr__(self, "_texts", {})

    def project(self, full: Sequence[Value]) -> ModelState:
        return tuple(full[p] for p in self.positions)

    def holds(self, pattern: Pattern, state: ModelState) -> bool:
        """Whether a pattern over model sensors holds (a literal on a history sensor: it does)."""
        index = self._index
        return all(lit.sensor not in index or lit.holds(state[index[lit.sensor]]) for lit in pattern.literals)

    def applicable(self, action: str, state: ModelState) -> bool:
        known = self._known.get(action)
        return known is None or self.holds(known.pre, state)

    def outcomes(self, action: str, state: ModelState) -> tuple[tuple[ModelState, float], ...]:
        """The states a movement of `action` from `state` may end in, with their chances, the
        likeliest first: what the data saw from this state, blended with the trees' guess."""
        key = (action, state)
        cached = self._cache.get(key)
        if cached is None:
            cached = self._cache[key] = self._predict(action, state)
        return cached

    def _predict(self, action: str, state: ModelState) -> tuple[tuple[ModelState, float], ...]:
        guess = self._factored(action, state)
        seen = self.seen.get((state, action))
        if not seen:
            return guess
        n = sum(seen.values())
        merged: dict[ModelState, float] = {}
        for after, p in guess:
            merged[after] = TREE_WEIGHT * p / (n + TREE_WEIGHT)
        for after, c in seen.items():
            after = self._designed(action, state, after)
            merged[after] = merged.get(after, 0.0) + c / (n + TREE_WEIGHT)
        return tuple(self._ranked(merged))

    def _ranked(self, chances: Mapping[ModelState, float]) -> list[tuple[ModelState, float]]:
        """The outcomes and their chances, the likeliest first, equal chances in the order of
        their values' text."""
        texts = self._texts

        def key(kv: tuple[ModelState, float]) -> tuple[float, tuple[str, ...]]:
            text = texts.get(kv[0])
            if text is None:
                text = texts[kv[0]] = tuple(map(str, kv[0]))
            return -kv[1], text

        return sorted(chances.items(), key=key)

    def _designed(self, action: str, state: ModelState, after: ModelState) -> ModelState:
        """A seen outcome as the designer's knowledge has it: forced values set, changes it
        rules out undone, invariants made to hold."""
        out = list(after)
        for i, name in enumerate(self.names):
            forced = self._forced(action, state, name)
            if forced is not None:
                out[i] = forced
            elif not self._allowed(action, state, name, state[i], out[i]):
                out[i] = state[i]
        return self._invariants(tuple(out))

    def _factored(self, action: str, state: ModelState) -> tuple[tuple[ModelState, float], ...]:
        """The trees' guess: sensors taken as independent given the state before."""
        base = list(state)
        spread: list[tuple[int, list[tuple[Value, float]]]] = []  # sensors with more than one outcome
        for i in range(len(self.positions)):
            choices = self._sensor_outcome(action, state, i)
            if len(choices) == 1:
                base[i] = choices[0][0]
            else:
                spread.append((i, choices))
        joint: list[tuple[tuple[Value, ...], float]] = [((), 1.0)]
        for _, choices in spread:
            joint = [
                (prefix + (v,), pq) for prefix, p in joint for v, q in choices if (pq := p * q) >= MIN_OUTCOME
            ]
            joint.sort(key=itemgetter(1), reverse=True)  # stable: equal chances keep their order
            del joint[MAX_OUTCOMES:]
        where = [i for i, _ in spread]
        merged: dict[ModelState, float] = {}
        for values, p in joint:
            out = base[:]
            for i, v in zip(where, values):
                out[i] = v
            after = self._invariants(tuple(out))
            if self._breaks(self._exclusions, after):
                continue
            merged[after] = merged.get(after, 0.0) + p
        if not merged:  # every guess ruled out: the trees know nothing of this state
            return ((state, 1.0),)
        total = sum(merged.values())
        return tuple((after, p / total) for after, p in self._ranked(merged))

    def _sensor_outcome(self, action: str, state: ModelState, i: int) -> list[tuple[Value, float]]:
        before = state[i]
        name = self.names[i]
        forced = self._forced(action, state, name)
        if forced is not None:
            return [(forced, 1.0)]
        counts: dict[Value, float] = {before: STAY_PRIOR}
        tree = self.trees.get((action, i))
        if tree is not None:
            for label, c in _counts(tree, state, i):
                after = before if label == UNCHANGED else label
                if self._allowed(action, state, name, before, after):
                    counts[after] = counts.get(after, 0.0) + c
        if len(counts) == 1:  # nothing but staying: its count over itself
            return [(before, 1.0)]
        total = sum(counts.values())
        chances = {v: c / total for v, c in counts.items()}
        return sorted(chances.items(), key=lambda kv: (-kv[1], str(kv[0])))

    def _forced(self, action: str, state: ModelState, name: str) -> Value | None:
        """A value the designer's knowledge sets: a high-level action's post, a given "achieves"."""
        known = self._known.get(action)
        if known is not None:
            lit = known.post.get(name)
            if lit is None or lit.op == UNCHANGED:
                return state[self._index[name]]
            if lit.op == EQ:
                return lit.values[0]
            return None  # `*` or `in`: learned (within the `in` set, below)
        for given in self._achieves.get(action, ()):
            assert given.effect is not None
            if given.effect.sensor == name and given.effect.op == EQ and self.holds(given.condition, state):
                return given.effect.values[0]
        return None

    def _allowed(self, action: str, state: ModelState, name: str, before: Value, after: Value) -> bool:
        """Whether the designer's knowledge allows this change (an `in` post; "only when")."""
        if after == before:
            return True
        known = self._known.get(action)
        if known is not None:
            lit = known.post.get(name)
            return lit is None or lit.op in (ANY, UNCHANGED) or lit.holds(after)
        for given in self._achieves.get(action, ()):
            assert given.effect is not None
            if given.effect.sensor == name and given.effect.holds(after):
                return self.holds(given.condition, state)
        return True

    def possible(self, state: ModelState) -> bool:
        """Whether the state breaks no designer-given invariant: one that does is no state the
        robot can be in (the planner and the verification leave it out)."""
        return not self._breaks(self._invariant_rules, state) and not self._breaks(self._exclusions, state)

    def _breaks(self, givens: Sequence[Given], state: ModelState) -> bool:
        """Whether the condition of one of these invariants holds in the state and its effect does not."""
        index = self._index
        return any(
            self.holds(g.condition, state) and not g.effect.holds(state[index[g.effect.sensor]])
            for g in givens
            if g.effect is not None
        )

    def _invariants(self, state: ModelState) -> ModelState:
        if not self._invariant_rules:
            return state
        held = self._held.get(state)
        if held is None:
            out = list(state)
            for given in self._invariant_rules:
                assert given.effect is not None
                if self.holds(given.condition, tuple(out)):
                    out[self._index[given.effect.sensor]] = given.effect.values[0]
            held = self._held[state] = tuple(out)
        return held


def likely(before: State, outcomes: Sequence[tuple[State, float]]) -> tuple[tuple[State, float], ...]:
    """A prediction from `before` without its rare changes, the rest scaled to share the whole
    chance (all of it when nothing is that likely: the model is sure of nothing there).

    An outcome is rare when the sensors it changes change together in less than MIN_EDGE of the
    prediction, or one of them takes a value it takes in less than MIN_EDGE. Its joint chance is
    not what decides: the trees predict each sensor apart, so a change the robot surely makes,
    spread over the values another sensor takes with it, is many joint outcomes each under
    MIN_EDGE, and cutting those leaves only the outcomes where it does not happen.

    Counting the outcomes left out as failures (as verify did) discounts every movement by
    their share, and the discount compounds: a path of n movements that each leak a share e
    keeps (1 - e)^n of its chance, so on the rover, whose problems take about 30 movements
    and whose model leaks 5-20% at every contact state, every state but the last few steps
    read "does not reach the goal" and each contact state a cycle with no way out, on
    networks that solve 97-100% of real problems (bench/verify_vs_runs.py). Left out of both
    sides, a leak neither passes chance on nor loses it: a cycle that leaks a few percent a
    turn is still closed, and a state whose likely outcomes lead away from the goal still
    does not reach it."""
    places = range(len(before))
    changes = [tuple(itertools.compress(places, map(operator.ne, before, after))) for after, _ in outcomes]
    together: dict[tuple[int, ...], float] = {}  # per set of sensors changed: its chance
    taken: dict[tuple[int, Value], float] = {}  # per (sensor, value changed to): its chance
    for changed, (after, p) in zip(changes, outcomes):
        together[changed] = together.get(changed, 0.0) + p
        for i in changed:
            taken[(i, after[i])] = taken.get((i, after[i]), 0.0) + p
    kept = [
        (after, p)
        for changed, (after, p) in zip(changes, outcomes)
        if together[changed] >= MIN_EDGE and all(taken[(i, after[i])] >= MIN_EDGE for i in changed)
    ] or list(outcomes)
    total = sum(p for _, p in kept)
    return tuple((after, p / total) for after, p in kept)


def learn_model(spec: Spec, records: Records, history: bool = False) -> OutcomeModel:
    """One tree per (action, modelled sensor) over the records of that action; with `history`,
    the history sensors are modelled too (verify runs the whole network, whose trees may test them)."""
    positions = tuple(i for i, s in enumerate(spec.sensors) if history or not s.history)
    domains = tuple(spec.sensors[i].domain for i in positions)
    # Each distinct movement once, with how many times it was made, in the order each first
    # occurs: every count below is the records' and every tie is met in their order.
    moves = tally_of(records).moves
    by_action: dict[str, list[tuple[State, State, int]]] = {}
    for (before, action, after), n in moves.items():
        by_action.setdefault(action, []).append((before, after, n))
    settings = spec.settings
    min_rows = max(1, settings.model_min_rows)
    trees: dict[tuple[str, int], _Node] = {}
    for action in spec.action_names:
        rows = by_action.get(action, [])
        if not rows:
            continue
        states = [tuple(before[p] for p in positions) for before, _, _ in rows]
        for i, p in enumerate(positions):
            # The label is the change, not the value after: "unchanged" generalizes across the
            # values before (a sensor the action never moves is one leaf, whatever its value).
            # Equal rows split and count alike: the tree grows over the distinct ones, counted.
            data: dict[tuple[ModelState, Value], int] = {}
            for s, (before, after, n) in zip(states, rows):
                row = (s, UNCHANGED if after[p] == before[p] else after[p])
                data[row] = data.get(row, 0) + n
            trees[(action, i)] = _grow(list(data.items()), frozenset(), min_rows, settings.tree_min_gain, i)
    tries = {a: sum(n for _, _, n in rs) for a, rs in sorted(by_action.items())}
    seen: dict[tuple[ModelState, str], dict[ModelState, int]] = {}
    for (before, action, after), n in moves.items():
        key = (tuple(before[p] for p in positions), action)
        end = tuple(after[p] for p in positions)
        outcomes = seen.setdefault(key, {})
        outcomes[end] = outcomes.get(end, 0) + n
    return OutcomeModel(spec, positions, domains, trees, tries, seen)
