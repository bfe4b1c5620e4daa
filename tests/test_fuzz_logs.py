"""Mutated transition logs end in records or a LogError at the first bad line, never in another
exception, and nothing the log format (docs/reference/interfaces.md section 1) forbids is read.

Each mutated log is judged twice: by the reader, and by `verdicts` below, a strict reading of
the format written from its text with the standard library alone. They must agree on every
line. `bench/fuzz_logs.py` runs the same mutations many more times and counts the outcomes.
"""

from __future__ import annotations

import functools
import gzip
import json
import math
import os
import random
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reflexc.errors import LogError
from reflexc.logs.jsonl import ReadStats, header, load_records, quantize_transition, read_log
from reflexc.spec.model import Spec
from tests.toy import toy_spec

SPEC = toy_spec()
ACTIONS = ("TL", "TR", "MF", "MB")
DISCRETE = {"prev": range(0, 5), "bump": range(0, 2)}  # the toy spec's discrete sensors and domains
CONTINUOUS = ("angle", "distance")
SENTINEL = "\u0001HOSTILE\u0001"

# Raw JSON texts put in place of a value: numbers past what a float or int() holds, constants
# JSON does not have, deep nesting, wrong types, and plain valid values so mutations also pass.
HOSTILE = [
    "Infinity",
    "-Infinity",
    "NaN",
    "1e400",
    "-1e400",
    "1" + "0" * 400,
    "9" * 5000,
    "[" * 1000 + "]" * 1000,
    '{"a":' * 1000 + "1" + "}" * 1000,
    "[]",
    '["TL"]',
    "null",
    '"no"',
    '"abc"',
    "-1e20",
    "-1",
    "-100000000000000000000",
    "9223372036854775808",
    "18446744073709551616",  # 2**64: a float to orjson, an int to the json module
    "-9223372036854775809",
    "123456789012345678901234567890",
    "1" + "0" * 320,  # an int beyond any float
    '"\\ud800"',  # a lone surrogate: the json module reads it, orjson refuses it
    "{}",
    '{"a": 1}',
    "true",
    "false",
    "0",
    "1",
    "2",
    "0.5",
    "1.0",
    "4",
    "5",
    "1e-320",
    '"TL"',
    '"MF"',
    '"JUMP"',
    '""',
    '["angle"]',
    '["TL", "XX"]',
    '"\\u0000"',
]
# Bytes put into a line (never a newline, so the bad line stays the line mutated).
BYTES = [
    b"\xff",
    b"\xc3",
    b"\xe2\x82",
    b"\x80",
    b"\xed\xa0\x80",
    b"\x00",
    b"{",
    b"}",
    b'"',
    b",",
    b":",
    b"1",
    b"e",
    b"-",
    b"\r",
]


def _good_transition(rng: random.Random, episode: int, step: int) -> dict[str, Any]:
    def readings() -> dict[str, Any]:
        out: dict[str, Any] = {name: rng.choice(list(values)) for name, values in DISCRETE.items()}
        out.update({name: round(rng.uniform(-2, 2), 3) for name in CONTINUOUS})
        return out

    obj: dict[str, Any] = {
        "episode": episode,
        "step": step,
        "before": readings(),
        "action": rng.choice(ACTIONS),
        "after": readings(),
    }
    if rng.random() < 0.5:
        obj["ticks"] = rng.randint(1, 40)
    if rng.random() < 0.2:
        obj["solved"] = True
    return obj


def base_log(rng: random.Random, transitions: int = 8) -> list[dict[str, Any]]:
    """A valid log of the toy spec: header, then transitions."""
    return [header(SPEC)] + [_good_transition(rng, 0, i) for i in range(transitions)]


