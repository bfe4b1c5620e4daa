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
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import networkx as nx

from reflexc.ir import Network, Record, State
from reflexc.plan.executor import Executor


@dataclass(frozen=True)
class Trap:
    """States the network circles without a way to the goal."""

    states: int
    layers: tuple[str, ...]  # the layers active in them ("(none)": no layer, the fallback)
    actions: tuple[str, ...]
    example: tuple[tuple[str, object], ...]  # one of its states, sensor by sensor


@dataclass(frozen=True)
class Verification:
    states: int  # states the data visited that are not the goal
    reach: int  # ... from which the goal can be reached
    untried: int  # ... where the network's action was never tried there
    dead_ends: int  # ... where the network has no action
    traps: tuple[Trap, ...]
    never_active: tuple[str, ...]

    @property
    def share(self) -> float:
        return self.reach / self.states if self.states else 1.0

    @property
    def problems(self) -> bool:
        return bool(self.traps or self.never_active or self.dead_ends)

    def summary(self) -> str:
        text = (
            f"from {self.reach} of the {self.states} states the data visited ({self.share:.0%}) the network "
            f"reaches the goal through outcomes seen in the data"
        )
        parts = []
        if self.traps:
            parts.append(f"{len(self.traps)} cycle{'s' * (len(self.traps) != 1)} with no way out")
        if self.untried:
            parts.append(f"{self.untried} states where it tries what the data never tried there")
        if self.dead_ends:
            parts.append(f"{self.dead_ends} states where it has no action")
        if self.never_active:
            parts.append(f"layers never active: {', '.join(self.never_active)}")
        return text + ("; " + "; ".join(parts) if parts else "")


def verify(network: Network, records: Sequence[Record]) -> Verification:
    """The network run over every state of `records` through the outcomes seen in them."""
    executor = Executor(network)
    seen: dict[tuple[State, str], set[State]] = {}
    states: set[State] = set()
    for r in records:
        seen.setdefault((r.before, r.action), set()).add(r.after)
        states.add(r.before)
        states.add(r.after)
    ordered = sorted(states, key=lambda s: tuple(map(str, s)))
    graph: nx.DiGraph = nx.DiGraph()
    goal: set[State] = set()
    active: dict[State, str] = {}
    chosen: dict[State, str] = {}
    untried = dead = 0
    for state in ordered:
        decision = executor.decide_state(state)
        if decision.goal_reached:
            goal.add(state)
            continue
        graph.add_node(state)
        active[state] = decision.layer or "(none)"
        if decision.action is None:
            dead += 1
            continue
        chosen[state] = decision.action
        after = seen.get((state, decision.action))
        if after is None:
            untried += 1
            continue
        for nxt in sorted(after, key=lambda s: tuple(map(str, s))):
            graph.add_edge(state, nxt)
    reach = set(goal)
    for g in goal:
        if g in graph:  # a goal state some movement was seen to end in
            reach |= nx.ancestors(graph, g)
    traps = []
    stuck = graph.subgraph([s for s in graph.nodes if s not in reach])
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
            )
        )
    used = set(active.values())
    never = tuple(layer.name for layer in network.layers if layer.name not in used)
    non_goal = [s for s in ordered if s not in goal]
    return Verification(len(non_goal), sum(s in reach for s in non_goal), untried, dead, tuple(traps), never)
