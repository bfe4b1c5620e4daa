"""Verify a compiled network against what was learned, before it goes into a robot.

The model is the data itself: from each quantized state a movement started in, the states
each action was seen to lead to. The network is run on every state the data visited (the
state space the robot showed; the product of the sensors' domains is mostly states it
never reaches), and the states it leads to are followed. Reported:

- reach: the share of those states from which, following the network's actions through
  the seen outcomes, the goal can be reached;
- traps: groups of states the network circles (a cycle of the followed graph) with no way
  to the goal, with the layers and actions in them;
- untried: states where the network chooses an action the data never tried there (the
  model says nothing; they count neither way);
- dead ends: states where no layer is active and there is no fallback;
- layers never active in any state the data visited.

Given the spec, it also runs the network over the whole quantized state space (the product
of the sensors' domains) through the learned outcome model (reflexc.learn.model: what the
data show, generalized, with the designer's known transitions and givens over it), which
sees the designer-given movements the data never showed: the share of all states from
which the goal can be reached; cycles with no way out among the states the robot can get
into from those the data visited (each saying whether the controller's cycle escape gets out
of it); layers never active anywhere. Changes the model gives less than MIN_EDGE are left
out of both sides there (reflexc.learn.model.likely). And it lists the chain's opposite or
self-defeating subgoals, which the report used to be alone to mention.

How true it is, against the emitted controller on fresh problems: bench/verify_vs_runs.py.
"""

from __future__ import annotations

import dataclasses
import itertools
import operator
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import networkx as nx

from reflexc.ir import Network, Records, State, Value, tally_of
from reflexc.learn.model import OutcomeModel, learn_model, likely
from reflexc.plan.executor import CycleGuard, Executor
from reflexc.spec.model import Spec

# A state reaches the goal when following the network gets there with at least this chance
# within HORIZON movements under the model (a cycle it is likely to circle is a trap).
REACH_CHANCE = 0.5
HORIZON = 200
# The most quantized states the whole-space check runs over.
MAX_STATES = 200_000


@dataclass(frozen=True)
class Trap:
    """States the network circles without a way to the goal."""

    states: int
    layers: tuple[str, ...]  # the layers active in them ("(none)": no layer, the fallback)
    actions: tuple[str, ...]
    example: tuple[tuple[str, object], ...]  # one of its states, sensor by sensor
    # Every one of its states (for a measurement of what the robot really does in them; not
    # compared, not shown).
    members: tuple[State, ...] = field(default=(), compare=False, repr=False)
    # Under the model, from every one of its states the cycle escape of Controller.act (what it
    # issues, how many times) leads where the goal is reached: the network circles, and the
    # controller gets out ("" when it does not, or when there is no model).
    escape: str = ""
    # Under the model: how many logged movements made the network's action in one of its states
    # (None: a cycle of the outcomes seen, which the data made). Few or none: the model's outcomes
    # there are generalized from other states, and the cycle may be the model's alone.
    tries: int | None = None

    def text(self) -> str:
        """The cycle, its layers and actions and one of its states, as the console and report.md say it."""
        state = ", ".join(f"{name}={value}" for name, value in self.example)
        tried = ""
        if self.tries == 0:
            tried = (
                "; the data never made its actions in its states (the model guesses there: from other states, "
                "and no change from a value no movement of the action started from)"
            )
        elif self.tries is not None:
            tried = f"; the data made its actions in its states {self.tries} time{'s' * (self.tries != 1)}"
        return (
            f"a cycle of {self.states} state{'s' * (self.states != 1)} with no way to the goal: layers "
            f"{', '.join(self.layers)}, actions {', '.join(self.actions) or 'none'} (one of its states: {state})"
            + tried
            + (f"; the cycle escape ({self.escape}) gets out of it under the model" if self.escape else "")
        )


