"""Meaning of `.rfx` specs: parsed declarations in, a checked Spec (or a SpecError saying what is right) out."""

from __future__ import annotations

import difflib
import hashlib
import keyword
import re
import unicodedata
from dataclasses import dataclass
from typing import NamedTuple, Sequence

from reflexc.errors import Position, SpecError
from reflexc.ir import ANY, EQ, IN, NE, UNCHANGED, Literal, Pattern, Quantization, Value
from reflexc.spec.model import (
    BOOL,
    CONTINUOUS,
    DISCRETE,
    HIGH,
    LIMITS,
    LOW,
    PARAMETERS,
    Action,
    Event,
    Given,
    KnownTransition,
    Parameters,
    ParamValue,
    Sensor,
    SimulatorBinding,
    Spec,
)

_PYTHON_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
# Longer integers are no sensor value or count, and int() refuses very long digit strings.
_INT = re.compile(r"-?[0-9]{1,18}\Z")
_ESCAPES = {'"': '"', "\\": "\\", "n": "\n", "t": "\t"}
# Names become file names (trees/<layer>.dot, with the layer's sensor and value) and Python
# names; this keeps every file name reflexc derives from them far below the usual 255 bytes.
MAX_NAME = 64


# ---- what the parser hands over: declarations with positions, no lark types -------------


class Word(NamedTuple):
    """A token's text and where it starts."""

    text: str
    pos: Position


@dataclass(frozen=True)
class RawLiteral:
    sensor: Word
    op: str
    values: tuple[Word, ...]


@dataclass(frozen=True)
class RawPattern:
    literals: tuple[RawLiteral, ...]
    pos: Position


@dataclass(frozen=True)
class RawQuant:
    kind: Word  # "sign" or "bins", at the quantization's first token
    deadband: Word | None = None
    bins: tuple[tuple[Word, Word | None], ...] = ()  # (label, threshold)


@dataclass(frozen=True)
class RawSensor:
    pos: Position
    goal: bool
    index: Word | None
    name: Word
    kind: Word  # "bool", "range", "enum" or "continuous", at the kind keyword
    bounds: tuple[Word, Word] | None
    items: tuple[tuple[Word, Word], ...]  # enum (value, name)
    unit: Word | None
    quant: RawQuant | None
    flags: tuple[Word, ...]
    description: Word | None


@dataclass(frozen=True)
class RawPart:
    which: Word  # "pre" or "post"
    pattern: RawPattern


@dataclass(frozen=True)
class RawAction:
    pos: Position
    event: bool
    name: Word
    description: Word | None
    body: tuple[RawPart, ...] | None  # None: no `{ ... }`
    body_pos: Position | None


@dataclass(frozen=True)
class RawRobot:
    pos: Position
    name: Word
    description: Word | None


@dataclass(frozen=True)
class RawGoal:
    pos: Position
    pattern: RawPattern


@dataclass(frozen=True)
class RawGiven:
    pos: Position
    kind: str  # "selector", "invariant" or "achieves"
    selector: Word | None = None
    targets: tuple[Word, ...] = ()
    effect: RawLiteral | None = None
    condition: RawPattern | None = None
    action: Word | None = None


@dataclass(frozen=True)
class RawSetting:
    key: Word
    value: Word  # NUMBER, STRING, "true" or "false" text


@dataclass(frozen=True)
class RawSettings:
    pos: Position
    name: Word | None  # the simulator's name; None for `learning`
    settings: tuple[RawSetting, ...]


Declaration = RawRobot | RawSensor | RawAction | RawGoal | RawGiven | RawSettings


# ---- the checker --------------------------------------------------------------------------


def build_spec(declarations: Sequence[Declaration], text: str, filename: str, end: Position) -> Spec:
    """Check parsed declarations and build the Spec; the first problem found is raised."""
    return _Builder(text, filename, end).build(declarations)


