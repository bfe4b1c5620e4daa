"""Step 2: group logged movements by the change they made and generalize each group into an operator."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

from reflexc.ir import (
    ANY,
    EQ,
    NE,
    UNCHANGED,
    Literal,
    Operator,
    Pattern,
    Record,
    Records,
    State,
    Value,
    sensor_index,
    tally_of,
)
from reflexc.spec.model import HIGH, LOW, Spec

# Thresholds are spec parameters (reflexc.spec.model.PARAMETERS, docs/reference/spec-language.md).


@dataclass(frozen=True)
class Candidate:
    """One literal considered as a precondition, with the evidence for and against it."""

    literal: Literal
    share: float  # of positives holding it
    rate_with: float  # success rate of tries holding it
    rate_without: float  # success rate of tries lacking it
    tries_without: int
    kept: bool
    reason: str
    safety: bool = False  # a safety condition: the rates are of keeping the movement's conditions


@dataclass(frozen=True)
class GroupReport:
    """What generalizing one group found: its operator (if supported) and every candidate literal."""

    name: str
    positives: int
    tries: int
    actions: tuple[tuple[str, int], ...]
    candidates: tuple[Candidate, ...]
    operator: Operator | None
    warning: str = ""


@dataclass(frozen=True)
class Generalization:
    """The operators learned and known, plus per-group reports and the records set aside."""

    operators: tuple[Operator, ...]
    groups: tuple[GroupReport, ...]
    explained_by_events: int
    high_level_records: int


def event_explains(spec: Spec, record: Record) -> str | None:
    """The name of the known event whose transition this record shows, if any."""
    names = spec.sensor_names
    for event in spec.events:
        pre, post = event.transition.pre, event.transition.post
        if not pre.holds(names, record.before):
            continue
        explicit = [lit for lit in post.literals if lit.op not in (ANY, UNCHANGED)]
        if not explicit:
            continue
        index = sensor_index(names)
        if all(lit.holds(record.after[index[lit.sensor]]) for lit in explicit) and any(
            record.after[index[lit.sensor]] != record.before[index[lit.sensor]] for lit in explicit
        ):
            return event.name
    return None


def group_name(sensor: str, value: Value) -> str:
    return f"{sensor}={value}"


def known_operators(spec: Spec) -> list[Operator]:
    """Operators from the spec: high-level actions, events and designer-given invariants."""
    ops: list[Operator] = []
    for action in spec.actions:
        if action.level != HIGH or action.transition is None:
            continue
        for lit in action.transition.post.literals:
            if lit.op != EQ:
                continue
            pre = Pattern(tuple(p for p in action.transition.pre.literals if p.sensor != lit.sensor))
            ops.append(
                Operator(
                    name=f"{action.name}:{lit}",
                    effect=lit,
                    pre=pre,
                    post=action.transition.post,
                    actions=(action.name,),
                    source="known",
                )
            )
    for event in spec.events:
        for lit in event.transition.post.literals:
            if lit.op in (ANY, UNCHANGED):
                continue
            ops.append(
                Operator(
                    name=f"{event.name}:{lit}",
                    effect=lit,
                    pre=event.transition.pre,
                    post=event.transition.post,
                    actions=(),
                    source="event",
                )
            )
    for given in spec.givens:
        if given.kind == "invariant" and given.effect is not None:
            ops.append(
                Operator(
                    name=f"given:{given.effect}",
                    effect=given.effect,
                    pre=given.condition,
                    post=Pattern(),
                    actions=(),
                    source="given",
                    notes=("designer-given invariant: holds whenever its condition holds",),
                )
            )
    return ops


# The movements as generalizing counts them: each distinct low-level movement once, with
# whether a known event explains it and how many times it was logged. Every figure below is
# a count of movements, so the distinct ones with their counts give the same figures as the
# movements one by one; they are kept in the order each first occurs, so that a tie is met
# in the order the log gives it (`_consequences`' most common value).
Moves = Sequence[tuple[State, str, State, bool, int]]  # (before, action, after, explained, count)
# The tries of one change: (before, action, after, count, whether they made it).
Tries = Sequence[tuple[State, str, State, int, bool]]


def _tally(spec: Spec, records: Records) -> tuple[list[tuple[State, str, State, bool, int]], int]:
    """The distinct low-level movements of `records` with their counts (Moves), and how many
    records were of high-level actions."""
    low = {a.name for a in spec.actions if a.level == LOW}
    high = 0
    explains: dict[tuple[State, State], bool] = {}
    moves = []
    for (before, action, after), n in tally_of(records).moves.items():
        if action not in low:
            high += n
            continue
        ex = explains.get((before, after))
        if ex is None:
            ex = explains[(before, after)] = event_explains(spec, Record(before, action, after)) is not None
        moves.append((before, action, after, ex, n))
    return moves, high


def generalize(spec: Spec, records: Records) -> Generalization:
    """Group low-level movements by each change they made and generalize every group."""
    learnable, high = _tally(spec, records)
    n_explained = sum(n for _, _, _, ex, n in learnable if ex)

    excluded: dict[str, set[str]] = {}
    for given in spec.givens:
        if given.kind == "selector" and given.selector is not None:
            for target in given.targets:
                excluded.setdefault(target, set()).add(given.selector)
    designer: dict[str, tuple[str | None, list[Literal]]] = {}
    for given in spec.givens:
        if given.kind == "achieves" and given.effect is not None:
            _, lits = designer.setdefault(str(given.effect), (given.action, []))
            lits.extend(given.condition.literals)

    reports: list[GroupReport] = []
    operators: list[Operator] = []
    for k, sensor in enumerate(spec.sensors):
        if sensor.history:
            continue
        # The movements that changed sensor k, by the value they changed it to.
        changed: dict[Value, list[tuple[State, str, State, bool, int]]] = {}
        for move in learnable:
            if move[0][k] != move[2][k]:
                changed.setdefault(move[2][k], []).append(move)
        for v in sensor.domain:
            if v not in changed:
                continue
            report = _generalize_group(
                spec, k, v, learnable, changed[v], excluded.get(sensor.name, set()), designer
            )
            if report is None:
                continue
            reports.append(report)
            if report.operator is not None:
                operators.append(report.operator)
    learned = {op.name for op in operators}
    for effect, (action, lits) in sorted(designer.items()):
        if effect in learned or action is None:
            continue
        given = next(g for g in spec.givens if g.kind == "achieves" and str(g.effect) == effect)
        assert given.effect is not None
        operators.append(
            Operator(
                name=effect,
                effect=given.effect,
                pre=Pattern(tuple(lits)),
                post=Pattern(),
                actions=(action,),
                source="learned",
                notes=("designer-given: no logged movement made this change yet",),
            )
        )
    operators.extend(known_operators(spec))
    return Generalization(tuple(operators), tuple(reports), n_explained, high)


def _by_state(positives: Moves, tries: Tries) -> list[tuple[State, int, int, int]]:
    """Per state before (the first-seen first): how many positives, tries and successful tries
    started from it. Every literal is tested on the state before, so these counts are all a
    literal's figures need, and there are far fewer states than movements."""
    counts: dict[State, list[int]] = {}
    for before, _, _, _, n in positives:
        c = counts.get(before)
        if c is None:
            c = counts[before] = [0, 0, 0]
        c[0] += n
    for before, _, _, n, ok in tries:
        c = counts.get(before)
        if c is None:
            c = counts[before] = [0, 0, 0]
        c[1] += n
        if ok:
            c[2] += n
    return [(state, pos, tried, made) for state, (pos, tried, made) in counts.items()]