def _findings(traps: int, untried: int, dead_ends: int, never_active: Sequence[str], where: str) -> list[str]:
    """The parts of a summary after its first sentence; `where` says which states a layer was
    never active in."""
    parts = []
    if traps:
        parts.append(f"{traps} cycle{'s' * (traps != 1)} with no way out")
    if untried:
        parts.append(f"{untried} states where it tries what the data never tried there")
    if dead_ends:
        parts.append(f"{dead_ends} states where it has no action")
    if never_active:
        parts.append(f"layers never active in {where}: {', '.join(never_active)}")
    return parts


@dataclass(frozen=True)
class ModelCheck:
    """The network over the whole quantized state space, through the learned outcome model."""

    states: int  # non-goal states of the whole space
    reach: int  # ... from which the network reaches the goal with at least REACH_CHANCE
    entered: int  # non-goal states the robot can get into from those the data visited
    entered_reach: int  # ... from which the goal can be reached
    dead_ends: int  # non-goal states where the network has no action
    traps: tuple[Trap, ...]  # among the states entered
    never_active: tuple[str, ...]  # layers active in no state at all
    # The non-goal states from which the goal is not reached (a measurement's answer key; not
    # compared, not shown).
    unreached: frozenset[State] = field(default=frozenset(), compare=False, repr=False)

    @property
    def share(self) -> float:
        return self.reach / self.states if self.states else 1.0

    def summary(self) -> str:
        text = (
            f"over all {self.states} non-goal quantized states, under the learned outcome model, the network "
            f"reaches the goal from {self.reach} ({self.share:.0%}); from {self.entered_reach} of the "
            f"{self.entered} it can get into from visited states"
        )
        parts = _findings(len(self.traps), 0, self.dead_ends, self.never_active, "any state")
        escaped = sum(bool(trap.escape) for trap in self.traps)
        if escaped:  # the cycles come first
            which = (
                ","
                if len(self.traps) == 1
                else ", all"
                if escaped == len(self.traps)
                else f", {escaped} of them"
            )
            parts[0] += f"{which} left by the cycle escape under the model"
        never = sum(trap.tries == 0 for trap in self.traps)  # the model's guess alone
        if never:
            parts[0] += (
                " (the data never made it)"
                if len(self.traps) == 1
                else " (the data made none of them)"
                if never == len(self.traps)
                else f" (the data never made {never} of them)"
            )
        return text + ("; " + "; ".join(parts) if parts else "")


@dataclass(frozen=True)
class Verification:
    states: int  # states the data visited that are not the goal
    reach: int  # ... from which the goal can be reached
    untried: int  # ... where the network's action was never tried there
    dead_ends: int  # ... where the network has no action
    traps: tuple[Trap, ...]
    never_active: tuple[str, ...]
    model: ModelCheck | None = None  # with the spec: the whole state space, by the learned model
    conflicts: tuple[str, ...] = ()  # the chain's opposite or self-defeating subgoals

    @property
    def share(self) -> float:
        return self.reach / self.states if self.states else 1.0

    @property
    def problems(self) -> bool:
        """A cycle either way, a dead end, a chain conflict, or a layer never active: in no state at
        all when the whole space was checked (a layer for states the random data never reached,
        such as the last step to the goal, is no problem), else in no state the data visited."""
        if self.model is not None:
            whole = bool(self.model.never_active) or bool(self.model.traps)
        else:
            whole = bool(self.never_active)
        return bool(self.traps or self.dead_ends or self.conflicts or whole)

    def summary(self) -> str:
        text = (
            f"from {self.reach} of the {self.states} states the data visited ({self.share:.0%}) the network "
            f"reaches the goal through outcomes seen in the data"
        )
        parts = _findings(
            len(self.traps), self.untried, self.dead_ends, self.never_active, "the states it visited"
        )
        return text + ("; " + "; ".join(parts) if parts else "")


