"""Step 4a: STRIPS-style backward chaining from the goal over the operators, giving the subgoal chain."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import networkx as nx

from reflexc.ir import ANY, EQ, UNCHANGED, Literal, Operator, Pattern
from reflexc.spec.model import Spec

# Which operator serves a subgoal when several could: designer knowledge first, then known
# transitions of high-level actions, then learned ones (most support first).
SOURCE_RANK = {"given": 0, "known": 1, "learned": 2}


@dataclass(frozen=True)
class ChainStep:
    """One subgoal of the chain: the literal, the operator that achieves it, and what it needs."""

    literal: Literal
    operator: Operator
    condition: Pattern
    depth: int
    needed_by: str | None  # the subgoal (or None: the goal) that needs it
    discovered: int  # breadth-first discovery order


@dataclass(frozen=True)
class Chain:
    steps: tuple[ChainStep, ...]  # in layer priority order: nearest the goal first
    missing: tuple[tuple[Literal, str | None], ...]  # subgoals no operator achieves, and who needs them
    problems: tuple[str, ...]  # conflicts found and how they were resolved

    @property
    def complete(self) -> bool:
        return not self.missing


def achieves(op: Operator, lit: Literal) -> bool:
    if op.effect.sensor != lit.sensor or op.effect.op != EQ:
        return False
    return lit.holds(op.effect.values[0])


def choose_operator(operators: Sequence[Operator], lit: Literal) -> Operator | None:
    usable = [op for op in operators if op.source in SOURCE_RANK and achieves(op, lit)]
    if not usable:
        return None
    return min(usable, key=lambda op: (SOURCE_RANK[op.source], -op.support, op.name))


def backward_chain(spec: Spec, operators: Sequence[Operator]) -> Chain:
    """Chain back from the goal: every literal a subgoal needs becomes a subgoal of its own.

    Layer order (docs/semantics.md): a layer comes before every layer that achieves one of its
    conditions; layers that do not depend on each other keep breadth-first discovery order
    from the goal.
    """
    queue: list[tuple[Literal, str | None, int]] = [
        (lit, None, 0) for lit in spec.goal.literals if lit.op not in (ANY, UNCHANGED)
    ]
    steps: dict[str, ChainStep] = {}
    missing: list[tuple[Literal, str | None]] = []
    seen_missing: set[str] = set()
    while queue:
        lit, parent, depth = queue.pop(0)
        key = str(lit)
        if key in steps or key in seen_missing:
            continue
        op = choose_operator(operators, lit)
        if op is None:
            missing.append((lit, parent))
            seen_missing.add(key)
            continue
        condition = Pattern(
            tuple(c for c in op.pre.literals if c.sensor != lit.sensor and c.op not in (ANY, UNCHANGED))
        )
        steps[key] = ChainStep(lit, op, condition, depth, parent, len(steps))
        queue.extend((c, key, depth + 1) for c in condition.literals)

    problems: list[str] = []
    graph: nx.DiGraph = nx.DiGraph()
    for key, step in steps.items():
        graph.add_node(key)
        for c in step.condition.literals:
            if str(c) in steps:
                graph.add_edge(key, str(c))
    # A cycle (A needs B, B needs A) has no layer order; cut the edge that points back to the
    # subgoal discovered earlier, and say so.
    while True:
        try:
            cycle = nx.find_cycle(graph)
        except nx.NetworkXNoCycle:
            break
        back = max(cycle, key=lambda edge: steps[edge[0]].discovered)
        graph.remove_edge(back[0], back[1])
        problems.append(f"cycle: {back[0]} needs {back[1]}, which needs it back; the need was ignored")
    for a in steps.values():
        for b in steps.values():
            if a.literal.sensor == b.literal.sensor and str(a.literal) < str(b.literal):
                problems.append(f"self-defeating subgoals: {a.literal} and {b.literal} are both needed")
    order = list(nx.lexicographical_topological_sort(graph, key=lambda k: steps[k].discovered))
    return Chain(tuple(steps[k] for k in order), tuple(missing), tuple(problems))
