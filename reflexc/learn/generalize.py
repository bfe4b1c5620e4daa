"""Step 2: group logged movements by the change they made and generalize each group into an operator."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

from reflexc.ir import ANY, EQ, NE, UNCHANGED, Literal, Operator, Pattern, Record, Value, sensor_index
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


def generalize(spec: Spec, records: Sequence[Record]) -> Generalization:
    """Group low-level movements by each change they made and generalize every group."""
    level = {a.name: a.level for a in spec.actions}
    learnable: list[Record] = []
    explained: list[bool] = []
    high = 0
    n_explained = 0
    for r in records:
        if level.get(r.action) != LOW:
            high += 1
            continue
        ex = event_explains(spec, r) is not None
        n_explained += ex
        learnable.append(r)
        explained.append(ex)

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
        for v in sensor.domain:
            report = _generalize_group(
                spec, k, v, learnable, explained, excluded.get(sensor.name, set()), designer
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


def _preconditions(
    spec: Spec,
    k: int,
    positives: Sequence[Record],
    tries: Sequence[tuple[Record, bool]],
    excluded: set[str],
    contrast: bool,
) -> tuple[list[Literal], list[Candidate]]:
    """The literals that a change needs, judged from its positives (and, for contrast, its tries).

    Dropping rule (the paper): keep a literal held by `precondition_share` of the positives.
    Contrast: keep it only if, besides, the change is `rate_ratio` times likelier with it than
    without it, and enough tries lacked it that a success among them was to be expected had
    it not mattered (`expected_successes`); otherwise the data cannot tell, and it is dropped.
    """
    share_min = spec.settings.precondition_share
    ratio_min = spec.settings.rate_ratio
    noise = spec.settings.noise_positives
    candidates: list[Candidate] = []
    pre: list[Literal] = []
    for j, sj in enumerate(spec.sensors):
        if j == k or sj.history or sj.name in excluded:
            continue
        literals = [Literal(sj.name, EQ, (u,)) for u in sj.domain]
        if len(sj.domain) > 2 and spec.settings.not_literals:
            literals += [Literal(sj.name, NE, (u,)) for u in sj.domain]
        for lit in literals:
            holding = sum(lit.holds(r.before[j]) for r in positives)
            share = holding / len(positives)
            # With few positives one exception already breaks any share below 1: a few
            # (`noise_positives`) may always lack it.
            if share < share_min and len(positives) - holding > noise:
                continue
            with_ = [ok for r, ok in tries if lit.holds(r.before[j])]
            without = [ok for r, ok in tries if not lit.holds(r.before[j])]
            rate_with = sum(with_) / len(with_) if with_ else 0.0
            rate_without = sum(without) / len(without) if without else 0.0
            if not contrast:
                kept, reason = True, "held by the positives (dropping rule)"
            elif rate_with * len(without) < spec.settings.expected_successes:
                kept, reason = False, f"untested: {len(without)} tries lacked it, too few to tell"
            elif rate_without == 0.0 or rate_with / rate_without >= ratio_min:
                kept, reason = True, "the change is much likelier with it"
            else:
                kept, reason = False, f"rate ratio {rate_with / max(rate_without, 1e-12):.2f} < {ratio_min}"
            candidates.append(Candidate(lit, share, rate_with, rate_without, len(without), kept, reason))
            if kept:
                pre.append(lit)
                break
    return pre, candidates


# Long on purpose: one contrast test (the loss of the movement's own conditions with a literal
# and without it), with the evidence it reports built where it is measured.
def _safety_literals(
    spec: Spec,
    k: int,
    tries: Sequence[tuple[Record, bool]],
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
    held = [r for r, _ in tries if all(lit.holds(r.before[j]) for lit, j in zip(watch, index))]

    def lost(r: Record) -> bool:
        return any(not lit.holds(r.after[j]) for lit, j in zip(watch, index))

    out: list[Literal] = []
    cands: list[Candidate] = []
    named = {lit.sensor for lit in pre}
    for j, sj in enumerate(spec.sensors):
        if j == k or sj.history or sj.name in excluded or sj.name in named or len(sj.domain) != 2:
            continue
        for u in sj.domain:
            with_ = [lost(r) for r in held if r.before[j] == u]
            without = [lost(r) for r in held if r.before[j] != u]
            if len(with_) < min_tries or len(without) < min_tries:
                continue
            loss_with = sum(with_) / len(with_)
            loss_without = sum(without) / len(without)
            if loss_without >= min_loss and loss_without >= ratio * max(loss_with, 1e-9):
                lit = Literal(sj.name, EQ, (u,))
                out.append(lit)
                cands.append(
                    Candidate(
                        lit,
                        len(with_) / len(held),
                        1.0 - loss_with,
                        1.0 - loss_without,
                        len(without),
                        True,
                        f"safety: without it the movement loses its conditions in {loss_without:.0%} "
                        f"of tries, with it in {loss_with:.0%}",
                    )
                )
                break
    return out, cands


def _generalize_group(
    spec: Spec,
    k: int,
    v: Value,
    records: Sequence[Record],
    explained: Sequence[bool],
    excluded: set[str],
    designer: dict[str, tuple[str | None, list[Literal]]],
) -> GroupReport | None:
    """What the records say about the change to sensor k = v: the operator that makes it (or
    why there is none), with the evidence for each condition."""
    sensors = spec.sensors
    name = group_name(sensors[k].name, v)
    positives = [r for r, ex in zip(records, explained) if not ex and r.before[k] != v and r.after[k] == v]
    if not positives:
        return None
    counts = Counter(r.action for r in positives)
    actions = tuple(
        sorted(
            (a for a, c in counts.items() if c >= max(2, spec.settings.min_action_share * len(positives))),
            key=lambda a: (-counts[a], a),
        )
    ) or tuple(sorted(counts, key=lambda a: (-counts[a], a)))
    tries = [
        (r, not ex and r.after[k] == v)
        for r, ex in zip(records, explained)
        if r.before[k] != v and r.action in actions
    ]
    notes: list[str] = []
    if spec.settings.generalizer != "contrast":
        pre, candidates = _preconditions(spec, k, positives, tries, excluded, False)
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
    for r, ok in tries:
        outcome.setdefault((r.before, r.action), set()).add(ok)
    contradictions = sum(1 for seen in outcome.values() if len(seen) > 1)

    operator, warning = _group_operator(
        spec, k, v, positives, tries, pre, post, actions, contradictions, notes, designer
    )
    return GroupReport(
        name,
        len(positives),
        len(tries),
        tuple((a, counts[a]) for a in sorted(counts, key=lambda a: (-counts[a], a))),
        tuple(candidates),
        operator,
        warning,
    )


def _conditions_per_action(
    spec: Spec,
    k: int,
    name: str,
    positives: Sequence[Record],
    tries: Sequence[tuple[Record, bool]],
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
    for action in actions:
        pos_a = [r for r in positives if r.action == action]
        tries_a = [(r, ok) for r, ok in tries if r.action == action]
        pre_a, cand_a = _preconditions(spec, k, pos_a, tries_a, excluded, True)
        if spec.settings.safety_conditions:
            safe, cand_s = _safety_literals(spec, k, tries_a, pre_a, excluded)
            pre_a, cand_a = pre_a + safe, cand_a + cand_s
        held = [ok for r, ok in tries_a if Pattern(tuple(pre_a)).holds(spec.sensor_names, r.before)]
        rate = sum(held) / len(held) if held else 0.0
        notes.append(f"{action}: {len(pos_a)} positives, rate {rate:.2f} under {Pattern(tuple(pre_a))}")
        key = rate
        if supported and len(pos_a) < spec.settings.min_support:
            key = rate - 2.0  # below every supported action
        if designer.get(name, (None, []))[0] == action:
            key = 2.0  # the designer named this movement: above every other
        if best is None or (key, len(pos_a)) > (best[0], best[1]):
            best = (key, len(pos_a), action, pre_a, cand_a)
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


def _consequences(spec: Spec, k: int, v: Value, positives: Sequence[Record]) -> list[Literal]:
    """The post of the change to sensor k = v: each other sensor unchanged, always one value,
    or anything, as the positives agree."""
    sensors = spec.sensors
    post: list[Literal] = [Literal(sensors[k].name, EQ, (v,))]
    for j, sj in enumerate(sensors):
        if j == k or sj.history:
            continue
        same = sum(r.after[j] == r.before[j] for r in positives) / len(positives)
        top, top_count = Counter(r.after[j] for r in positives).most_common(1)[0]
        if same >= spec.settings.consequence_share:
            post.append(Literal(sj.name, UNCHANGED))
        elif top_count / len(positives) >= spec.settings.consequence_share:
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
    positives: Sequence[Record],
    tries: Sequence[tuple[Record, bool]],
    pre: Sequence[Literal],
    actions: tuple[str, ...],
) -> bool:
    """Whether a change with fewer than `min_support` positives is still no coincidence: its
    chosen action made it under its conditions so reliably that even the low end of the rate's
    95% interval reaches `evidence_rate` (5 of 5 tries: yes; 3 in 300 tries: no; 2 of 2: no)."""
    condition = Pattern(tuple(pre))
    names = spec.sensor_names
    held = [ok for r, ok in tries if r.action == actions[0] and condition.holds(names, r.before)]
    made = sum(1 for r in positives if r.action == actions[0] and condition.holds(names, r.before))
    return wilson_lower(min(made, len(held)), len(held)) >= spec.settings.evidence_rate


def _group_operator(
    spec: Spec,
    k: int,
    v: Value,
    positives: Sequence[Record],
    tries: Sequence[tuple[Record, bool]],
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
    warning = ""
    operator: Operator | None = None
    given_action, given_pre = designer.get(name, (None, []))
    if given_action is not None:
        # The designer vouches for the movement, so a few positives suffice to add what
        # else it needs (the evidence test stays as strict as ever).
        min_support = min(min_support, spec.settings.designer_min_support)
    if len(positives) < min_support and given_action is not None:
        # Too little data to learn conditions, but the designer said which movement makes
        # this change and when: use exactly that until the data catch up.
        warning = (
            f"only {len(positives)} positives (min_support {min_support}); designer-given conditions only"
        )
        operator = Operator(
            name=name,
            effect=Literal(sensors[k].name, EQ, (v,)),
            pre=Pattern(tuple(sorted(given_pre, key=lambda lit: order[lit.sensor]))),
            post=Pattern(tuple(post)),
            actions=(given_action,),
            source="learned",
            support=len(positives),
            tries=len(tries),
            contradictions=contradictions,
            notes=("designer-given: " + warning,),
        )
    elif len(positives) < min_support and not _reliable(spec, positives, tries, pre, actions):
        warning = f"only {len(positives)} positives (min_support {min_support}); not used"
    else:
        operator = Operator(
            name=name,
            effect=Literal(sensors[k].name, EQ, (v,)),
            pre=Pattern(tuple(pre)),
            post=Pattern(tuple(post)),
            actions=actions,
            source="learned",
            support=len(positives),
            tries=len(tries),
            contradictions=contradictions,
            notes=tuple(notes),
        )
    return operator, warning