def verify(
    network: Network,
    records: Records,
    spec: Spec | None = None,
    conflicts: Sequence[str] = (),
    model: OutcomeModel | None = None,
) -> Verification:
    """The network run over every state of `records` through the outcomes seen in them; with
    the spec, also over the whole state space through the learned outcome model. The records
    may be given as their Tally; they are counted into one otherwise, once."""
    records = tally_of(records)
    executor = Executor(network)
    seen: dict[tuple[State, str], set[State]] = {}
    states: set[State] = set()
    for start, action, end in records.moves:
        seen.setdefault((start, action), set()).add(end)
        states.add(start)
        states.add(end)
    ordered = sorted(states, key=lambda s: tuple(map(str, s)))
    goal, active, chosen, dead = _decided(executor, ordered)
    graph: nx.DiGraph = nx.DiGraph()
    graph.add_nodes_from(active)
    untried = 0
    for state, action in chosen.items():
        after = seen.get((state, action))
        if after is None:
            untried += 1
            continue
        for nxt in sorted(after, key=lambda s: tuple(map(str, s))):
            graph.add_edge(state, nxt)
    reach = set(goal)
    for g in goal:
        if g in graph:  # a goal state some movement was seen to end in
            reach |= nx.ancestors(graph, g)
    traps = _traps(graph, set(graph.nodes), reach, network, active, chosen)
    used = set(active.values())
    never = tuple(layer.name for layer in network.layers if layer.name not in used)
    non_goal = [s for s in ordered if s not in goal]
    checked = None if spec is None else check_model(network, records, spec, model)
    return Verification(
        len(non_goal),
        sum(s in reach for s in non_goal),
        untried,
        dead,
        tuple(traps),
        never,
        checked,
        tuple(conflicts),
    )


def _decided(
    executor: Executor, states: Iterable[State]
) -> tuple[set[State], dict[State, str], dict[State, str], int]:
    """The network's decision in each of `states`, in their order: the states where the goal
    holds; every other state's active layer ("(none)" where no layer is); the action chosen
    where one is; and how many states no action is chosen in."""
    goal: set[State] = set()
    active: dict[State, str] = {}
    chosen: dict[State, str] = {}
    dead = 0
    for state in states:
        reached, layer, action = executor.choose(state)
        if reached:
            goal.add(state)
            continue
        active[state] = layer or "(none)"
        if action is None:
            dead += 1
            continue
        chosen[state] = action
    return goal, active, chosen, dead


def _traps(
    graph: nx.DiGraph,
    keep: set[State],
    reach: set[State],
    network: Network,
    active: dict[State, str],
    chosen: dict[State, str],
) -> list[Trap]:
    """The cycles among `keep` with no way to the goal, largest first."""
    stuck = graph.subgraph([s for s in keep if s not in reach])
    traps = []
    for component in sorted(
        nx.strongly_connected_components(stuck), key=lambda c: (-len(c), sorted(map(str, c)))
    ):
        members = sorted(component, key=lambda s: tuple(map(str, s)))
        if len(members) == 1 and not stuck.has_edge(members[0], members[0]):
            continue
        traps.append(
            Trap(
                len(members),
                tuple(sorted({active[s] for s in members})),
                tuple(sorted({chosen[s] for s in members if s in chosen})),
                tuple((sensor.name, value) for sensor, value in zip(network.sensors, members[0])),
                tuple(members),
            )
        )
    return traps


def _chances(moves: Mapping[State, tuple[tuple[State, float], ...]], goal: set[State]) -> dict[State, float]:
    """Per state, the chance that following the network reaches the goal within HORIZON
    movements under the model's kept outcomes, `moves` (the goal's states: 1)."""
    states = list(moves)
    index = {s: i for i, s in enumerate(states)}
    to_goal = [sum(p for after, p in moves[s] if after in goal) for s in states]
    edges = [[(index[after], p) for after, p in moves[s] if after in index] for s in states]
    # A round is chance[i] = to_goal[i] + sum(p * chance[j] for j, p in edges[i]) for every
    # state. It runs over columns: the states in order of how many successors they have, and
    # per such group, the k-th successor of each and its chance, so a round is a few maps over
    # long lists. Each state still takes the same products and adds them in the same order
    # (the first product alone is what 0 + it is), so every chance is the plain round's bit for bit.
    order = sorted(range(len(states)), key=lambda i: len(edges[i]))
    place = [0] * len(states)  # each state's position in `order`
    for k, i in enumerate(order):
        place[i] = k
    groups = []
    for degree, group in itertools.groupby(order, key=lambda i: len(edges[i])):
        members = list(group)
        columns = [
            ([place[edges[i][k][0]] for i in members], [edges[i][k][1] for i in members])
            for k in range(degree)
        ]
        groups.append(([to_goal[i] for i in members], columns))
    chance: list[float] = [0.0] * len(states)
    for _ in range(HORIZON):
        get = chance.__getitem__
        new: list[float] = []
        for base, columns in groups:
            if not columns:
                new += base
                continue
            (js, ps), *rest = columns
            total: Iterable[float] = map(operator.mul, ps, map(get, js))
            for js, ps in rest:  # chained, not run: each state's sum is made when `new` takes it
                total = map(operator.add, total, map(operator.mul, ps, map(get, js)))
            new += map(operator.add, base, total)
        delta = max(map(operator.sub, new, chance), default=0.0)
        chance = new
        if delta < 1e-6:
            break
    return {s: chance[place[i]] for i, s in enumerate(states)}


