"""The policy planner (`planner = "policy"`): plan on the learned outcome model, then compile
the plan into the same layered network the paper's chain gives.

Backward chaining keeps one movement per subgoal and one condition set per layer, so a task
that needs a sensor one way and then the other (the jaw open to grasp, closed to carry; down
to grasp, up to carry, down to set down) has no consistent chain. Here every quantized state
gets the action with the fewest expected movements to the goal under the outcome model
(value iteration on a stochastic shortest-path problem; a state from which the model sees no
way to the goal gets none). The policy is then written as reflexion layers: the states are
grouped by the change their action is meant to make (its subgoal), a layer per subgoal, the
nearest the goal first; its condition is what all its states share, and its tree, fitted
exactly to the policy, issues the action in the layer's own states and steps aside
(a "no action" leaf) in the others. So the emitted module keeps its form, speed and
explanations, and reproduces the policy on every state.

An action whose likely outcomes (reflexc.learn.model.likely: each change the model gives at
least MIN_EDGE) all leave the state as it was is not planned there, however near the goal its
rare outcomes lead: expecting 1/p tries of a change the model gives under 10%, most often a
guess from other states, is a cycle to verify, and on the door-key grid it was one (facing the
shut door without the key, toggle: the model gave the door 17% to open, spread over outcomes
each under 10%; docs/decisions.md#the-policy-plans-no-action-that-likely-does-nothing).
"""

from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

from reflexc.errors import ReflexcError
from reflexc.ir import EQ, Layer, Leaf, Literal, Node, Pattern, Records, Split, Tree, Value, tally_of
from reflexc.learn.model import ModelState, OutcomeModel, learn_model, likely
from reflexc.learn.trees import entropy
from reflexc.spec.model import Spec

# The most quantized states the planner enumerates (the product of the modelled sensors' domains).
MAX_STATES = 200_000
# The cost, in movements, of a state from which the model sees no way to the goal; states
# whose expected cost reaches half of it get no action.
DEAD_END = 1000.0
# Value iteration stops when no value moved by more than 1e-6 movements, or after this many sweeps.
MAX_SWEEPS = 1000


@dataclass(frozen=True)
class Policy:
    """The planned policy and what it says of the state space."""

    states: int  # quantized states planned over (the goal's included)
    goal_states: int
    solved: int  # non-goal states with an action that leads to the goal under the model
    visited: int  # non-goal states the data visited
    visited_solved: int  # ... that are solved
    layers: tuple[Layer, ...]
    notes: tuple[tuple[str, str], ...]
    model: OutcomeModel | None = field(default=None, repr=False, compare=False)  # what it planned on

    @property
    def summary(self) -> str:
        return (
            f"policy planned over {self.states} quantized states: {self.solved} of "
            f"{self.states - self.goal_states} non-goal states reach the goal under the learned model, "
            f"{self.visited_solved} of the {self.visited} the data visited"
        )


def _enumerate(model: OutcomeModel) -> list[ModelState]:
    size = 1
    for domain in model.domains:
        size *= len(domain)
    if size > MAX_STATES:
        raise ReflexcError(
            f"planner 'policy': {size} quantized states is more than {MAX_STATES}; "
            f'use planner = "chain" or coarser sensors'
        )
    return [state for state in map(tuple, itertools.product(*model.domains)) if model.possible(state)]


def _values(
    model: OutcomeModel, states: Sequence[ModelState], goal: Pattern
) -> tuple[list[float], list[str | None], list[list[tuple[str, tuple[tuple[int, float], ...], float]]]]:
    """Value iteration: expected movements to the goal per state, the best action, and per
    state the (action, outcomes other than staying, chance of staying) it chose among."""
    index = {s: i for i, s in enumerate(states)}
    is_goal = [model.holds(goal, s) for s in states]
    options: list[list[tuple[str, tuple[tuple[int, float], ...], float]]] = []
    for s, g in zip(states, is_goal):
        row: list[tuple[str, tuple[tuple[int, float], ...], float]] = []
        if not g:
            for action in model.spec.action_names:
                if action not in model.tries and not _designer_acts(model, action):
                    continue
                if not model.applicable(action, s):
                    continue
                outcomes = model.outcomes(action, s)
                if all(after == s for after, _ in likely(s, outcomes)):
                    continue  # it likely does nothing here: no way to the goal (see the module)
                stay = 0.0
                changes: list[tuple[int, float]] = []
                for after, p in outcomes:
                    if after == s:
                        stay += p
                    else:
                        changes.append((index[after], p))
                if changes and stay < 1.0 - 1e-9:
                    row.append((action, tuple(changes), stay))
        options.append(row)
    value = [0.0 if g else DEAD_END for g in is_goal]
    best: list[str | None] = [None] * len(states)
    preds: list[list[int]] = [[] for _ in states]
    for i, row in enumerate(options):
        for _, moves, _ in row:
            for j, _ in moves:
                preds[j].append(i)
    # Only a state one of whose outcomes got nearer the goal can get nearer itself.
    dirty = {i for i, row in enumerate(options) if row}
    for _ in range(MAX_SWEEPS):
        if not dirty:
            break
        # Near-goal states first, as in Dijkstra: most settle in one pass.
        order = sorted(dirty, key=lambda i: (value[i], i))
        dirty = set()
        for i in order:
            q_best, a_best = value[i], best[i]
            for action, moves, stay in options[i]:
                q = (1.0 + sum(p * value[j] for j, p in moves)) / (1.0 - stay)
                if q < q_best - 1e-12:
                    q_best, a_best = q, action
            if q_best < value[i]:
                if value[i] - q_best > 1e-6:
                    dirty.update(preds[i])
                value[i], best[i] = q_best, a_best
    return value, best, options