def _value_counts(
    j: int, states: Sequence[tuple[State, int, int, int]]
) -> tuple[dict[Value, int], dict[Value, int], dict[Value, int]]:
    """Per value of sensor j before: how many positives, tries and successful tries had it."""
    pos: dict[Value, int] = {}
    tried: dict[Value, int] = {}
    made: dict[Value, int] = {}
    for state, p, t, m in states:
        u = state[j]
        pos[u] = pos.get(u, 0) + p
        tried[u] = tried.get(u, 0) + t
        made[u] = made.get(u, 0) + m
    return pos, tried, made


def _holding(lit: Literal, counts: dict[Value, int]) -> int:
    """How many of the counted movements hold `lit` (an = or != literal) on their value."""
    return sum(n for u, n in counts.items() if lit.holds(u))


def _preconditions(
    spec: Spec,
    k: int,
    states: Sequence[tuple[State, int, int, int]],
    excluded: set[str],
    contrast: bool,
) -> tuple[list[Literal], list[Candidate]]:
    """The literals that a change needs, judged from its positives (and, for contrast, its
    tries), counted per state before (`_by_state`).

    Dropping rule (the paper): keep a literal held by `precondition_share` of the positives.
    Contrast: keep it only if, besides, the change is `rate_ratio` times likelier with it than
    without it, and enough tries lacked it that a success among them was to be expected had
    it not mattered (`expected_successes`); otherwise the data cannot tell, and it is dropped.
    """
    share_min = spec.settings.precondition_share
    ratio_min = spec.settings.rate_ratio
    noise = spec.settings.noise_positives
    n_positives = sum(p for _, p, _, _ in states)
    n_tries = sum(t for _, _, t, _ in states)
    n_made = sum(m for _, _, _, m in states)
    candidates: list[Candidate] = []
    pre: list[Literal] = []
    for j, sj in enumerate(spec.sensors):
        if j == k or sj.history or sj.name in excluded:
            continue
        literals = [Literal(sj.name, EQ, (u,)) for u in sj.domain]
        if len(sj.domain) > 2 and spec.settings.not_literals:
            literals += [Literal(sj.name, NE, (u,)) for u in sj.domain]
        pos, tried, made = _value_counts(j, states)
        for lit in literals:
            holding = _holding(lit, pos)
            share = holding / n_positives
            # With few positives one exception already breaks any share below 1: a few
            # (`noise_positives`) may always lack it.
            if share < share_min and n_positives - holding > noise:
                continue
            n_with = _holding(lit, tried)
            made_with = _holding(lit, made)
            n_without = n_tries - n_with
            rate_with = made_with / n_with if n_with else 0.0
            rate_without = (n_made - made_with) / n_without if n_without else 0.0
            if not contrast:
                kept, reason = True, "held by the positives (dropping rule)"
            elif rate_with * n_without < spec.settings.expected_successes:
                kept, reason = False, f"untested: {n_without} tries lacked it, too few to tell"
            elif rate_without == 0.0 or rate_with / rate_without >= ratio_min:
                kept, reason = True, "the change is much likelier with it"
            else:
                kept, reason = False, f"rate ratio {rate_with / max(rate_without, 1e-12):.2f} < {ratio_min}"
            candidates.append(Candidate(lit, share, rate_with, rate_without, n_without, kept, reason))
            if kept:
                pre.append(lit)
                break
    return pre, candidates


