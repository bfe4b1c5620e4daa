"""PDDL export: the learned, known and designer-given operators as a STRIPS domain, and problems on it.

docs/guides/pddl.md says what the export contains and what it leaves out. In short: one 0-ary
predicate per `sensor=value` literal; one action per operator (events excepted), expanded
into one action per allowed value wherever the operator's precondition is a disjunction,
since STRIPS preconditions are conjunctions of positive atoms.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from reflexc import __version__
from reflexc.errors import ReflexcError
from reflexc.ir import ANY, EQ, IN, NE, UNCHANGED, Literal, Operator, Pattern, State, Value
from reflexc.plan.network import Knowledge
from reflexc.spec.model import Spec

# An operator whose disjunctive preconditions would expand into more actions than this keeps
# only its own "from" values expanded; the other disjunctions are dropped (made optimistic)
# and the action's comment says so. 64 covers every `!=` on a sensor of up to 65 values.
MAX_VARIANTS = 64

# Which operators become actions; events are exogenous, a planner never chooses them.
EXPORTED_SOURCES = ("given", "known", "learned")


@dataclass(frozen=True)
class PddlAction:
    """One STRIPS action: the operator it comes from, its precondition atoms and its assignments.

    `pre` and `sets` hold (sensor, value) pairs; setting a sensor to a value adds that value's
    predicate and deletes the predicates of the sensor's other values.
    """

    name: str
    operator: Operator
    pre: tuple[tuple[str, Value], ...]
    sets: tuple[tuple[str, Value], ...]
    notes: tuple[str, ...] = ()


def _token(text: str) -> str:
    """Lower case, runs of anything but [a-z0-9] as one underscore: PDDL names are case-blind."""
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")


def _value_token(value: Value) -> str:
    text = str(value)
    # The sign classes and negative integers would otherwise all vanish into "_".
    if text == "+":
        return "plus"
    if text == "-":
        return "minus"
    if text.startswith("-"):
        text = "minus" + text[1:]
    elif text.startswith("+"):
        text = "plus" + text[1:]
    return _token(text) or "value"


def _unique(name: str, used: set[str]) -> str:
    if not name or not name[0].isalpha():
        name = "s_" + name
    candidate, n = name, 1
    while candidate in used:
        n += 1
        candidate = f"{name}_{n}"
    used.add(candidate)
    return candidate


def predicate_names(spec: Spec) -> dict[tuple[str, Value], str]:
    """(sensor, value) -> predicate name, e.g. ("target_angle", "+") -> "target_angle_plus".

    Deterministic: spec sensor order, then domain order; a name taken already (two labels that
    sanitize alike) gets a numeric suffix.
    """
    used: set[str] = set()
    names: dict[tuple[str, Value], str] = {}
    for s in spec.sensors:
        for v in s.domain:
            names[(s.name, v)] = _unique(f"{_token(s.name)}_{_value_token(v)}", used)
    return names


def _allowed(spec: Spec, lit: Literal) -> tuple[Value, ...] | None:
    """The values of the literal's sensor that satisfy it, in domain order; None: no constraint."""
    if lit.op in (ANY, UNCHANGED):
        return None
    domain = spec.sensor(lit.sensor).domain
    if lit.op == EQ:
        return tuple(v for v in domain if v == lit.values[0])
    if lit.op == NE:
        return tuple(v for v in domain if v != lit.values[0])
    if lit.op == IN:
        return tuple(v for v in domain if v in lit.values)
    raise ReflexcError(f"literal {lit}: operator {lit.op!r} is not one reflexc knows")


def _check_sensors(spec: Spec, op: Operator) -> None:
    known = set(spec.sensor_names)
    for lit in (op.effect, *op.pre.literals, *op.post.literals):
        if lit.sensor not in known:
            raise ReflexcError(
                f"operator {op.name}: sensor {lit.sensor!r} is not in spec {spec.name}; "
                "was the knowledge compiled from another spec?"
            )