def _entered(moves: Mapping[State, Sequence[tuple[State, float]]], starts: Iterable[State]) -> set[State]:
    """The states `starts` and every state their `moves` lead to, directly or not."""
    entered: set[State] = set()
    todo = list(starts)
    while todo:
        state = todo.pop()
        if state not in entered:
            entered.add(state)
            todo.extend(after for after, _ in moves.get(state, ()))
    return entered


def _escaped(
    trap: Trap,
    guard: CycleGuard,
    chosen: Mapping[State, str],
    chance: Mapping[State, float],
    goal: set[State],
    outcomes: Callable[[State, str], tuple[tuple[State, float], ...]],
) -> str:
    """The cycle escape as the report names it when, noticed in any of the trap's states, the
    movements it issues lead under the model to states from which the network reaches the goal
    with REACH_CHANCE; "" when from some state they do not. The escape is what Controller.act
    issues instead of the network's decision (the spec's cycle_escape, or the escape tree's
    action in the state where the cycle is noticed), cycle_escape_moves times."""
    escape = guard.escape
    for state in trap.members:
        action = escape if isinstance(escape, str) else escape(state) if escape is not None else None
        action = action or chosen.get(state)
        if action is None:
            return ""
        spread = {state: 1.0}
        for _ in range(guard.moves):
            nxt: dict[State, float] = {}
            for s, p in spread.items():
                if s in goal:
                    nxt[s] = nxt.get(s, 0.0) + p
                    continue
                for after, q in outcomes(s, action):
                    nxt[after] = nxt.get(after, 0.0) + p * q
            spread = nxt
        reached = sum(p * (1.0 if s in goal else chance.get(s, 0.0)) for s, p in spread.items())
        if reached < REACH_CHANCE:
            return ""
    if not isinstance(escape, str):
        return "the learned escape"
    return f"{escape} {guard.moves} time{'s' * (guard.moves != 1)}"