# Long on purpose: one contrast test (the loss of the movement's own conditions with a literal
# and without it), with the evidence it reports built where it is measured.
def _safety_literals(
    spec: Spec,
    k: int,
    tries: Tries,
    pre: Sequence[Literal],
    excluded: set[str],
) -> tuple[list[Literal], list[Candidate]]:
    """Two-valued conditions under which the movement stops destroying its own conditions.

    Success alone cannot show them: turning in place with no room to turn still changes the
    angle, but it also bumps into what is beside the rover and so loses "no contact". A
    literal whose absence makes the movement lose one of its conditions (or a known event's
    precondition, such as "no contact", which every movement needs to keep) `safety_ratio`
    times as often is added, and reported as a safety condition.
    """
    names = spec.sensor_names
    ratio = spec.settings.safety_ratio
    min_loss = spec.settings.safety_min_loss
    min_tries = spec.settings.safety_min_tries
    watch = list(pre)
    # A movement that sets off a known event (bumping into something) has lost that event's
    # preconditions too ("no contact"): every movement needs to keep them.
    for event in spec.events:
        for lit in event.transition.pre.literals:
            if all(w.sensor != lit.sensor for w in watch):
                watch.append(lit)
    index = [names.index(lit.sensor) for lit in watch]
    # The tries from states holding every watched literal: (before, count, whether it lost one).
    held = [
        (before, n, any(not lit.holds(after[j]) for lit, j in zip(watch, index)))
        for before, _, after, n, _ in tries
        if all(lit.holds(before[j]) for lit, j in zip(watch, index))
    ]
    n_held = sum(n for _, n, _ in held)

    out: list[Literal] = []
    cands: list[Candidate] = []
    named = {lit.sensor for lit in pre}
    for j, sj in enumerate(spec.sensors):
        if j == k or sj.history or sj.name in excluded or sj.name in named or len(sj.domain) != 2:
            continue
        tried: dict[Value, int] = {}
        lost: dict[Value, int] = {}
        for before, n, loses in held:
            u = before[j]
            tried[u] = tried.get(u, 0) + n
            if loses:
                lost[u] = lost.get(u, 0) + n
        n_lost = sum(lost.values())
        for u in sj.domain:
            n_with, lost_with = tried.get(u, 0), lost.get(u, 0)
            n_without, lost_without = n_held - n_with, n_lost - lost_with
            if n_with < max(min_tries, 1) or n_without < max(min_tries, 1):
                continue  # (a rate needs at least one try, whatever safety_min_tries allows)
            loss_with = lost_with / n_with
            loss_without = lost_without / n_without
            if loss_without >= min_loss and loss_without >= ratio * max(loss_with, 1e-9):
                lit = Literal(sj.name, EQ, (u,))
                out.append(lit)
                cands.append(
                    Candidate(
                        lit,
                        n_with / n_held,
                        1.0 - loss_with,
                        1.0 - loss_without,
                        n_without,
                        True,
                        f"safety: without it the movement loses its conditions in {loss_without:.0%} "
                        f"of tries, with it in {loss_with:.0%}",
                        safety=True,
                    )
                )
                break
    return out, cands


