"""The transition log reader and writer (docs/reference/interfaces.md section 1): validation errors, gzip, atomic writes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from reflexc.errors import LogError
from reflexc.files import AtomicWriter
from reflexc.logs.jsonl import (
    RawTransition,
    ReadStats,
    header,
    load_records,
    quantize_transition,
    read_log,
    transition_line,
)
from tests.toy import toy_spec

GOOD = {"prev": 0, "bump": 0, "angle": 0.5, "distance": 2.0}


def line(**over: object) -> str:
    obj: dict[str, object] = {"episode": 0, "step": 0, "before": GOOD, "action": "TL", "after": GOOD}
    obj.update(over)
    return json.dumps(obj)


def write(tmp_path: Path, *lines: str, name: str = "log.jsonl") -> Path:
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def test_reads_header_and_transitions_and_quantizes(tmp_path: Path) -> None:
    spec = toy_spec()
    p = write(tmp_path, json.dumps(header(spec)), line(), "", line(step=1, after={**GOOD, "angle": 0.0}))
    records, stats = load_records([p], spec)
    assert stats.transitions == 2
    assert records[0].before == (0, 0, "+", "+")
    assert records[1].after == (0, 0, "0", "+")
    assert records[1].line == 4


@pytest.mark.parametrize(
    "reading",
    [
        "18446744073709551616",
        "-123456789012345678901234567890",
        "1" + "0" * 300,
        "0.1000000000000000055511151231257827",
    ],
)
def test_compact_lines_read_by_the_shortcut_give_what_the_full_reader_gives(
    tmp_path: Path, reading: str
) -> None:
    """load_records decodes a compact line's readings with orjson, read_log with the json module;
    an integer beyond 64 bits (a float to the one, an int to the other) quantizes alike."""
    spec = toy_spec()
    lines = [json.dumps(header(spec))]
    last: dict[str, object] = dict(GOOD)
    for step, angle in enumerate(("0.5", reading, "-0.25")):
        movement = RawTransition(0, step, last, "TL", {**GOOD, "distance": 1.0 + step})  # type: ignore[arg-type]
        text = transition_line(movement).replace('"angle":0.5', f'"angle":{angle}')
        lines.append(text)
        last = json.loads(text)["after"]
    p = write(tmp_path, *lines)
    records, _ = load_records([p], spec)
    sensors = spec.sensors_ir()
    assert records == [quantize_transition(sensors, t) for t in read_log(p, spec)]
    assert records[1].before[2] == sensors[2].quantize(float(json.loads(reading)))


@pytest.mark.parametrize(
    ("bad", "fragment"),
    [
        ("{not json", "not valid JSON"),
        ("[1, 2]", "must be a JSON object"),
        (line(action="JUMP"), "action 'JUMP' is not declared"),
        (line(before={k: v for k, v in GOOD.items() if k != "bump"}), "lacks sensor 'bump'"),
        (line(after={**GOOD, "speed": 1.0}), "names sensor 'speed'"),
        (line(before={**GOOD, "angle": "left"}), "'angle' reading 'left' is not a number"),
        (line(before={**GOOD, "bump": 7}), "not one of"),
        (line(step="x"), "'step' must be an integer"),
        (json.dumps({"episode": 0, "step": 0, "action": "TL", "after": GOOD}), "lacks the key 'before'"),
    ],
)
def test_bad_line_is_reported_with_file_and_line(tmp_path: Path, bad: str, fragment: str) -> None:
    p = write(tmp_path, line(), bad)
    with pytest.raises(LogError) as info:
        list(read_log(p, toy_spec()))
    assert fragment in info.value.message
    assert info.value.position is not None
    assert info.value.position.line == 2 and info.value.position.file == str(p)


def test_skip_bad_lines_counts_and_says_why(tmp_path: Path) -> None:
    p = write(tmp_path, line(), "{oops", line(action="JUMP"), line(step=3))
    stats = ReadStats()
    kept = list(read_log(p, toy_spec(), skip_bad_lines=True, stats=stats))
    assert len(kept) == 2
    assert len(stats.skipped) == 2
    assert stats.skipped[0].startswith(f"{p}:2:") and "JUMP" in stats.skipped[1]


def test_gzip_log_round_trips_byte_identically(tmp_path: Path) -> None:
    spec = toy_spec()
    t = RawTransition(0, 0, GOOD, "MF", {**GOOD, "distance": 0.1}, ticks=12, solved=True)
    paths = []
    for name in ("a.jsonl.gz", "b.jsonl.gz"):
        with AtomicWriter(tmp_path / name) as handle:
            handle.write(json.dumps(header(spec)) + "\n" + transition_line(t) + "\n")
        paths.append(tmp_path / name)
    assert paths[0].read_bytes() == paths[1].read_bytes()
    (got,) = list(read_log(paths[0], spec))
    assert got.solved and got.ticks == 12 and got.action == "MF"


def test_interrupted_write_leaves_nothing(tmp_path: Path) -> None:
    target = tmp_path / "log.jsonl"
    with pytest.raises(KeyboardInterrupt):
        with AtomicWriter(target) as handle:
            handle.write(line() + "\n")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_written_file_has_the_usual_permissions(tmp_path: Path) -> None:
    import os

    umask = os.umask(0o022)
    try:
        with AtomicWriter(tmp_path / "log.jsonl") as handle:
            handle.write(line() + "\n")
    finally:
        os.umask(umask)
    assert (tmp_path / "log.jsonl").stat().st_mode & 0o777 == 0o644
