"""The transition log (docs/reference/interfaces.md section 1): a streaming, validating reader and the line writer."""

from __future__ import annotations

import gzip
import json
import math
import os
import re
import zlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, NoReturn, cast

import orjson

from reflexc.errors import LogError, Position
from reflexc.ir import Record, SensorIR, State, Value, quantize_readings
from reflexc.spec.model import Spec

LOG_VERSION = 1


@dataclass(frozen=True)
class RawTransition:
    """One transition line as logged: raw readings before and after an action."""

    episode: int
    step: int
    before: Mapping[str, float]
    action: str
    after: Mapping[str, float]
    ticks: int | None = None
    solved: bool = False
    line: int = 0


@dataclass
class ReadStats:
    """What reading a log kept and skipped, and why."""

    lines: int = 0
    transitions: int = 0
    skipped: list[str] = field(default_factory=list)


def _open_bytes(path: Path) -> IO[bytes]:
    if path.suffix == ".gz":
        return cast(IO[bytes], gzip.open(path, "rb"))
    return open(path, "rb")


# Episode and step numbers are counts from 0; anything past 2**63 is no count a robot made.
_COUNT_LIMIT = 2**63
_JSON_SPACE = " \t\r\n"  # what JSON counts as whitespace; a line of only these is blank
# JSON numbers this long are no reading; int() of a longer digit string is refused anyway.
_MAX_DIGITS = 400
# A line without a run of this many digits holds no integer _bounded_int would change: it is
# decoded without the parse_int hook (the same objects, without a call per integer).
_LONG_DIGITS = re.compile(f"[0-9]{{{_MAX_DIGITS}}}")


def _no_constant(name: str) -> NoReturn:
    raise ValueError(f"{name} is not a JSON number; a reading must be finite")


# json.loads builds a decoder per call; a line (past the tests json.loads makes on its text: a
# byte order mark is refused) is decoded by this one.
_DECODER = json.JSONDecoder(parse_constant=_no_constant)


class _LongInteger:
    """A JSON integer too long for any reading or count (int() refuses past 4300 digits); an
    unknown key may hold one, a reading or count may not."""

    def __init__(self, digits: int):
        self.digits = digits

    def __repr__(self) -> str:
        return f"an integer of {self.digits} digits"


def _bounded_int(text: str) -> int | _LongInteger:
    if len(text) > _MAX_DIGITS:
        return _LongInteger(len(text.lstrip("-")))
    return int(text)