def _generalize_group(
    spec: Spec,
    k: int,
    v: Value,
    moves: Moves,
    changed: Moves,
    excluded: set[str],
    designer: dict[str, tuple[str | None, list[Literal]]],
) -> GroupReport | None:
    """What the movements say about the change to sensor k = v (`changed`: those that changed
    sensor k to v): the operator that makes it (or why there is none), with the evidence for
    each condition."""
    sensors = spec.sensors
    name = group_name(sensors[k].name, v)
    positives = [move for move in changed if not move[3]]
    if not positives:
        return None
    n_positives = sum(n for *_, n in positives)
    counts: Counter[str] = Counter()
    for _, action, _, _, n in positives:
        counts[action] += n
    actions = tuple(
        sorted(
            (a for a, c in counts.items() if c >= max(2, spec.settings.min_action_share * n_positives)),
            key=lambda a: (-counts[a], a),
        )
    ) or tuple(sorted(counts, key=lambda a: (-counts[a], a)))
    chosen = set(actions)
    tries = [
        (before, action, after, n, not ex and after[k] == v)
        for before, action, after, ex, n in moves
        if before[k] != v and action in chosen
    ]
    notes: list[str] = []
    if spec.settings.generalizer != "contrast":
        pre, candidates = _preconditions(spec, k, _by_state(positives, tries), excluded, False)
    else:
        pre, candidates, actions = _conditions_per_action(
            spec, k, name, positives, tries, actions, counts, excluded, designer, notes
        )
    for lit in designer.get(name, (None, []))[1]:
        pre = [p for p in pre if p.sensor != lit.sensor] + [lit]
    order = {s.name: i for i, s in enumerate(sensors)}
    pre.sort(key=lambda lit: order[lit.sensor])
    post = _consequences(spec, k, v, positives)

    # Contradictions: the same quantized state and action that made the change once and not another time.
    outcome: dict[tuple[object, str], set[bool]] = {}
    for before, action, _, _, ok in tries:
        outcome.setdefault((before, action), set()).add(ok)
    contradictions = sum(1 for seen in outcome.values() if len(seen) > 1)

    operator, warning = _group_operator(
        spec, k, v, positives, tries, pre, post, actions, contradictions, notes, designer
    )
    return GroupReport(
        name,
        n_positives,
        sum(n for _, _, _, n, _ in tries),
        tuple((a, counts[a]) for a in sorted(counts, key=lambda a: (-counts[a], a))),
        tuple(candidates),
        operator,
        warning,
    )


