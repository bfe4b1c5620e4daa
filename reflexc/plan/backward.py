"""Step 4a: STRIPS-style backward chaining from the goal over the operators, giving the subgoal chain."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import networkx as nx

from reflexc.ir import (
    ANY,
    EQ,
    NE,
    UNCHANGED,
    Literal,
    Move,
    Operator,
    Pattern,
    Records,
    Tally,
    Value,
    tally_of,
)
from reflexc.learn.generalize import wilson_lower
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


def conflicts(problems: Sequence[str]) -> tuple[str, ...]:
    """The chain problems that leave its layers working against each other: a sensor needed
    one way and the other, or a layer that undoes what a layer above it needs."""
    return tuple(p for p in problems if p.startswith("self-defeating") or "a layer above needs" in p)


def achieves(op: Operator, lit: Literal) -> bool:
    if op.effect.sensor != lit.sensor or op.effect.op != EQ:
        return False
    return lit.holds(op.effect.values[0])


def designer_given(spec: Spec, op: Operator, lit: Literal) -> bool:
    return any(
        g.kind == "achieves" and str(g.effect) == op.name and lit in g.condition.literals for g in spec.givens
    )


def choose_operator(operators: Sequence[Operator], lit: Literal) -> Operator | None:
    usable = [op for op in operators if op.source in SOURCE_RANK and achieves(op, lit)]
    if not usable:
        return None
    return min(usable, key=lambda op: (SOURCE_RANK[op.source], -op.support, op.name))


def sets(spec: Spec, op: Operator, sensor: str) -> tuple[Value, ...] | None:
    """The values `op` may leave `sensor` at, when its post sets the sensor; None when it does
    not (the sensor is unchanged or unnamed). A known operator's `*` counts as setting it (the
    designer says it changes); a learned one's does not (its positives merely disagree), so
    only a learned consequence of one value does."""
    for lit in op.post.literals:
        if lit.sensor != sensor or lit.op == UNCHANGED:
            continue
        if lit.op == ANY:
            return spec.sensor(sensor).domain if op.source != "learned" else None
        return tuple(v for v in spec.sensor(sensor).domain if lit.holds(v))
    return None


def threatens(spec: Spec, op: Operator, lit: Literal) -> bool:
    """Whether running `op` may undo `lit` (STRIPS: the operator deletes it)."""
    values = sets(spec, op, lit.sensor)
    return values is not None and any(not lit.holds(v) for v in values)


def clobber_rate(spec: Spec, records: Records, actor: ChainStep, victim: Literal) -> float:
    """How often pursuing `actor` (its operator's actions, from states where its subgoal does
    not hold yet) undoes `victim`, among the tries where `victim` held before."""
    names = spec.sensor_names
    k = names.index(actor.literal.sensor)
    j = names.index(victim.sensor)
    actions = set(actor.operator.actions)

    def count(held_lost: list[int], move: Move, n: int) -> None:
        before, action, after = move
        if action not in actions or actor.literal.holds(before[k]) or not victim.holds(before[j]):
            return
        held_lost[0] += n
        if not victim.holds(after[j]):
            held_lost[1] += n

    key = ("clobber_rate", actor.literal, actor.operator.actions, victim)
    held, lost = tally_of(records).fold(spec, key, lambda: [0, 0], count)
    return lost / held if held else 0.0


def restores_itself(spec: Spec, records: Records, op: Operator, lit: Literal) -> tuple[bool, str]:
    """Whether the operator's own movement restores a lost two-valued precondition at least as
    often as any other action does, in the operator's context (docs/guides/learning.md, step 4):
    then pursuing it separately only undoes the operator's progress (e.g. backing off an
    obstacle passed while driving to the target, then driving on into it again)."""
    names = spec.sensor_names
    if len(spec.sensor(lit.sensor).domain) != 2 or not op.actions:
        return False, ""
    j = names.index(lit.sensor)
    k = names.index(op.effect.sensor)
    others = Pattern(tuple(c for c in op.pre.literals if c.sensor != lit.sensor))

    def count(tries: dict[str, list[int]], move: Move, n: int) -> None:
        before, action, after = move
        if lit.holds(before[j]) or op.effect.holds(before[k]) or not others.holds(names, before):
            return
        counts = tries.get(action)
        if counts is None:
            counts = tries[action] = [0, 0]
        if lit.holds(after[j]):
            counts[0] += n
        counts[1] += n

    # Per action: the tries in context that restored it, and the tries.
    tries = tally_of(records).fold(spec, ("restores_itself", lit, op.effect, others), dict, count)
    own = op.actions[0]
    # Where actions were tried too rarely in context, the comparison says nothing. The share
    # is below 1: the best other action is often the plain reverse of the movement that broke
    # the precondition, which restores it in one step and hands the parent the same state.
    min_tries = spec.settings.restore_min_tries
    share = spec.settings.restore_share
    rates = {a: restored / n for a, (restored, n) in tries.items() if n >= min_tries}
    if own not in rates or len(rates) < 2:
        return False, ""
    best_other = max((rate, a) for a, rate in rates.items() if a != own)
    if rates[own] > 0 and rates[own] >= share * best_other[0]:
        return (
            True,
            f"{own} restores it in {rates[own]:.0%} of tries there, {best_other[1]} in {best_other[0]:.0%}",
        )
    return False, ""


def _drop_self_restored(
    spec: Spec, records: Tally, op: Operator, kept: list[Literal], problems: list[str]
) -> list[Literal]:
    """`kept` without the learned preconditions the operator's own movement restores. Each is
    judged where the others still kept hold: a condition dropped (a skew such as "not yet at
    the goal", which narrows the tries in context to a handful) must not keep another one in,
    so the test repeats until nothing more is dropped."""
    while True:
        still = [
            x
            for x in op.pre.literals
            if x in kept or x.sensor == op.effect.sensor or x.op in (ANY, UNCHANGED)
        ]
        context = replace(op, pre=Pattern(tuple(still)))
        for c in kept:
            if designer_given(spec, op, c):
                continue
            drop, why = restores_itself(spec, records, context, c)
            if drop:
                problems.append(f"dropped {c} from {op.name}: its own movement restores it ({why})")
                kept = [x for x in kept if x != c]
                break
        else:
            return kept


def shown_needed(spec: Spec, records: Records, op: Operator, lit: Literal) -> str:
    """Why the data show the learned operator's change needs `lit` ("": they do not): among the
    tries of its movement from where the change has not happened and its other preconditions
    hold, the change is made less often without `lit` than with it, beyond doubt (the 95%
    Wilson intervals of the two rates do not overlap)."""
    tally = tally_of(records)
    if not tally.records or not op.actions:
        return ""
    names = spec.sensor_names
    j = names.index(lit.sensor)
    k = names.index(op.effect.sensor)
    others = Pattern(tuple(c for c in op.pre.literals if c.sensor not in (lit.sensor, op.effect.sensor)))

    def count(both: tuple[list[int], list[int]], move: Move, n: int) -> None:
        before, action, after = move
        if action not in op.actions or op.effect.holds(before[k]) or not others.holds(names, before):
            return
        counts = both[0] if lit.holds(before[j]) else both[1]
        if op.effect.holds(after[k]):
            counts[0] += n
        counts[1] += n

    # Changes made and tries, with `lit` and without it.
    key = ("shown_needed", lit, op.actions, op.effect, others)
    with_lit, without = tally.fold(spec, key, lambda: ([0, 0], [0, 0]), count)
    if not without[1] or not with_lit[1]:
        return ""
    upper_without = 1.0 - wilson_lower(without[1] - without[0], without[1])
    if upper_without >= wilson_lower(with_lit[0], with_lit[1]):
        return ""
    return (
        f"the data show it is needed (made in {with_lit[0]} of {with_lit[1]} tries with it, "
        f"{without[0]} of {without[1]} without)"
    )


def backward_chain(spec: Spec, operators: Sequence[Operator], records: Records = ()) -> Chain:
    """Chain back from the goal, order the subgoals into one plan, and regress the goal
    through it, so each layer's condition holds exactly what the rest of the plan needs.

    docs/reference/semantics.md states the rules: every literal an operator needs becomes a subgoal
    (breadth first from the goal); a subgoal is achieved after the subgoals it needs; of two
    subgoals that do not need each other, the one whose pursuit disturbs the other more
    (measured on `records`) is achieved first; otherwise discovery order decides. Layer i's
    condition is what its operator needs plus what the layers above it still need.
    """
    problems: list[str] = []
    tally = tally_of(records)
    steps, missing = _discover(spec, operators, tally, problems)
    plan = _order(spec, steps, tally, problems)
    ordered = _regress(spec, steps, plan, problems)
    return Chain(tuple(ordered), tuple(missing), tuple(problems))


def _discover(
    spec: Spec, operators: Sequence[Operator], records: Tally, problems: list[str]
) -> tuple[dict[str, ChainStep], list[tuple[Literal, str | None]]]:
    """Breadth first from the goal: each subgoal's operator and the literals it needs (its
    learned preconditions that nothing restores and the data do not show it needs, or that its
    own movement restores, dropped and reported in `problems`); and the subgoals no operator
    achieves."""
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
        kept = []
        held: set[Literal] = set()  # kept conditions the pursuit of an ancestor makes hold
        for c in op.pre.literals:
            if c.sensor == lit.sensor or c.op in (ANY, UNCHANGED):
                continue
            if (
                op.source == "learned"
                and choose_operator(operators, c) is None
                and not designer_given(spec, op, c)
            ):
                # No operator restores it once lost. A skew of random data (a flag that rarely
                # changes) is dropped and reported. One the data show the change needs stays,
                # and the chain reports it missing: dropped, it left a network that pursues the
                # subgoal where it cannot be made. A condition the designer gave is a fact: it stays.
                shown = shown_needed(spec, records, op, c)
                if not shown:
                    problems.append(
                        f"dropped {c} from {op.name}: a learned precondition that no operator restores"
                    )
                    continue
                problems.append(f"kept {c} for {op.name}: no operator restores it, and {shown}")
                pursued = _pursued_with(spec, steps, lit, parent, c)
                if pursued is not None:
                    # No subgoal: this layer is pursued only while `pursued` does not hold
                    # yet, and then `c` holds (the key is on the floor until it is taken).
                    problems.append(f"{c} needs no layer: it holds while {pursued} is pursued")
                    held.add(c)
            kept.append(c)
        if op.source == "learned" and records.records:
            kept = _drop_self_restored(spec, records, op, kept, problems)
        needs = Pattern(tuple(kept))
        steps[key] = ChainStep(lit, op, needs, depth, parent, len(steps))
        queue.extend((c, key, depth + 1) for c in needs.literals if c not in held)
    return steps, missing


def _pursued_with(
    spec: Spec, steps: dict[str, ChainStep], lit: Literal, parent: str | None, c: Literal
) -> Literal | None:
    """The subgoal, `lit` or one of the subgoals that need it (up to the goal), whose pursuit
    makes condition `c` hold: one on c's sensor, `s = v`, where c is `s != v` or, for a sensor
    of two values, `s = u` with u the other value. While a subgoal is pursued it does not hold
    yet, so c does. None: no such subgoal."""
    two_valued = len(spec.sensor(c.sensor).domain) == 2
    at = lit
    while True:
        if at.sensor == c.sensor and at.op == EQ:
            if c.op == NE and c.values == at.values:
                return at
            if c.op == EQ and c.values != at.values and two_valued:
                return at
        if parent is None:
            return None
        at, parent = steps[parent].literal, steps[parent].needed_by


def _order(spec: Spec, steps: dict[str, ChainStep], records: Tally, problems: list[str]) -> list[str]:
    """The subgoals in layer order, nearest the goal first: each achieved after what it needs
    (cycles broken at the latest-discovered need, which leaves that step's condition in `steps`
    too); of two siblings, the one whose operator
    undoes the other's literal first (threat ordering, from known posts and learned
    one-value consequences); then by measured disturbance; then by discovery order."""
    # Achievement order: an edge b -> a means "b is achieved before a".
    graph: nx.DiGraph = nx.DiGraph()
    graph.add_nodes_from(steps)
    for key, step in steps.items():
        for c in step.condition.literals:
            if str(c) in steps:
                graph.add_edge(str(c), key)
    while True:
        try:
            cycle = nx.find_cycle(graph)
        except nx.NetworkXNoCycle:
            break
        back = max(cycle, key=lambda edge: steps[edge[1]].discovered)
        graph.remove_edge(back[0], back[1])
        # The need is dropped from the condition too: no order achieves it before the layer
        # that needs it, so kept, it would stop that layer (and, regressed, every layer below
        # it) wherever it does not hold already: "not yet at the goal" learned for turning
        # left the rover unable to do anything but finish.
        step = steps[back[1]]
        kept = tuple(c for c in step.condition.literals if str(c) != back[0])
        steps[back[1]] = replace(step, condition=Pattern(kept))
        problems.append(f"cycle: {back[1]} needs {back[0]}, which needs it back; the need was ignored")
    learned_or_known = [k for k, st in steps.items() if st.operator.source != "given"]
    for i, a in enumerate(learned_or_known):
        for b in learned_or_known[i + 1 :]:
            a_undoes_b = threatens(spec, steps[a].operator, steps[b].literal)
            b_undoes_a = threatens(spec, steps[b].operator, steps[a].literal)
            if a_undoes_b == b_undoes_a:
                continue  # neither or both: measured disturbance decides
            first, then = (a, b) if a_undoes_b else (b, a)
            if nx.has_path(graph, then, first) or graph.has_edge(first, then):
                continue
            graph.add_edge(first, then)
            problems.append(f"order: {first} before {then} ({steps[first].operator.name} may undo {then})")
    if records.records:
        pairs = []
        for i, a in enumerate(learned_or_known):
            for b in learned_or_known[i + 1 :]:
                ab = clobber_rate(spec, records, steps[a], steps[b].literal)
                ba = clobber_rate(spec, records, steps[b], steps[a].literal)
                if abs(ab - ba) > spec.settings.clobber_margin:
                    first, then = (a, b) if ab > ba else (b, a)
                    pairs.append((abs(ab - ba), first, then, max(ab, ba), min(ab, ba)))
        for _, first, then, hi, lo in sorted(pairs, key=lambda p: (-p[0], p[1], p[2])):
            if nx.has_path(graph, then, first) or graph.has_edge(first, then):
                continue
            graph.add_edge(first, then)
            problems.append(
                f"order: {first} before {then} (pursuing {first} undoes {then} in {hi:.0%} of tries, "
                f"the other way round {lo:.0%})"
            )
    for sa in steps.values():
        for sb in steps.values():
            if sa.literal.sensor == sb.literal.sensor and str(sa.literal) < str(sb.literal):
                problems.append(f"self-defeating subgoals: {sa.literal} and {sb.literal} are both needed")
    achieve = list(nx.lexicographical_topological_sort(graph, key=lambda k: -steps[k].discovered))
    return list(reversed(achieve))  # nearest the goal first


def _regress(
    spec: Spec, steps: dict[str, ChainStep], plan: list[str], problems: list[str]
) -> list[ChainStep]:
    """The goal regressed through the plan: each layer's condition is what its operator needs
    plus what the layers above it still need."""
    # Regress the goal through the plan: what must hold when each layer acts.
    needed: list[Literal] = [lit for lit in spec.goal.literals if lit.op not in (ANY, UNCHANGED)]
    ordered: list[ChainStep] = []
    sensor_order = {name: i for i, name in enumerate(spec.sensor_names)}
    for key in plan:
        step = steps[key]
        own = step.literal.sensor
        condition = [c for c in step.condition.literals]
        for lit in needed:
            if lit.sensor != own and sets(spec, step.operator, lit.sensor) is not None:
                # Not inherited through an operator that sets the sensor: the layer above
                # cannot rely on it holding before this one acts.
                if threatens(spec, step.operator, lit):
                    problems.append(f"{step.operator.name} may undo {lit}, which a layer above needs")
                continue
            if lit.sensor == own or any(c.sensor == lit.sensor for c in condition):
                if any(c.sensor == lit.sensor and c != lit for c in condition):
                    problems.append(
                        f"{step.literal} needs {[c for c in condition if c.sensor == lit.sensor][0]}, but a layer above needs {lit}"
                    )
                continue
            condition.append(lit)
        condition.sort(key=lambda c: sensor_order[c.sensor])
        ordered.append(
            ChainStep(
                step.literal,
                step.operator,
                Pattern(tuple(condition)),
                step.depth,
                step.needed_by,
                step.discovered,
            )
        )
        needed = condition
    return ordered