def unescape(word: Word, lines: Sequence[str]) -> str:
    """A STRING token's value; an unknown escape is an error at the backslash."""
    out = []
    body = word.text[1:-1]
    i = 0
    while i < len(body):
        ch = body[i]
        if unicodedata.category(ch) == "Cc":
            pos = Position(word.pos.file, word.pos.line, word.pos.column + 1 + i)
            raise _error(
                f"control character {ch!r} in a string; write a newline as \\n and a tab as \\t, "
                "and leave other control characters out",
                pos,
                lines,
            )
        if ch == "\\":
            nxt = body[i + 1]
            if nxt not in _ESCAPES:
                pos = Position(word.pos.file, word.pos.line, word.pos.column + 1 + i)
                raise _error(
                    f"unknown escape '\\{nxt}' in a string; the escapes are \\\", \\\\, \\n and \\t",
                    pos,
                    lines,
                )
            out.append(_ESCAPES[nxt])
            i += 2
        else:
            out.append(ch)
            i += 1
    return "".join(out)


def _error(message: str, pos: Position, lines: Sequence[str]) -> SpecError:
    source = lines[pos.line - 1] if 0 < pos.line <= len(lines) else None
    return SpecError(message, pos, source)


def _suggest(name: str, known: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _is_int(text: str) -> bool:
    return bool(_INT.match(text))


def _show(values: Sequence[Value]) -> str:
    return ", ".join(str(v) for v in values)


class _Builder:
    def __init__(self, text: str, filename: str, end: Position):
        self.text = text
        self.filename = filename
        self.lines = text.split("\n")  # lark counts lines by \n alone
        self.end = end
        self.sensors: dict[str, Sensor] = {}
        self.names: dict[str, tuple[str, Position]] = {}  # sensors, actions and events share names

    def fail(self, message: str, pos: Position) -> SpecError:
        return _error(message, pos, self.lines)

    def string(self, word: Word | None) -> str:
        return "" if word is None else unescape(word, self.lines)

    # ---- the whole spec ----------------------------------------------------------------

    # Long on purpose: the spec is assembled in the order of the grammar, each declaration
    # checked with its position before the next one may refer to it.
    def build(self, declarations: Sequence[Declaration]) -> Spec:
        robots = [d for d in declarations if isinstance(d, RawRobot)]
        goals = [d for d in declarations if isinstance(d, RawGoal)]
        if not robots:
            raise self.fail('the spec has no robot line; start it with `robot NAME "description"`', self.end)
        if len(robots) > 1:
            first = robots[0].pos
            raise self.fail(
                f"a second robot declaration; a spec describes one robot (the first is at line {first.line})",
                robots[1].pos,
            )
        robot = robots[0]
        self.check_name(robot.name, "robot")

        for d in declarations:
            if isinstance(d, RawSensor):
                self.sensors[d.name.text] = self.sensor(d)
        if not self.sensors:
            raise self.fail("the spec declares no sensor; add e.g. `sensor door_open: bool`", self.end)

        actions: list[Action] = []
        events: list[Event] = []
        for d in declarations:
            if isinstance(d, RawAction):
                if d.event:
                    events.append(self.event(d))
                else:
                    actions.append(self.action(d))
        if not actions:
            raise self.fail("the spec declares no action; add e.g. `action heat_on` (low-level)", self.end)
        self.actions = {a.name: a for a in actions}

        if not goals:
            raise self.fail("the spec has no goal; add `goal { sensor = value, ... }`", self.end)
        if len(goals) > 1:
            raise self.fail(
                f"a second goal; a spec has exactly one (the first is at line {goals[0].pos.line}); "
                "put every goal literal into one `goal { ... }`",
                goals[1].pos,
            )
        goal = self.pattern(goals[0].pattern, "goal")
        if not goal.literals:
            raise self.fail(
                "the goal is empty; name at least one sensor value, e.g. `goal { at_goal = 0 }`", goals[0].pos
            )

        givens = tuple(self.given(d) for d in declarations if isinstance(d, RawGiven))

        learning = [d for d in declarations if isinstance(d, RawSettings) and d.name is None]
        if len(learning) > 1:
            raise self.fail(
                f"a second learning block (the first is at line {learning[0].pos.line}); merge them into one",
                learning[1].pos,
            )
        parameters = self.parameters(learning[0]) if learning else Parameters()

        simulators = [d for d in declarations if isinstance(d, RawSettings) and d.name is not None]
        if len(simulators) > 1:
            raise self.fail(
                f"a second simulator block (the first is at line {simulators[0].pos.line}); "
                "a spec binds at most one simulator",
                simulators[1].pos,
            )
        simulator = self.simulator(simulators[0]) if simulators else None

        spec = Spec(
            name=robot.name.text,
            description=self.string(robot.description),
            sensors=tuple(self.sensors.values()),
            actions=tuple(actions),
            events=tuple(events),
            goal=goal,
            givens=givens,
            parameters=parameters,
            simulator=simulator,
            source_path=self.filename,
            source_sha256=hashlib.sha256(self.text.encode("utf-8", "surrogatepass")).hexdigest(),
        )
        self.check_goal_reachable(spec, goals[0].pattern)
        return spec

    # ---- names ---------------------------------------------------------------------------

    def check_name(self, word: Word, what: str) -> None:
        name = word.text
        self.short(word, f"{what} name")
        if not _PYTHON_NAME.match(name):
            raise self.fail(
                f"{what} name '{name}' is not safe to emit as a Python name; "
                "use ASCII letters, digits and underscores, not starting with a digit",
                word.pos,
            )
        if keyword.iskeyword(name):
            raise self.fail(
                f"{what} name '{name}' is a Python keyword and cannot be emitted as a name; "
                f"pick another, e.g. '{name}_'",
                word.pos,
            )
        if name.startswith("__") and name.endswith("__"):
            raise self.fail(
                f"{what} name '{name}' is a Python dunder name, reserved for Python itself; "
                f"pick another, e.g. '{name.strip('_')}'",
                word.pos,
            )

    def short(self, word: Word, what: str) -> None:
        if len(word.text) > MAX_NAME:
            raise self.fail(
                f"{what} '{word.text[:20]}...' has {len(word.text)} characters; names may have at most "
                f"{MAX_NAME} (they become file and Python names)",
                word.pos,
            )

    def declare(self, word: Word, what: str) -> None:
        self.check_name(word, what)
        if word.text in self.names:
            other, pos = self.names[word.text]
            raise self.fail(
                f"'{word.text}' is already the name of the {other} declared at line {pos.line}; "
                "sensors, actions and events each need a name of their own",
                word.pos,
            )
        self.names[word.text] = (what, word.pos)

    # ---- sensors -------------------------------------------------------------------------

    # Long on purpose: one positioned check per clause of a sensor declaration, in the order the
    # grammar gives the clauses, so each error names the clause the designer wrote.
    def sensor(self, d: RawSensor) -> Sensor:
        self.declare(d.name, "sensor")
        index = None
        if d.index is not None:
            index = self.integer(Word(d.index.text[1:], d.index.pos), "a sensor index")
            for other in self.sensors.values():
                if other.index == index:
                    line = other.position.line if other.position else 0
                    raise self.fail(
                        f"index #{index} is already the index of sensor '{other.name}' (line {line}); "
                        "each sensor needs its own index",
                        d.index.pos,
                    )
        value_names: dict[int, str] = {}
        quantization = None
        domain: tuple[Value, ...]
        kind = d.kind.text
        if kind != "continuous" and d.quant is not None:
            shown = "bool" if kind == "bool" else "discrete"
            raise self.fail(
                f"a {d.quant.kind.text} quantization cannot apply to a {shown} sensor, whose values are "
                "already symbols; only a continuous sensor is quantized "
                f"(`continuous sign deadband X` or `continuous bins {{ ... }}`)",
                d.quant.kind.pos,
            )
        if kind == "bool":
            domain = (0, 1)
            model_kind = BOOL
        elif kind == "range":
            assert d.bounds is not None
            lo, hi = (self.integer(w, "a discrete range bound") for w in d.bounds)
            if lo > hi:
                raise self.fail(
                    f"the range {lo}..{hi} is empty; write the lower bound first, e.g. {hi}..{lo}",
                    d.bounds[0].pos,
                )
            if hi - lo >= 10_000:
                raise self.fail(
                    f"the range {lo}..{hi} has {hi - lo + 1} values; a discrete sensor may have at most 10000 "
                    "(quantize a wide reading as a continuous sensor with bins)",
                    d.bounds[0].pos,
                )
            domain = tuple(range(lo, hi + 1))
            model_kind = DISCRETE
        elif kind == "enum":
            seen: dict[str, Position] = {}
            for value_word, name_word in d.items:
                value = self.integer(value_word, "a discrete value")
                self.short(name_word, "value name")
                if value in value_names:
                    raise self.fail(
                        f"value {value} is listed twice in {d.name.text}'s values; give each value once",
                        value_word.pos,
                    )
                if name_word.text in seen:
                    raise self.fail(
                        f"the value name '{name_word.text}' is used twice in {d.name.text}'s values "
                        f"(first at line {seen[name_word.text].line}); give each value its own name",
                        name_word.pos,
                    )
                seen[name_word.text] = name_word.pos
                value_names[value] = name_word.text
            domain = tuple(value_names)
            model_kind = DISCRETE
        else:
            if d.quant is None:
                raise self.fail(
                    f"continuous sensor '{d.name.text}' needs a quantization; add `sign deadband X` "
                    "or `bins { LOW below X, HIGH }` after `continuous`",
                    d.kind.pos,
                )
            quantization = self.quantization(d.quant)
            domain = quantization.classes
            model_kind = CONTINUOUS
        history = False
        for flag in d.flags:
            if history:
                raise self.fail(
                    f"the flag 'history' is given twice for {d.name.text}; give it once", flag.pos
                )
            history = True
        if history and d.goal:
            raise self.fail(
                f"sensor '{d.name.text}' is both a goal sensor and a history sensor; a history sensor "
                "records the last movement and is never a subgoal, so drop `goal` or `history`",
                d.pos,
            )
        return Sensor(
            name=d.name.text,
            kind=model_kind,
            domain=domain,
            index=index,
            quantization=quantization,
            unit=self.string(d.unit),
            goal=d.goal,
            history=history,
            description=self.string(d.description),
            value_names=value_names,
            position=d.name.pos,
        )

    def integer(self, word: Word, what: str) -> int:
        if not _is_int(word.text):
            raise self.fail(f"{what} must be a whole number of at most 18 digits, not {word.text}", word.pos)
        return int(word.text)

    def number(self, word: Word, what: str) -> float:
        value = float(word.text)
        if value != value or value in (float("inf"), float("-inf")):
            raise self.fail(f"{what} must be a finite number, not {word.text}", word.pos)
        return value

    def quantization(self, q: RawQuant) -> Quantization:
        if q.kind.text == "sign":
            assert q.deadband is not None
            deadband = self.number(q.deadband, "a dead band")
            if deadband < 0:
                raise self.fail(
                    f"a dead band cannot be negative ({q.deadband.text}); it is the half-width of the band "
                    "read as 0, e.g. `deadband 0.1`",
                    q.deadband.pos,
                )
            return Quantization(kind="sign", deadband=deadband)
        labels: list[str] = []
        thresholds: list[float] = []
        for i, (label, below) in enumerate(q.bins):
            last = i == len(q.bins) - 1
            self.short(label, "bin label")
            if label.text not in ("0", "+", "-") and not label.text[0].isalpha() and label.text[0] != "_":
                raise self.fail(
                    f"bin label '{label.text}' is not allowed; a label is 0, +, - or a name (e.g. `near`)",
                    label.pos,
                )
            if label.text in labels:
                raise self.fail(
                    f"bin label '{label.text}' is used twice; each bin needs its own label", label.pos
                )
            labels.append(label.text)
            if last and below is not None:
                raise self.fail(
                    f"the last bin '{label.text}' takes every reading above the last threshold, so it has no "
                    f"`below`; add a final bin, e.g. `..., {label.text} below {below.text}, far`",
                    below.pos,
                )
            if not last and below is None:
                raise self.fail(
                    f"bin '{label.text}' needs `below X`; only the last bin is open-ended",
                    label.pos,
                )
            if below is not None:
                threshold = self.number(below, "a bin threshold")
                if thresholds and threshold <= thresholds[-1]:
                    raise self.fail(
                        f"bin thresholds must increase: {below.text} is not above {thresholds[-1]:g}",
                        below.pos,
                    )
                thresholds.append(threshold)
        if len(labels) < 2:
            raise self.fail(
                "bins need at least two bins, e.g. `bins { 0 below 0.15, + }`; one bin says nothing",
                q.kind.pos,
            )
        return Quantization(kind="bins", thresholds=tuple(thresholds), labels=tuple(labels))

    # ---- patterns ------------------------------------------------------------------------

    def domain_text(self, sensor: Sensor) -> str:
        if sensor.value_names:
            return ", ".join(f"{v} ({n})" for v, n in sensor.value_names.items())
        if sensor.kind == DISCRETE and len(sensor.domain) > 2:
            return f"{sensor.domain[0]}..{sensor.domain[-1]}"
        return _show(sensor.domain)

    def value(self, sensor: Sensor, word: Word) -> Value:
        text = word.text
        if sensor.kind == CONTINUOUS:
            if text in sensor.domain:
                return text
            raise self.fail(
                f"'{text}' is not a class of continuous sensor {sensor.name}; its classes are "
                f"{self.domain_text(sensor)}",
                word.pos,
            )
        if _is_int(text) and int(text) in sensor.domain:
            return int(text)
        for value, name in sensor.value_names.items():
            if name == text:
                return value
        raise self.fail(
            f"{text} is outside the domain of sensor {sensor.name}; its values are {self.domain_text(sensor)}",
            word.pos,
        )

    def literal(self, raw: RawLiteral, where: str) -> Literal:
        name = raw.sensor.text
        if name not in self.sensors:
            raise self.fail(
                f"unknown sensor '{name}' in the {where}{_suggest(name, list(self.sensors))}; "
                "declare it with `sensor ...` or use a declared sensor",
                raw.sensor.pos,
            )
        sensor = self.sensors[name]
        if raw.op == UNCHANGED and where != "post pattern":
            raise self.fail(
                f"`{name} = **` (unchanged) only makes sense in a post pattern; in the {where} use "
                f"`{name} = *` (any value) or leave {name} out",
                raw.sensor.pos,
            )
        values = tuple(self.value(sensor, w) for w in raw.values)
        if raw.op == IN:
            seen: set[Value] = set()
            for i, value in enumerate(values):
                if value in seen:
                    raise self.fail(
                        f"value {value} is listed twice in `{name} in {{...}}`", raw.values[i].pos
                    )
                seen.add(value)
        return Literal(name, raw.op, values)

    def pattern(self, raw: RawPattern, where: str) -> Pattern:
        literals = []
        first: dict[str, Position] = {}
        where_text = where if where == "goal" else f"{where} pattern"
        for lit in raw.literals:
            name = lit.sensor.text
            if name in first:
                raise self.fail(
                    f"sensor {name} is named twice in this {where_text} (first at line {first[name].line}, "
                    f"column {first[name].column}); name it once, e.g. `{name} in {{v1, v2}}`",
                    lit.sensor.pos,
                )
            first[name] = lit.sensor.pos
            literals.append(self.literal(lit, where_text))
        return Pattern(tuple(literals))

    def effect(self, raw: RawLiteral, what: str) -> Literal:
        lit = self.literal(raw, f"{what} effect")
        if lit.op == ANY:
            raise self.fail(
                f"the effect of a {what} must name values (`s = v`, `s != v` or `s in {{...}}`), not `*`",
                raw.sensor.pos,
            )
        return lit

    # ---- actions and events --------------------------------------------------------------

    def transition(self, d: RawAction, what: str) -> KnownTransition:
        assert d.body is not None and d.body_pos is not None
        parts: dict[str, RawPart] = {}
        for part in d.body:
            if part.which.text in parts:
                raise self.fail(
                    f"{what} {d.name.text} has a second `{part.which.text}` block; give one pre and one post",
                    part.which.pos,
                )
            parts[part.which.text] = part
        for which in ("pre", "post"):
            if which not in parts:
                raise self.fail(
                    f"{what} {d.name.text} has no `{which} {{ ... }}` block; a known transition needs "
                    "both `pre { ... }` and `post { ... }`",
                    d.body_pos,
                )
        pre = self.pattern(parts["pre"].pattern, "pre")
        post = self.pattern(parts["post"].pattern, "post")
        return KnownTransition(pre, post, parts["pre"].which.pos)

    def action(self, d: RawAction) -> Action:
        self.declare(d.name, "action")
        if d.body is None:
            return Action(d.name.text, LOW, self.string(d.description), None, d.name.pos)
        transition = self.transition(d, "high-level action")
        return Action(d.name.text, HIGH, self.string(d.description), transition, d.name.pos)

    def event(self, d: RawAction) -> Event:
        self.declare(d.name, "event")
        if d.body is None:
            raise self.fail(
                f"event {d.name.text} has no known transition; add `{{ pre {{ ... }} post {{ ... }} }}`",
                d.name.pos,
            )
        transition = self.transition(d, "event")
        return Event(d.name.text, transition, self.string(d.description), d.name.pos)

    # ---- givens --------------------------------------------------------------------------

    def given(self, d: RawGiven) -> Given:
        if d.kind == "selector":
            assert d.selector is not None
            selector = self.known_sensor(d.selector, "selector")
            targets: list[str] = []
            for word in d.targets:
                target = self.known_sensor(word, "selected sensor")
                if target == selector:
                    raise self.fail(
                        f"{selector} cannot select itself; list the sensors whose meaning it picks",
                        word.pos,
                    )
                if target in targets:
                    raise self.fail(f"{target} is listed twice; list each selected sensor once", word.pos)
                targets.append(target)
            return Given("selector", selector=selector, targets=tuple(targets), position=d.pos)
        assert d.effect is not None and d.condition is not None
        if d.kind == "invariant":
            effect = self.effect(d.effect, "invariant")
            condition = self.pattern(d.condition, "when")
            return Given("invariant", condition=condition, effect=effect, position=d.pos)
        assert d.action is not None
        name = d.action.text
        if name not in self.actions:
            raise self.fail(
                f"unknown action '{name}' in `given {name} achieves ...`"
                f"{_suggest(name, list(self.actions))}; name a declared low-level action",
                d.action.pos,
            )
        if self.actions[name].level != LOW:
            raise self.fail(
                f"{name} is a high-level action, whose effects its known transition already gives; "
                "`given ... achieves` is for low-level actions",
                d.action.pos,
            )
        effect = self.effect(d.effect, "achieves")
        condition = self.pattern(d.condition, "only when")
        return Given("achieves", condition=condition, effect=effect, action=name, position=d.pos)

    def known_sensor(self, word: Word, what: str) -> str:
        if word.text not in self.sensors:
            raise self.fail(
                f"unknown sensor '{word.text}' as {what}{_suggest(word.text, list(self.sensors))}; "
                "name a declared sensor",
                word.pos,
            )
        return word.text

    # ---- settings ------------------------------------------------------------------------

    def setting_value(self, word: Word) -> ParamValue:
        text = word.text
        if text == "true":
            return True
        if text == "false":
            return False
        if text.startswith('"'):
            return unescape(word, self.lines)
        if _is_int(text):
            return int(text)
        return self.number(word, "a setting")

    def unique_settings(self, block: RawSettings, what: str) -> dict[str, tuple[ParamValue, RawSetting]]:
        out: dict[str, tuple[ParamValue, RawSetting]] = {}
        for s in block.settings:
            if s.key.text in out:
                first = out[s.key.text][1].key.pos
                raise self.fail(
                    f"{what} setting '{s.key.text}' is set twice (first at line {first.line}); set it once",
                    s.key.pos,
                )
            out[s.key.text] = (self.setting_value(s.value), s)
        return out

    def parameters(self, block: RawSettings) -> Parameters:
        values: dict[str, ParamValue] = {}
        for key, (value, s) in self.unique_settings(block, "learning").items():
            if key not in PARAMETERS:
                raise self.fail(
                    f"unknown learning parameter '{key}'{_suggest(key, list(PARAMETERS))}; "
                    f"the parameters are {', '.join(PARAMETERS)}",
                    s.key.pos,
                )
            default = PARAMETERS[key][0]
            values[key] = self.typed(key, default, value, s)
            self.within(key, values[key], s)
        return Parameters(values)

    def within(self, key: str, value: ParamValue, s: RawSetting) -> None:
        """A typed parameter value inside its LIMITS (and, for an action's name, a declared action)."""
        limits = LIMITS[key]
        if limits.action:
            if value and value not in self.actions:
                raise self.fail(
                    f"{key} names no action: '{value}'{_suggest(str(value), list(self.actions))}; "
                    'name a declared action, or "" for none',
                    s.value.pos,
                )
        elif not limits.allows(value):
            raise self.fail(
                f"learning parameter {key} must be {limits.text()}, not {s.value.text} "
                f"(default {_param_text(PARAMETERS[key][0])}): {PARAMETERS[key][1]}",
                s.value.pos,
            )

    def typed(self, key: str, default: ParamValue, value: ParamValue, s: RawSetting) -> ParamValue:
        if isinstance(default, bool):
            ok, want = isinstance(value, bool), "true or false"
        elif isinstance(default, int):
            ok, want = isinstance(value, int) and not isinstance(value, bool), "a whole number"
        elif isinstance(default, float):
            ok, want = isinstance(value, (int, float)) and not isinstance(value, bool), "a number"
            if ok:
                value = float(value)
        else:
            ok, want = isinstance(value, str), 'a string in double quotes, e.g. "x"'
        if not ok:
            shown = "true" if value is True else "false" if value is False else s.value.text
            raise self.fail(
                f"learning parameter {key} takes {want} (default {_param_text(default)}), not {shown}",
                s.value.pos,
            )
        return value

    def simulator(self, block: RawSettings) -> SimulatorBinding:
        assert block.name is not None
        given = self.unique_settings(block, "simulator")
        settings = {key: value for key, (value, _) in given.items()}
        positions = {key: s.key.pos for key, (_, s) in given.items()}
        name = block.name
        text = str(unescape(name, self.lines)) if name.text.startswith('"') else name.text
        return SimulatorBinding(text, settings, name.pos, positions)

    # ---- the goal must be reachable ------------------------------------------------------

    def check_goal_reachable(self, spec: Spec, raw: RawPattern) -> None:
        """With no low-level action nothing is learned, so only declared knowledge can make a goal value true.

        With a low-level action any sensor value might turn out to be learnable, so then no
        goal value is flagged (values outside a domain were already rejected).
        """
        if any(a.level == LOW for a in spec.actions):
            return
        produced: dict[str, set[Value]] = {s.name: set() for s in spec.sensors}
        posts = [a.transition.post for a in spec.actions if a.transition is not None]
        posts += [e.transition.post for e in spec.events]
        effects = [lit for p in posts for lit in p.literals]
        effects += [g.effect for g in spec.givens if g.effect is not None]
        for lit in effects:
            produced[lit.sensor] |= _satisfying(lit, spec.sensor(lit.sensor).domain)
        for lit, raw_lit in zip(spec.goal.literals, raw.literals):
            wanted = _satisfying(lit, spec.sensor(lit.sensor).domain)
            if lit.op != ANY and not wanted & produced[lit.sensor]:
                raise self.fail(
                    f"no transition can ever reach the goal's `{lit}`: no high-level action, event or given "
                    f"sets {lit.sensor} to that, and there is no low-level action to learn it from; add a known "
                    f"transition whose post sets it, or a low-level action",
                    raw_lit.sensor.pos,
                )


def _satisfying(lit: Literal, domain: tuple[Value, ...]) -> set[Value]:
    if lit.op == EQ:
        return {lit.values[0]}
    if lit.op == NE:
        return set(domain) - {lit.values[0]}
    if lit.op == IN:
        return set(lit.values)
    if lit.op == ANY:
        return set(domain)
    return set()


def _param_text(value: ParamValue) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    return str(value)