def _conditions_per_action(
    spec: Spec,
    k: int,
    name: str,
    positives: Moves,
    tries: Tries,
    actions: tuple[str, ...],
    counts: Counter[str],
    excluded: set[str],
    designer: dict[str, tuple[str | None, list[Literal]]],
    notes: list[str],
) -> tuple[list[Literal], list[Candidate], tuple[str, ...]]:
    """The contrast generalizer's conditions of a change: those of the action that makes it most
    reliably under its own conditions; and the group's actions, the chosen one first. What
    each action showed is added to `notes`."""
    # Different movements make the same change from different states (forward onto a
    # target ahead, back onto one behind); pooling them hides what each needs. Each
    # action gets its own conditions, and the chain uses those of the action that,
    # under its conditions, makes the change most reliably. An action with fewer than
    # `min_support` positives competes only when none has that many: conditions from two
    # positives hold in both by chance (backing up "turned to the target" only when at
    # it, seen twice in 400 random movements, took the turning layer over).
    best: tuple[float, int, str, list[Literal], list[Candidate]] | None = None
    supported = any(counts[a] >= spec.settings.min_support for a in actions)
    names = spec.sensor_names
    for action in actions:
        pos_a = [move for move in positives if move[1] == action]
        n_pos_a = sum(n for *_, n in pos_a)
        tries_a = [t for t in tries if t[1] == action]
        states = _by_state(pos_a, tries_a)
        pre_a, cand_a = _preconditions(spec, k, states, excluded, True)
        if spec.settings.safety_conditions:
            safe, cand_s = _safety_literals(spec, k, tries_a, pre_a, excluded)
            pre_a, cand_a = pre_a + safe, cand_a + cand_s
        condition = Pattern(tuple(pre_a))
        held = [(t, m) for state, _, t, m in states if condition.holds(names, state)]
        n_held = sum(t for t, _ in held)
        rate = sum(m for _, m in held) / n_held if n_held else 0.0
        notes.append(f"{action}: {n_pos_a} positives, rate {rate:.2f} under {condition}")
        key = rate
        if supported and n_pos_a < spec.settings.min_support:
            key = rate - 2.0  # below every supported action
        if designer.get(name, (None, []))[0] == action:
            key = 2.0  # the designer named this movement: above every other
        if best is None or (key, n_pos_a) > (best[0], best[1]):
            best = (key, n_pos_a, action, pre_a, cand_a)
    assert best is not None
    pre, candidates = best[3], best[4]
    named = designer.get(name, (None, []))[0]
    if named is not None and named not in actions:
        # The designer's movement made none of these changes (say, after a fault): the
        # chain still relies on it, with the designer's conditions alone.
        pre, candidates = [], []
        notes.append(f"chain uses {named}, which the designer named; it made none of these changes")
        actions = (named,) + actions
    else:
        notes.append(f"chain uses the conditions of {best[2]}")
        actions = (best[2],) + tuple(a for a in actions if a != best[2])
    return pre, candidates, actions