# Long on purpose: one operator's way to STRIPS in the order a reader checks it (allowed values,
# the variants they expand to, what the operator sets, the names); each step feeds the next.
def _operator_actions(spec: Spec, op: Operator, used: set[str]) -> tuple[list[PddlAction], str | None]:
    """The STRIPS actions of one operator, or none and the reason why, for the domain's comment."""
    _check_sensors(spec, op)
    if op.effect.op != EQ:
        return [], f"effect {op.effect} is not one value"
    effect_sensor = op.effect.sensor
    effect_value = op.effect.values[0]
    # Per sensor, the values the precondition allows: the intersection of its literals.
    allowed: dict[str, tuple[Value, ...]] = {}
    for lit in op.pre.literals:
        values = _allowed(spec, lit)
        if values is None:
            continue
        before = allowed.get(lit.sensor, spec.sensor(lit.sensor).domain)
        allowed[lit.sensor] = tuple(v for v in before if v in values)
    # An operator makes its effect true from a state where it does not hold yet: that is
    # what its positives were (generalize.py), and it keeps the planner from no-op steps.
    before = allowed.get(effect_sensor, spec.sensor(effect_sensor).domain)
    allowed[effect_sensor] = tuple(v for v in before if v != effect_value)
    empty = [s for s, values in allowed.items() if not values]
    if empty:
        return [], f"its precondition on {empty[0]} holds for no value"
    notes: list[str] = []
    order = {name: i for i, name in enumerate(spec.sensor_names)}
    fixed: list[tuple[str, Value]] = []
    dims: list[tuple[str, tuple[Value, ...]]] = []
    for sensor in sorted(allowed, key=order.__getitem__):
        values = allowed[sensor]
        if len(values) == 1:
            fixed.append((sensor, values[0]))
        elif len(values) < len(spec.sensor(sensor).domain):
            dims.append((sensor, values))
        # else: every value allowed, no constraint at all
    total = 1
    for _, values in dims:
        total *= len(values)
    if total > MAX_VARIANTS:
        kept = [(s, vs) for s, vs in dims if s == effect_sensor]
        for s, vs in dims:
            if s != effect_sensor:
                notes.append(
                    f"dropped {s} in {{{', '.join(map(str, vs))}}}: expanding it would exceed "
                    f"{MAX_VARIANTS} actions"
                )
        dims = kept

    # What the operator sets: its effect, and every consequence its post pattern pins to one
    # value. `**` leaves a sensor alone, and so (optimistically) does `*`: STRIPS has no
    # "unknown", and deleting every value would leave no way to reach the sensor again.
    sets: list[tuple[str, Value]] = [(effect_sensor, effect_value)]
    for lit in op.post.literals:
        if lit.sensor == effect_sensor:
            continue
        values = _allowed(spec, lit)
        if values is not None and len(values) == 1:
            sets.append((lit.sensor, values[0]))
        elif values is not None:
            notes.append(f"consequence {lit} left unspecified (not one value)")
    sets.sort(key=lambda sv: order[sv[0]])

    # The high-level action goes into a known operator's name: two of them may set one literal.
    base = f"known_{_token(op.actions[0])}" if op.source == "known" and op.actions else op.source
    stem = f"{base}_{_token(effect_sensor)}_{_value_token(effect_value)}"
    actions = []
    for combo in itertools.product(*(values for _, values in dims)):
        picked = list(zip((s for s, _ in dims), combo))
        suffix = "".join(
            f"_from_{_value_token(v)}" if s == effect_sensor else f"_{_token(s)}_{_value_token(v)}"
            for s, v in picked
        )
        pre = sorted(fixed + picked, key=lambda sv: order[sv[0]])
        actions.append(PddlAction(_unique(stem + suffix, used), op, tuple(pre), tuple(sets), tuple(notes)))
    return actions, None


def pddl_actions(
    spec: Spec, operators: Sequence[Operator]
) -> tuple[list[PddlAction], list[tuple[Operator, str]]]:
    """The STRIPS actions of the operators, in their order, and the operators left out with why."""
    used: set[str] = set()
    actions: list[PddlAction] = []
    skipped: list[tuple[Operator, str]] = []
    for op in operators:
        if op.source not in EXPORTED_SOURCES:
            skipped.append((op, "an exogenous event: no controller chooses it"))
            continue
        made, why = _operator_actions(spec, op, used)
        actions.extend(made)
        if why is not None:
            skipped.append((op, why))
    return actions, skipped


def _comment(text: str) -> str:
    return "; " + " ".join(text.split())


def _banner(spec: Spec, what: str) -> list[str]:
    sha = f"sha256 {spec.source_sha256[:16]}..." if spec.source_sha256 else "no source hash"
    return [
        _comment(f"PDDL {what} generated by reflexc {__version__} from spec {spec.name} ({sha})."),
        _comment("Do not edit: re-export it from the compiled knowledge. See docs/guides/pddl.md."),
    ]


def domain_name(spec: Spec) -> str:
    return _unique(_token(spec.name) or "reflexc", set())