def _paths(value: Any, at: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [at]
    if isinstance(value, dict):
        for key, inner in value.items():
            out += _paths(inner, (*at, key))
    elif isinstance(value, list):
        for i, inner in enumerate(value):
            out += _paths(inner, (*at, i))
    return out


def _put(obj: Any, path: tuple[Any, ...], value: Any) -> Any:
    if not path:
        return value
    copy = json.loads(json.dumps(obj))
    inner = copy
    for key in path[:-1]:
        inner = inner[key]
    inner[path[-1]] = value
    return copy


def mutate(rng: random.Random, objs: list[dict[str, Any]], compact: bool = False) -> list[bytes]:
    """The log's lines as bytes, one to three of them mutated; `compact`: written without spaces,
    as transition_line writes them."""
    dumps = functools.partial(json.dumps, separators=(",", ":")) if compact else json.dumps
    lines = [dumps(o).encode() for o in objs]
    for _ in range(rng.randint(1, 3)):
        i = rng.randrange(len(lines))
        kind = rng.choice(["value", "value", "drop", "extra", "bytes", "bytes"])
        if kind == "bytes":
            raw = lines[i]
            at = rng.randint(0, len(raw))
            piece = (
                rng.choice(BYTES) if rng.random() < 0.8 else bytes([rng.randrange(256)]).replace(b"\n", b" ")
            )
            end = at + rng.choice([0, 0, 1, 2])
            lines[i] = raw[:at] + piece + raw[end:]
            continue
        try:
            obj = json.loads(lines[i])
        except (ValueError, RecursionError):  # a line an earlier mutation broke
            continue
        if not isinstance(obj, dict):
            continue
        if kind == "drop" and obj:
            obj.pop(rng.choice(sorted(obj)))
            lines[i] = dumps(obj).encode()
            continue
        if kind == "extra":
            path: tuple[Any, ...] = (rng.choice(["note", "reflexc_log", "x"]),)
        else:
            path = rng.choice(_paths(obj))
        text = dumps(_put(obj, path, SENTINEL))
        lines[i] = text.replace(json.dumps(SENTINEL), rng.choice(HOSTILE)).encode()
    return lines


# ---- the format, read strictly with the standard library -------------------------------


def _no_constant(name: str) -> Any:
    raise ValueError(name)


class _Long:
    """An integer too long for int(): valid JSON, but no number a reading or count can be."""


def _parse_int(text: str) -> Any:
    return _Long() if len(text) > 4000 else int(text)


def _reading_ok(name: str, value: Any) -> bool:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        if not math.isfinite(value):
            return False
    except OverflowError:
        return False
    if name in DISCRETE:
        return value == int(value) and int(value) in DISCRETE[name]
    return True


def _count_ok(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 2**63


def _line_ok(raw: bytes, lineno: int) -> bool | None:
    """True for a transition, None for a blank line or a header, False for a line the format forbids."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        return False
    if not text.strip(" \t\r\n"):
        return None
    try:
        obj = json.loads(text, parse_constant=_no_constant, parse_int=_parse_int)
    except (ValueError, RecursionError):
        return False
    if not isinstance(obj, dict):
        return False
    if "reflexc_log" in obj:
        version = obj["reflexc_log"]
        good = (
            lineno == 1
            and version == 1
            and not isinstance(version, bool)
            and isinstance(obj.get("robot", ""), str)
            and all(
                isinstance(obj.get(key, []), list)
                and all(isinstance(n, str) and n in known for n in obj.get(key, []))
                for key, known in (("sensors", SPEC.sensor_names), ("actions", ACTIONS))
            )
        )
        return None if good else False
    if any(k not in obj for k in ("episode", "step", "before", "action", "after")):
        return False
    if not (_count_ok(obj["episode"]) and _count_ok(obj["step"])):
        return False
    if not isinstance(obj["action"], str) or obj["action"] not in ACTIONS:
        return False
    for key in ("before", "after"):
        readings = obj[key]
        if not isinstance(readings, dict) or set(readings) != set(SPEC.sensor_names):
            return False
        if not all(_reading_ok(name, value) for name, value in readings.items()):
            return False
    if obj.get("ticks") is not None and not _count_ok(obj["ticks"]):
        return False
    return isinstance(obj.get("solved", False), bool)


def verdicts(lines: list[bytes]) -> list[bool | None]:
    return [_line_ok(raw, i + 1) for i, raw in enumerate(lines)]


# ---- the checks -----------------------------------------------------------------------


def write_log(path: Path, lines: list[bytes]) -> None:
    data = b"\n".join(lines) + b"\n"
    path.write_bytes(gzip.compress(data, mtime=0) if path.suffix == ".gz" else data)


def check_log(path: Path, lines: list[bytes], spec: Spec = SPEC) -> str:
    """Read the log both ways and compare with the verdicts; the outcome's name."""
    judged = verdicts(lines)
    bad = [i + 1 for i, ok in enumerate(judged) if ok is False]
    good = sum(ok is True for ok in judged)
    try:
        records, _ = load_records([path], spec)
    except LogError as exc:
        assert bad, f"a line the format allows was refused: {exc}"
        assert exc.position is not None and exc.position.file == str(path), exc.render()
        assert exc.position.line == bad[0], (exc.render(), bad)
        assert exc.position.column >= 1
        outcome = "refused"
    else:
        assert not bad, f"lines {bad} break the format but were read"
        assert len(records) == good
        outcome = "read"
    stats = ReadStats()
    kept = list(read_log(path, spec, skip_bad_lines=True, stats=stats))
    assert len(kept) == good and len(stats.skipped) == len(bad)
    for line, reason in zip(bad, stats.skipped):
        assert reason.startswith(f"{path}:{line}:"), reason
    return outcome


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.randoms(use_true_random=False))
def test_mutated_logs(rng: random.Random) -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.jsonl"
        lines = mutate(rng, base_log(rng))
        write_log(path, lines)
        check_log(path, lines)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.randoms(use_true_random=False))
def test_mutated_written_logs(rng: random.Random) -> None:
    """Logs as a robot writes them (compact lines, each movement starting where the last ended),
    mutated: load_records reads such lines by a shortcut (reflexc.logs.jsonl._parse_written),
    read_log does not; both agree with the format, and on every record."""
    import tempfile

    log = base_log(rng)
    for last, movement in zip(log[1:], log[2:]):
        movement["before"] = dict(last["after"])
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.jsonl"
        lines = mutate(rng, log, compact=True)
        write_log(path, lines)
        if check_log(path, lines) == "read":
            records, _ = load_records([path], SPEC)
            sensors = SPEC.sensors_ir()
            assert records == [quantize_transition(sensors, t) for t in read_log(path, SPEC)]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.randoms(use_true_random=False))