def _consequences(spec: Spec, k: int, v: Value, positives: Moves) -> list[Literal]:
    """The post of the change to sensor k = v: each other sensor unchanged, always one value,
    or anything, as the positives agree."""
    sensors = spec.sensors
    n_positives = sum(n for *_, n in positives)
    post: list[Literal] = [Literal(sensors[k].name, EQ, (v,))]
    for j, sj in enumerate(sensors):
        if j == k or sj.history:
            continue
        same = sum(n for before, _, after, _, n in positives if after[j] == before[j]) / n_positives
        values: Counter[Value] = Counter()
        for _, _, after, _, n in positives:
            values[after[j]] += n
        top, top_count = values.most_common(1)[0]
        if same >= spec.settings.consequence_share:
            post.append(Literal(sj.name, UNCHANGED))
        elif top_count / n_positives >= spec.settings.consequence_share:
            post.append(Literal(sj.name, EQ, (top,)))
        else:
            post.append(Literal(sj.name, ANY))
    return post


def wilson_lower(successes: int, n: int, z: float = 1.96) -> float:
    """The lower end of the Wilson score interval of a success rate (95% by default)."""
    if n == 0:
        return 0.0
    p = successes / n
    centre = p + z * z / (2 * n)
    spread = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (centre - spread) / (1 + z * z / n)


def _reliable(
    spec: Spec,
    positives: Moves,
    tries: Tries,
    pre: Sequence[Literal],
    actions: tuple[str, ...],
) -> bool:
    """Whether a change with fewer than `min_support` positives is still no coincidence: its
    chosen action made it under its conditions so reliably that even the low end of the rate's
    95% interval reaches `evidence_rate` (5 of 5 tries: yes; 3 in 300 tries: no; 2 of 2: no)."""
    condition = Pattern(tuple(pre))
    names = spec.sensor_names
    held = sum(
        n for before, action, _, n, _ in tries if action == actions[0] and condition.holds(names, before)
    )
    made = sum(
        n for before, action, *_, n in positives if action == actions[0] and condition.holds(names, before)
    )
    return wilson_lower(min(made, held), held) >= spec.settings.evidence_rate


def _group_operator(
    spec: Spec,
    k: int,
    v: Value,
    positives: Moves,
    tries: Tries,
    pre: list[Literal],
    post: list[Literal],
    actions: tuple[str, ...],
    contradictions: int,
    notes: list[str],
    designer: dict[str, tuple[str | None, list[Literal]]],
) -> tuple[Operator | None, str]:
    """The learned operator of a change, or None with why there is none: too few positives,
    unless the designer named its movement (then its conditions are the designer's alone)."""
    sensors = spec.sensors
    name = group_name(sensors[k].name, v)
    order = {s.name: i for i, s in enumerate(sensors)}
    min_support = spec.settings.min_support
    n_positives = sum(n for *_, n in positives)
    n_tries = sum(n for _, _, _, n, _ in tries)
    warning = ""
    operator: Operator | None = None
    given_action, given_pre = designer.get(name, (None, []))
    if given_action is not None:
        # The designer vouches for the movement, so a few positives suffice to add what
        # else it needs (the evidence test stays as strict as ever).
        min_support = min(min_support, spec.settings.designer_min_support)
    if n_positives < min_support and given_action is not None:
        # Too little data to learn conditions, but the designer said which movement makes
        # this change and when: use exactly that until the data catch up.
        warning = f"only {n_positives} positives (min_support {min_support}); designer-given conditions only"
        operator = Operator(
            name=name,
            effect=Literal(sensors[k].name, EQ, (v,)),
            pre=Pattern(tuple(sorted(given_pre, key=lambda lit: order[lit.sensor]))),
            post=Pattern(tuple(post)),
            actions=(given_action,),
            source="learned",
            support=n_positives,
            tries=n_tries,
            contradictions=contradictions,
            notes=("designer-given: " + warning,),
        )
    elif n_positives < min_support and not _reliable(spec, positives, tries, pre, actions):
        warning = f"only {n_positives} positives (min_support {min_support}); not used"
    else:
        operator = Operator(
            name=name,
            effect=Literal(sensors[k].name, EQ, (v,)),
            pre=Pattern(tuple(pre)),
            post=Pattern(tuple(post)),
            actions=actions,
            source="learned",
            support=n_positives,
            tries=n_tries,
            contradictions=contradictions,
            notes=tuple(notes),
        )
    return operator, warning
