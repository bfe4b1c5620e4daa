"""The transition log (docs/reference/interfaces.md section 1): a streaming, validating reader and the line writer."""

from __future__ import annotations

import gzip
import io
import json
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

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


def _open_text(path: Path) -> IO[str]:
    if path.suffix == ".gz":
        return io.TextIOWrapper(gzip.open(path, "rb"), encoding="utf-8")
    return open(path, encoding="utf-8")


def _check_readings(
    where: Position, key: str, value: Any, sensors: Sequence[SensorIR], quantizer: Quantizer | None = None
) -> tuple[Mapping[str, float], State]:
    """The readings, checked against the sensors, and their quantized state; errors name the line."""
    if quantizer is not None:
        state = quantizer.fast(value)
        if state is not None:  # exactly the sensors, each reading of its kind: nothing to word
            return value, state
    if not isinstance(value, dict):
        raise LogError(f"'{key}' must be an object mapping sensor names to numbers", where)
    names = {s.name for s in sensors}
    for name in value:
        if name not in names:
            raise LogError(
                f"'{key}' names sensor {name!r}, which the spec does not declare "
                f"(declared: {', '.join(sorted(names))})",
                where,
            )
    out: list[Value] = []
    for s in sensors:
        if s.name not in value:
            raise LogError(f"'{key}' lacks sensor {s.name!r}, which the spec declares", where)
        raw = value[s.name]
        if isinstance(raw, bool) or not isinstance(raw, (int, float)) or math.isnan(raw):
            raise LogError(f"'{key}': sensor {s.name!r} reading {raw!r} is not a number", where)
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
    for transition, _ in _read(path, spec, skip_bad_lines, stats):
        yield transition


def _read(
    path: str | os.PathLike[str], spec: Spec, skip_bad_lines: bool, stats: ReadStats | None
) -> Iterator[tuple[RawTransition, Record]]:
    """read_log's transitions, each with its record: read, checked and quantized in one pass."""
    p = Path(path)
    stats = stats if stats is not None else ReadStats()
    sensors = spec.sensors_ir()
    quantizer = Quantizer(sensors)
    actions = set(spec.action_names)
    try:
        handle = _open_text(p)
    except OSError as exc:
        raise LogError(f"cannot open log {p}: {exc.strerror}") from None
    with handle:
        lineno = 0
        while True:
            try:
                text = handle.readline()
            except (UnicodeDecodeError, OSError, EOFError, gzip.BadGzipFile) as exc:
                raise LogError(
                    f"cannot read line {lineno + 1}: {exc}", Position(str(p), lineno + 1, 1)
                ) from None
            if not text:
                break
            lineno += 1
            stats.lines += 1
            if not text.strip():
                continue
            where = Position(str(p), lineno, 1)
            try:
                parsed = _parse_line(text, where, lineno, sensors, actions, spec, quantizer)
            except LogError as exc:
                if not skip_bad_lines:
                    raise
                stats.skipped.append(f"line {lineno}: {exc.message}")
                continue
            if parsed is None:
                continue
            stats.transitions += 1
            yield parsed


def _parse_line(
    text: str,
    where: Position,
    lineno: int,
    sensors: Sequence[SensorIR],
    actions: set[str],
    spec: Spec,
    quantizer: Quantizer,
) -> tuple[RawTransition, Record] | None:
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise LogError(f"not valid JSON ({exc.msg})", Position(where.file, lineno, exc.colno)) from None
    if not isinstance(obj, dict):
        raise LogError("each line must be a JSON object", where)
    if "reflexc_log" in obj:
        if lineno != 1:
            raise LogError("a header line may only be the first line", where)
        if obj["reflexc_log"] != LOG_VERSION:
            raise LogError(
                f"log version {obj['reflexc_log']!r} is not supported (expected {LOG_VERSION})", where
            )
        for name in obj.get("sensors", []):
            if name not in spec.sensor_names:
                raise LogError(f"header names sensor {name!r}, which the spec does not declare", where)
        for name in obj.get("actions", []):
            if name not in actions:
                raise LogError(f"header names action {name!r}, which the spec does not declare", where)
        return None
    for key in ("episode", "step", "before", "action", "after"):
        if key not in obj:
            raise LogError(f"transition lacks the key '{key}'", where)
    for key in ("episode", "step"):
        if isinstance(obj[key], bool) or not isinstance(obj[key], int):
            raise LogError(f"'{key}' must be an integer, not {obj[key]!r}", where)
    action = obj["action"]
    if action not in actions:
        raise LogError(
            f"action {action!r} is not declared in the spec (declared: {', '.join(sorted(actions))})", where
        )
    before, start = _check_readings(where, "before", obj["before"], sensors, quantizer)
    after, end = _check_readings(where, "after", obj["after"], sensors, quantizer)
    ticks = obj.get("ticks")
    episode, step = obj["episode"], obj["step"]
    transition = RawTransition(
        episode, step, before, action, after, ticks, bool(obj.get("solved", False)), lineno
    )
    return transition, Record(start, action, end, episode, step, lineno)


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

    def fast(self, readings: object) -> State | None:
        """The state of readings that need no conversion, else None."""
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
                if type(raw) is not float or raw != raw:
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
    records = [record for path in paths for _, record in _read(path, spec, skip_bad_lines, stats)]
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