def _designer_acts(model: OutcomeModel, action: str) -> bool:
    """Whether the spec says what `action` does though the data never tried it."""
    spec_action = next(a for a in model.spec.actions if a.name == action)
    if spec_action.transition is not None:
        return True
    return any(g.kind == "achieves" and g.action == action for g in model.spec.givens)


def _subgoal(
    model: OutcomeModel,
    state: ModelState,
    moves: tuple[tuple[int, float], ...],
    states: Sequence[ModelState],
    value: Sequence[float],
    here: float,
) -> Literal:
    """The change the chosen action is meant to make: the likeliest changed sensor value among
    the outcomes that bring the goal nearer (ties: spec order)."""
    mass: dict[tuple[int, Value], float] = {}
    for j, p in moves:
        after = states[j]
        weight = p if value[j] < here else p * 1e-6
        for k, (a, b) in enumerate(zip(state, after)):
            if a != b:
                mass[(k, b)] = mass.get((k, b), 0.0) + weight
    (k, v), _ = min(mass.items(), key=lambda kv: (-kv[1], kv[0][0], str(kv[0][1])))
    return Literal(model.names[k], EQ, (v,))


def _fit(
    rows: Sequence[tuple[ModelState, str | None]],
    names: Sequence[str],
    node_id: str,
    used: frozenset[int],
) -> Node:
    """An exact ID3 tree of model state -> action (None: step aside); splits name the sensor, so
    the tree reads a full state as well."""
    labels = Counter(label for _, label in rows)
    majority = min(labels.items(), key=lambda kv: (-kv[1], kv[0] is None, str(kv[0])))[0]
    acting = sum(1 for _, label in rows if label is not None)
    if len(labels) == 1:
        return Leaf(node_id, majority, len(rows), acting)
    base = entropy(labels)
    best: tuple[float, int] | None = None
    for k in range(len(names)):
        if k in used:
            continue
        groups: dict[Value, Counter[str | None]] = {}
        for s, label in rows:
            groups.setdefault(s[k], Counter())[label] += 1
        if len(groups) < 2:
            continue
        gain = base - sum(sum(c.values()) / len(rows) * entropy(c) for c in groups.values())
        if best is None or gain > best[0] + 1e-12:
            best = (gain, k)
    if best is None:  # the same state twice with two labels cannot happen: states are distinct
        return Leaf(node_id, majority, len(rows), acting)
    k = best[1]
    parts: dict[Value, list[tuple[ModelState, str | None]]] = {}
    for row in rows:
        parts.setdefault(row[0][k], []).append(row)
    ordered = sorted(parts.items(), key=lambda kv: (isinstance(kv[0], str), str(kv[0])))
    branches = tuple(
        (v, _fit(part, names, f"{node_id}.{i}", used | {k})) for i, (v, part) in enumerate(ordered, 1)
    )
    default = Leaf(f"{node_id}.0", majority, len(rows), acting)  # a value the tree never met: the majority
    return Split(node_id, names[k], branches, default, len(rows))


def _common(model: OutcomeModel, group: Sequence[ModelState]) -> Pattern:
    """The literals every state of the group shares (the subgoal's own sensor's value included)."""
    literals = []
    for k, name in enumerate(model.names):
        values = {s[k] for s in group}
        if len(values) == 1:
            literals.append(Literal(name, EQ, (next(iter(values)),)))
    return Pattern(tuple(literals))


def plan_policy(spec: Spec, records: Records) -> Policy:
    """Learn the outcome model, plan on it and compile the policy into layers (see the module)."""
    records = tally_of(records)
    model = learn_model(spec, records)
    states = _enumerate(model)
    value, best, options = _values(model, states, spec.goal)
    is_goal = [model.holds(spec.goal, s) for s in states]
    solved = [
        i for i, s in enumerate(states) if not is_goal[i] and best[i] is not None and value[i] < DEAD_END / 2
    ]
    groups: dict[Literal, list[int]] = {}
    for i in solved:
        moves = next(m for a, m, _ in options[i] if a == best[i])
        groups.setdefault(_subgoal(model, states[i], moves, states, value, value[i]), []).append(i)
    ranked = sorted(groups.items(), key=lambda kv: (min(value[i] for i in kv[1]), str(kv[0])))
    layers: list[Layer] = []
    notes: list[tuple[str, str]] = []
    action_of = {i: best[i] for i in solved}
    for subgoal, members in ranked:
        condition = _common(model, [states[i] for i in members])
        k = model.names.index(subgoal.sensor)
        scope = [
            i
            for i, s in enumerate(states)
            if not is_goal[i] and model.holds(condition, s) and not subgoal.holds(s[k])
        ]
        mine = set(members)
        rows = [(states[i], action_of[i] if i in mine else None) for i in scope]
        root = _fit(rows, model.names, "1", frozenset())
        name = f"achieve {subgoal}"
        tree = Tree(str(subgoal), root, len(rows), 1.0)
        nearest = min(value[i] for i in members)
        notes.append(
            (
                name,
                f"policy: {len(members)} states, {nearest:.1f}-"
                f"{max(value[i] for i in members):.1f} expected movements from the goal",
            )
        )
        layers.append(Layer(len(layers), name, condition, subgoal, f"policy {subgoal}", tree=tree))
    visited = {model.project(before) for before, _, _ in records.moves}
    visited_states = [i for i, s in enumerate(states) if s in visited and not is_goal[i]]
    solved_set = set(solved)
    return Policy(
        states=len(states),
        goal_states=sum(is_goal),
        solved=len(solved),
        visited=len(visited_states),
        visited_solved=sum(1 for i in visited_states if i in solved_set),
        layers=tuple(layers),
        notes=tuple(notes),
        model=model,
    )