def _decode(raw: bytes, where: Position) -> str:
    """One line's bytes as text; invalid UTF-8 is an error at its own line and column."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        column = len(raw[: exc.start].decode("utf-8", "replace")) + 1
        raise LogError(
            f"not valid UTF-8 (byte 0x{raw[exc.start]:02x}); a log is UTF-8 text",
            Position(where.file, where.line, column),
        ) from None


def _count(obj: Mapping[str, Any], key: str, where: Position) -> int:
    value = obj[key]
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < _COUNT_LIMIT:
        raise LogError(f"'{key}' must be an integer from 0 to 2**63 - 1, not {_shown(value)}", where)
    return value


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_readings(
    where: Position, key: str, value: Any, sensors: Sequence[SensorIR], quantizer: Quantizer | None = None
) -> tuple[Mapping[str, float], State]:
    """The readings, checked against the sensors, and their quantized state; errors name the line."""
    if quantizer is not None:
        state = quantizer.fast(value, finite=True)
        if state is not None:  # exactly the sensors, each reading of its kind: nothing to word
            return value, state
    if not isinstance(value, dict):
        raise LogError(f"'{key}' must be an object mapping sensor names to numbers", where)
    names = {s.name for s in sensors}
    for name in value:
        if name not in names:
            raise LogError(
                f"'{key}' names sensor {_shown(name)}, which the spec does not declare "
                f"(declared: {', '.join(sorted(names))})",
                where,
            )
    out: list[Value] = []
    for s in sensors:
        if s.name not in value:
            raise LogError(f"'{key}' lacks sensor {s.name!r}, which the spec declares", where)
        raw = value[s.name]
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise LogError(f"'{key}': sensor {s.name!r} reading {_shown(raw)} is not a number", where)
        try:
            finite = math.isfinite(raw)
        except OverflowError:  # an int beyond any float
            finite = False
        if not finite:
            raise LogError(
                f"'{key}': sensor {s.name!r} reading {_shown(raw)} is not a finite number a float can hold",
                where,
            )
        try:
            out.append(s.quantize(raw))
        except ValueError as exc:
            raise LogError(f"'{key}': {exc}", where) from None
    return value, tuple(out)


def read_log(
    path: str | os.PathLike[str], spec: Spec, skip_bad_lines: bool = False, stats: ReadStats | None = None
) -> Iterator[RawTransition]:
    """Yield the transitions of a log, validated against the spec; errors name file and line.

    With skip_bad_lines, a bad line is counted in `stats.skipped` (with its reason) instead.
    """
    for transition, _ in _read(path, spec, skip_bad_lines, stats, True, {}):
        assert transition is not None
        yield transition


def _read(
    path: str | os.PathLike[str],
    spec: Spec,
    skip_bad_lines: bool,
    stats: ReadStats | None,
    keep_raw: bool,
    states: dict[State, State],
) -> Iterator[tuple[RawTransition | None, Record]]:
    """read_log's transitions (with `keep_raw`; else None), each with its record: read, checked and
    quantized in one pass. Equal states are one tuple, kept in `states` (a log of many
    movements visits few states: the records take less memory, and are compared faster)."""
    p = Path(path)
    stats = stats if stats is not None else ReadStats()
    sensors = spec.sensors_ir()
    quantizer = Quantizer(sensors)
    actions = set(spec.action_names)
    try:
        handle = _open_bytes(p)
    except OSError as exc:
        raise LogError(f"cannot open log {p}: {exc.strerror}") from None
    last: list[Any] = [None, None]  # _parse_written's last readings after: their text and state
    with handle:
        lineno = 0
        while True:
            try:
                raw = handle.readline()
            except (OSError, EOFError, zlib.error) as exc:
                # A corrupt or cut-off .gz: nothing after this point can be read, so even
                # skip_bad_lines stops here.
                raise LogError(
                    f"cannot read line {lineno + 1}: {str(exc) or type(exc).__name__}",
                    Position(str(p), lineno + 1, 1),
                ) from None
            if not raw:
                break
            lineno += 1
            stats.lines += 1
            parsed = None if keep_raw else _parse_written(raw, lineno, actions, quantizer, states, last)
            if parsed is None:
                parsed = _parse_plain(raw, lineno, actions, quantizer, keep_raw, states)
            if parsed is not None:
                stats.transitions += 1
                yield parsed
                continue
            where = Position(str(p), lineno, 1)
            try:
                text = _decode(raw, where)
                if not text.strip(_JSON_SPACE):
                    continue
                parsed = _parse_line(text, where, lineno, sensors, actions, spec, quantizer, keep_raw, states)
            except LogError as exc:
                if not skip_bad_lines:
                    raise
                stats.skipped.append(f"{exc.position or where}: {exc.message}")
                continue
            if parsed is None:
                continue
            stats.transitions += 1
            yield parsed


# A transition line as transition_line writes it: its keys in that order, no spaces, counts of
# at most 19 digits, each readings object without a brace inside, and the action a string
# without escapes (or control characters, which JSON refuses in a string).
_WRITTEN = re.compile(
    r'\{"episode":(0|[1-9][0-9]{0,18}),"step":(0|[1-9][0-9]{0,18}),"before":(\{[^{}]*\}),'
    r'"action":"([^"\\\x00-\x1f]*)","after":(\{[^{}]*\})(?:,"ticks":(0|[1-9][0-9]{0,18}))?'
    r'(?:,"solved":(true))?\}[ \t\r\n]*'
)


def _parse_written(
    raw: bytes,
    lineno: int,
    actions: set[str],
    quantizer: Quantizer,
    states: dict[State, State],
    last: list[Any],
) -> tuple[RawTransition | None, Record] | None:
    """_parse_plain of a line as transition_line writes it, whose readings before are the text
    of the last such line's readings after (`last`: that text and its state), as a robot's
    consecutive movements give them: those are not decoded again. None for any other line.

    The pattern fixes the line's structure; what it leaves open, each readings object, is
    decoded alone: a brace-free text that decodes whole is the object the line holds there,
    and _readings_state gives it the state the whole line's reading gives it. So the record is
    _parse_plain's.
    """
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        return None
    match = _WRITTEN.fullmatch(text)
    if match is None:
        return None
    episode_text, step_text, before_text, action, after_text, ticks, _ = match.groups()
    episode, step = int(episode_text), int(step_text)
    if episode >= _COUNT_LIMIT or step >= _COUNT_LIMIT or action not in actions:
        return None
    if ticks is not None and int(ticks) >= _COUNT_LIMIT:
        return None
    start = last[1] if before_text == last[0] else _readings_state(before_text, quantizer)
    end = _readings_state(after_text, quantizer)
    if start is None or end is None:
        return None
    last[0], last[1] = after_text, end
    start = states.setdefault(start, start)
    end = states.setdefault(end, end)
    return None, Record(start, action, end, episode, step, lineno)


def _readings_state(text: str, quantizer: Quantizer) -> State | None:
    """The state of one readings object's text that _parse_plain would accept, else None.

    Decoded by orjson, several times faster than the json module on a readings object: it
    refuses what JSON refuses (NaN, Infinity, a number too large for a float), and a number
    it accepts it reads as the json module does, bit for bit (a float correctly rounded), but
    for an integer beyond 64 bits, which it reads as the nearest float, where the json module
    keeps the integer. Quantizer.fast takes no integer for a continuous sensor, so the full
    reader (_parse_line) would give such a reading to quantize_readings, which quantizes the
    same nearest float:
    the state is the same either way (no raw reading is kept on this path)."""
    try:
        readings = orjson.loads(text)
    except orjson.JSONDecodeError:
        return None
    return quantizer.fast(readings, finite=True)


def _parse_plain(
    raw: bytes,
    lineno: int,
    actions: set[str],
    quantizer: Quantizer,
    keep_raw: bool,
    states: dict[State, State],
) -> tuple[RawTransition | None, Record] | None:
    """_parse_line of a transition line that passes every check, without a word of its errors;
    None for any other line (a header, a blank or a bad line), which _parse_line then reads.

    Most lines of a log are such lines: each test here is one _parse_line makes, and a line
    passing them all gives the same transition and record as _parse_line does.
    """
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        return None
    if text[:1] != "{" or _LONG_DIGITS.search(text) is not None:
        return None
    try:
        obj = _DECODER.decode(text)
    except (ValueError, RecursionError):
        return None
    if type(obj) is not dict or "reflexc_log" in obj:
        return None
    episode, step, action, ticks = obj.get("episode"), obj.get("step"), obj.get("action"), obj.get("ticks")
    solved = obj.get("solved", False)
    if type(episode) is not int or not 0 <= episode < _COUNT_LIMIT:
        return None
    if type(step) is not int or not 0 <= step < _COUNT_LIMIT:
        return None
    if type(action) is not str or action not in actions or type(solved) is not bool:
        return None
    if ticks is not None and (type(ticks) is not int or not 0 <= ticks < _COUNT_LIMIT):
        return None
    start = quantizer.fast(obj.get("before"), finite=True)
    end = quantizer.fast(obj.get("after"), finite=True)
    if start is None or end is None:
        return None
    transition = (
        RawTransition(episode, step, obj["before"], action, obj["after"], ticks, solved, lineno)
        if keep_raw
        else None
    )
    start = states.setdefault(start, start)
    end = states.setdefault(end, end)
    return transition, Record(start, action, end, episode, step, lineno)


def _parse_line(
    text: str,
    where: Position,
    lineno: int,
    sensors: Sequence[SensorIR],
    actions: set[str],
    spec: Spec,
    quantizer: Quantizer,
    keep_raw: bool,
    states: dict[State, State],
) -> tuple[RawTransition | None, Record] | None:
    try:
        if text[0] != "\ufeff" and _LONG_DIGITS.search(text) is None:
            obj = _DECODER.decode(text)  # json.loads(text, parse_constant=_no_constant), built once
        else:
            obj = json.loads(text, parse_constant=_no_constant, parse_int=_bounded_int)
    except json.JSONDecodeError as exc:
        raise LogError(f"not valid JSON ({exc.msg})", Position(where.file, lineno, exc.colno)) from None
    except ValueError as exc:  # Infinity or NaN
        raise LogError(f"not valid in a log: {exc}", where) from None
    except RecursionError:
        raise LogError("JSON nested too deeply; a log line is a flat object of readings", where) from None
    if not isinstance(obj, dict):
        raise LogError("each line must be a JSON object", where)
    if "reflexc_log" in obj:
        if lineno != 1:
            raise LogError("a header line may only be the first line", where)
        _check_header(obj, where, spec, actions)
        return None
    for key in ("episode", "step", "before", "action", "after"):
        if key not in obj:
            raise LogError(f"transition lacks the key '{key}'", where)
    episode, step = _count(obj, "episode", where), _count(obj, "step", where)
    action = obj["action"]
    if not isinstance(action, str) or action not in actions:
        raise LogError(
            f"action {_shown(action)} is not declared in the spec (declared: {', '.join(sorted(actions))})",
            where,
        )
    before, start = _check_readings(where, "before", obj["before"], sensors, quantizer)
    after, end = _check_readings(where, "after", obj["after"], sensors, quantizer)
    ticks = obj.get("ticks")
    if ticks is not None:
        ticks = _count(obj, "ticks", where)
    solved = obj.get("solved", False)
    if not isinstance(solved, bool):
        raise LogError(f"'solved' must be true or false, not {_shown(solved)}", where)
    transition = (
        RawTransition(episode, step, before, action, after, ticks, solved, lineno) if keep_raw else None
    )
    start = states.setdefault(start, start)
    end = states.setdefault(end, end)
    return transition, Record(start, action, end, episode, step, lineno)


def _check_header(obj: Mapping[str, Any], where: Position, spec: Spec, actions: set[str]) -> None:
    version = obj["reflexc_log"]
    if isinstance(version, bool) or version != LOG_VERSION:
        raise LogError(f"log version {_shown(version)} is not supported (expected {LOG_VERSION})", where)
    if "robot" in obj and not isinstance(obj["robot"], str):
        raise LogError(f"header 'robot' must be a string, not {_shown(obj['robot'])}", where)
    for key, what, known in (("sensors", "sensor", set(spec.sensor_names)), ("actions", "action", actions)):
        names = obj.get(key, [])
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise LogError(f"header '{key}' must be a list of {what} names, not {_shown(names)}", where)
        for name in names:
            if name not in known:
                raise LogError(f"header names {what} {_shown(name)}, which the spec does not declare", where)


def quantize_transition(sensors: Sequence[SensorIR], t: RawTransition) -> Record:
    return Record(
        quantize_readings(sensors, t.before),
        t.action,
        quantize_readings(sensors, t.after),
        t.episode,
        t.step,
        t.line,
    )


class Quantizer:
    """quantize_readings and quantize_transition for one tuple of sensors, built once.

    Readings that need no conversion (a plain dict of exactly the sensors, an int of its domain
    for a discrete sensor, a float that is not NaN for a continuous one) are quantized in one
    pass; anything else goes to quantize_readings, which gives the same state or the same error.
    """

    def __init__(self, sensors: Sequence[SensorIR]):
        self.sensors = tuple(sensors)
        # Per sensor: (name, the domain of a discrete sensor or None, the classify of a continuous one).
        self._plan = tuple(
            (s.name, frozenset(s.domain), None)
            if s.quantization is None
            else (s.name, None, s.quantization.classify)
            for s in self.sensors
        )

    def fast(self, readings: object, finite: bool = False) -> State | None:
        """The state of readings that need no conversion, else None; with `finite`, None for an
        infinite reading too (a log holds finite readings only)."""
        if type(readings) is not dict or len(readings) != len(self._plan):
            return None
        out: list[Value] = []
        for name, domain, classify in self._plan:
            raw = readings.get(name)
            if domain is not None:
                if type(raw) is not int or raw not in domain:
                    return None
                out.append(raw)
            else:
                if type(raw) is not float or raw != raw or (finite and not math.isfinite(raw)):
                    return None
                out.append(classify(raw))  # type: ignore[misc]
        return tuple(out)

    def readings(self, readings: Mapping[str, float]) -> State:
        state = self.fast(readings)
        return quantize_readings(self.sensors, readings) if state is None else state

    def transition(self, t: RawTransition) -> Record:
        """quantize_transition(self.sensors, t)."""
        return Record(self.readings(t.before), t.action, self.readings(t.after), t.episode, t.step, t.line)


def load_records(
    paths: Sequence[str | os.PathLike[str]], spec: Spec, skip_bad_lines: bool = False
) -> tuple[list[Record], ReadStats]:
    """Read and quantize every transition of the given logs, in order."""
    stats = ReadStats()
    states: dict[State, State] = {}
    records = [
        record for path in paths for _, record in _read(path, spec, skip_bad_lines, stats, False, states)
    ]
    return records, stats


def header(spec: Spec, robot: str | None = None) -> dict[str, Any]:
    return {
        "reflexc_log": LOG_VERSION,
        "robot": robot or spec.name,
        "sensors": list(spec.sensor_names),
        "actions": list(spec.action_names),
    }


def transition_line(t: RawTransition) -> str:
    obj: dict[str, Any] = {
        "episode": t.episode,
        "step": t.step,
        "before": dict(t.before),
        "action": t.action,
        "after": dict(t.after),
    }
    if t.ticks is not None:
        obj["ticks"] = t.ticks
    if t.solved:
        obj["solved"] = True
    return json.dumps(obj, separators=(",", ":"))