def check_model(
    network: Network, records: Records, spec: Spec, model: OutcomeModel | None = None
) -> ModelCheck | None:
    """The network over every quantized state through the learned outcome model (None: the
    space has more than MAX_STATES states)."""
    records = tally_of(records)
    model = model if model is not None else learn_model(spec, records)
    domains = [sensor.domain for sensor in network.sensors]
    size = 1
    for domain in domains:
        size *= len(domain)
    if size > MAX_STATES:
        return None
    # A history sensor records the last movement (the model leaves history sensors out): after
    # an action, the value it was seen to take most often after that action from the value it
    # had before; from a value the data never saw the action leave, the action's most common
    # value after. From the value before, as an action that is not a movement (a high-level one,
    # an actuator command the sensor does not record) leaves it as it was: the rover's prev_move
    # after a plan is the movement before it, not the movement seen most often before plans.
    history = [i for i, sensor in enumerate(network.sensors) if sensor.history]
    by_action: dict[str, Counter[tuple[Value, ...]]] = {}
    by_before: dict[tuple[str, tuple[Value, ...]], Counter[tuple[Value, ...]]] = {}
    tried: Counter[tuple[State, str]] = Counter()  # the movements made per (state, action)
    for (before, action, end), n in records.moves.items():
        was, now = tuple(before[i] for i in history), tuple(end[i] for i in history)
        by_action.setdefault(action, Counter())[now] += n
        by_before.setdefault((action, was), Counter())[now] += n
        tried[(before, action)] += n

    def likeliest(seen: Counter[tuple[Value, ...]]) -> tuple[Value, ...]:
        return min(seen.items(), key=lambda kv: (-kv[1], str(kv[0])))[0]

    after_history: dict[tuple[str, tuple[Value, ...]], tuple[Value, ...]] = {}

    def history_after(action: str, was: tuple[Value, ...]) -> tuple[Value, ...]:
        value = after_history.get((action, was))
        if value is None:
            seen = by_before.get((action, was)) or by_action.get(action)
            value = likeliest(seen) if seen else tuple(domains[i][0] for i in history)
            after_history[(action, was)] = value
        return value

    made: dict[tuple[str, tuple[Value, ...], tuple[Value, ...]], State] = {}  # outcomes repeat

    def full(action: str, was: tuple[Value, ...], after: tuple[Value, ...]) -> State:
        state = made.get((action, was, after))
        if state is None:
            out = list(after)
            for i, value in zip(history, history_after(action, was)):
                out.insert(i, value)
            state = made[(action, was, after)] = tuple(out)
        return state

    # Many states project to one model state (they differ in history sensors alone): each
    # projected state's kept outcomes once. The history put back takes one value in every
    # outcome of a prediction (it changes in all of them or in none), so keeping before it is
    # put back gives what keeping after does.
    kept: dict[tuple[str, tuple[Value, ...]], tuple[tuple[tuple[Value, ...], float], ...]] = {}

    def outcomes(state: State, action: str) -> tuple[tuple[State, float], ...]:
        projected = model.project(state)
        these = kept.get((action, projected))
        if these is None:
            these = kept[(action, projected)] = likely(projected, model.outcomes(action, projected))
        was = tuple(state[i] for i in history)
        return tuple((full(action, was, after), p) for after, p in these)

    executor = Executor(network)
    # A state that breaks a designer-given invariant is none the robot can be in.
    possible = (s for s in itertools.product(*domains) if model.possible(model.project(s)))
    goal, active, chosen, dead = _decided(executor, possible)
    moves = {state: outcomes(state, action) for state, action in chosen.items()}
    chance = _chances(moves, goal)
    reach = goal | {s for s, c in chance.items() if c >= REACH_CHANCE}
    # The states decided in and those the model leads to, and the ones among them the robot can
    # get into from the states the data visited; only their movements make a graph for the
    # cycles (most states are never entered).
    nodes = set(active).union(after for out in moves.values() for after, _ in out)
    visited = {s for before, _, after in records.moves for s in (before, after)}
    entered = _entered(moves, [s for s in visited if s in nodes]) - goal
    graph: nx.DiGraph = nx.DiGraph()
    graph.add_nodes_from(entered)
    graph.add_edges_from((s, after) for s in entered for after, _ in moves.get(s, ()))
    non_goal = [s for s in nodes if s not in goal]
    traps = [
        dataclasses.replace(trap, tries=sum(tried[(s, chosen[s])] for s in trap.members if s in chosen))
        for trap in _traps(graph, entered, reach, network, active, chosen)
    ]
    guard = CycleGuard(executor)
    if guard.escape is not None and guard.moves > 0:
        traps = [
            dataclasses.replace(trap, escape=_escaped(trap, guard, chosen, chance, goal, outcomes))
            for trap in traps
        ]
    used = set(active.values())
    never = tuple(layer.name for layer in network.layers if layer.name not in used)
    return ModelCheck(
        len(non_goal),
        sum(s in reach for s in non_goal),
        len(entered),
        sum(s in reach for s in entered),
        dead,
        tuple(traps),
        never,
        frozenset(s for s in non_goal if s not in reach),
    )