def _describe(op: Operator) -> str:
    how = f"by {', '.join(op.actions)}" if op.actions else "designer-given invariant"
    evidence = f"; {op.support} positives of {op.tries} tries" if op.source == "learned" else ""
    return f"{op.name} ({op.source}, {how}{evidence})"


def domain_pddl(spec: Spec, knowledge: Knowledge, operators: Sequence[Operator] | None = None) -> str:
    """The STRIPS domain of the knowledge's operators (or of `operators`, e.g. the chain's only)."""
    ops = list(knowledge.generalization.operators if operators is None else operators)
    names = predicate_names(spec)
    actions, skipped = pddl_actions(spec, ops)
    lines = _banner(spec, "domain")
    lines += [
        _comment("One predicate per sensor=value; exactly one value of each sensor holds in a state."),
        f"(define (domain {domain_name(spec)})",
        "  (:requirements :strips)",
        "  (:predicates",
    ]
    for s in spec.sensors:
        atoms = " ".join(f"({names[(s.name, v)]})" for v in s.domain)
        lines.append(f"    {atoms}  {_comment(s.name + (' (history)' if s.history else ''))}")
    lines.append("  )")
    for op, why in skipped:
        lines.append("  " + _comment(f"not exported: {op.name} ({op.source}): {why}"))
    current: Operator | None = None
    for action in actions:
        if action.operator is not current:
            current = action.operator
            lines.append("  " + _comment(_describe(current)))
            lines += ["  " + _comment(note) for note in action.notes]
        pre = " ".join(f"({names[sv]})" for sv in action.pre)
        effect = []
        for sensor, value in action.sets:
            effect.append(f"({names[(sensor, value)]})")
            effect += [f"(not ({names[(sensor, v)]}))" for v in spec.sensor(sensor).domain if v != value]
        lines += [
            f"  (:action {action.name}",
            "    :parameters ()",
            f"    :precondition (and {pre})",
            f"    :effect (and {' '.join(effect)}))",
        ]
    lines.append(")")
    return "\n".join(lines) + "\n"


def _state_values(spec: Spec, state: State | Mapping[str, Value]) -> list[tuple[str, Value]]:
    sensors = spec.sensors
    if isinstance(state, Mapping):
        unknown = sorted(k for k in state if k not in spec.sensor_names)
        if unknown:
            raise ReflexcError(
                f"initial state: unknown sensor {unknown[0]!r}; sensors: {', '.join(spec.sensor_names)}"
            )
        missing = [s.name for s in sensors if s.name not in state]
        if missing:
            raise ReflexcError(f"initial state: no value for sensor {missing[0]!r}; give every sensor one")
        pairs = [(s.name, state[s.name]) for s in sensors]
    else:
        if len(state) != len(sensors):
            raise ReflexcError(
                f"initial state: {len(state)} values for {len(sensors)} sensors ({', '.join(spec.sensor_names)})"
            )
        pairs = list(zip(spec.sensor_names, state))
    for s, (name, value) in zip(sensors, pairs):
        if value not in s.domain or isinstance(value, bool):
            raise ReflexcError(
                f"initial state: sensor {name!r} has no value {value!r}; "
                f"its values are {', '.join(map(str, s.domain))}"
            )
    return pairs


def _goal_atoms(spec: Spec, goal: Pattern, names: Mapping[tuple[str, Value], str]) -> list[str]:
    atoms = []
    for lit in goal.literals:
        values = _allowed(spec, lit)
        if values is None:
            continue
        if len(values) != 1:
            # A disjunctive goal is not STRIPS; compiling it away would add steps to every plan.
            raise ReflexcError(
                f"goal literal {lit} allows {len(values)} values; a STRIPS goal needs one value per sensor"
            )
        atoms.append(f"({names[(lit.sensor, values[0])]})")
    return atoms


def problem_pddl(spec: Spec, knowledge: Knowledge, initial_state: State | Mapping[str, Value]) -> str:
    """A problem on domain_pddl's domain: :init the quantized state, :goal the spec's goal."""
    del knowledge  # the domain's names depend on the spec alone; kept for a symmetric API
    names = predicate_names(spec)
    init = " ".join(f"({names[sv]})" for sv in _state_values(spec, initial_state))
    goal = " ".join(_goal_atoms(spec, spec.goal, names))
    lines = _banner(spec, "problem")
    lines += [
        f"(define (problem {domain_name(spec)}_problem)",
        f"  (:domain {domain_name(spec)})",
        f"  (:init {init})",
        f"  (:goal (and {goal})))",
    ]
    return "\n".join(lines) + "\n"