def test_corrupt_gzip_logs(rng: random.Random) -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        check_corrupt_gzip(Path(tmp) / "fuzz.jsonl.gz", rng)


def check_corrupt_gzip(path: Path, rng: random.Random) -> str:
    """A .gz log with bytes changed or cut off: read whole, or refused naming the file."""
    lines = [json.dumps(o).encode() for o in base_log(rng)]
    data = bytearray(gzip.compress(b"\n".join(lines) + b"\n", mtime=0))
    if rng.random() < 0.5:
        del data[rng.randint(1, len(data) - 1) :]
    else:
        for _ in range(rng.randint(1, 4)):
            data[rng.randrange(len(data))] = rng.randrange(256)
    path.write_bytes(bytes(data))
    for skip in (False, True):
        try:
            list(read_log(path, SPEC, skip_bad_lines=skip))
        except LogError as exc:
            assert exc.position is not None and exc.position.file == str(path), exc.render()
            outcome = "refused"
        else:
            outcome = "read"
    return outcome


@pytest.mark.parametrize(
    ("raw", "fragment"),
    [
        ('{"reflexc_log": 1, "actions": null}', "header 'actions' must be a list"),
        ('{"reflexc_log": 1, "sensors": {"prev": 1}}', "header 'sensors' must be a list"),
        ('{"reflexc_log": true}', "log version True is not supported"),
    ],
)
def test_bad_headers_are_refused(tmp_path: Path, raw: str, fragment: str) -> None:
    path = tmp_path / "log.jsonl"
    write_log(path, [raw.encode()])
    with pytest.raises(LogError, match=fragment.replace("(", r"\(")):
        list(read_log(path, SPEC))


def _transition_with(**over: str) -> bytes:
    obj = _good_transition(random.Random(1), 0, 0)
    text = json.dumps({**obj, **{k: SENTINEL + k for k in over}})
    for key, raw in over.items():
        text = text.replace(json.dumps(SENTINEL + key), raw)
    return text.encode()


@pytest.mark.parametrize(
    ("over", "fragment"),
    [
        ({"solved": '"no"'}, "'solved' must be true or false"),
        ({"ticks": '"abc"'}, "'ticks' must be an integer"),
        ({"episode": "-100000000000000000000"}, "'episode' must be an integer"),
        ({"action": '["TL"]'}, "action ['TL'] is not declared"),
        ({"before": '{"prev": Infinity}'}, "Infinity is not a JSON number"),
        ({"before": '{"prev": 1e400, "bump": 0, "angle": 0, "distance": 0}'}, "not a finite number"),
        ({"before": '{"prev": 0, "bump": 0, "angle": 1' + "0" * 320 + ', "distance": 0}'}, "not a finite"),
        (
            {"before": '{"prev": ' + "9" * 5000 + ', "bump": 0, "angle": 0, "distance": 0}'},
            "reading an integer of 5000 digits is not a number",
        ),
        ({"note": "[" * 1000 + "]" * 1000}, "nested too deeply"),
    ],
)
def test_hostile_values_are_refused_at_their_line(
    tmp_path: Path, over: dict[str, str], fragment: str
) -> None:
    path = tmp_path / "log.jsonl"
    good = json.dumps(_good_transition(random.Random(0), 0, 0)).encode()
    write_log(path, [json.dumps(header(SPEC)).encode(), good, _transition_with(**over)])
    with pytest.raises(LogError) as info:
        list(read_log(path, SPEC))
    assert fragment in info.value.message
    assert info.value.position == info.value.position.__class__(str(path), 3, 1)


def test_invalid_utf8_is_reported_at_its_line_and_column(tmp_path: Path) -> None:
    path = tmp_path / "log.jsonl"
    good = [json.dumps(_good_transition(random.Random(i), 0, i)).encode() for i in range(40)]
    good[30] = good[30][:10] + b"\xe9" + good[30][10:]
    write_log(path, good)
    with pytest.raises(LogError, match="not valid UTF-8") as info:
        list(read_log(path, SPEC))
    assert info.value.position is not None
    assert (info.value.position.line, info.value.position.column) == (31, 11)


def test_skipped_lines_name_their_file(tmp_path: Path) -> None:
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    good = json.dumps(_good_transition(random.Random(0), 0, 0)).encode()
    write_log(a, [good, b"{oops"])
    write_log(b, [b"\xff", good])
    records, stats = load_records([a, b], SPEC, skip_bad_lines=True)
    assert len(records) == 2
    assert stats.skipped[0].startswith(f"{a}:2:") and stats.skipped[1].startswith(f"{b}:1:")


def fuzz_examples() -> int:
    return int(os.environ.get("REFLEXC_FUZZ_EXAMPLES", "3000"))


@pytest.mark.slow
@settings(max_examples=fuzz_examples(), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.randoms(use_true_random=False))
def test_mutated_logs_long(rng: random.Random) -> None:
    test_mutated_logs.hypothesis.inner_test(rng)  # type: ignore[attr-defined]
