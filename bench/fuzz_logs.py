"""Hostile inputs in bulk: mutated transition logs, corrupt .gz logs and mutated specs, counted.

    PYTHONPATH=. .venv/bin/python bench/fuzz_logs.py --logs 20000 --gz 2000 --specs 20000 --seed 1

The logs are mutated as tests/test_fuzz_logs.py mutates them (hostile values at random places,
dropped and extra keys, bytes that are not UTF-8), each read plainly and with skip_bad_lines
and judged against that test's strict reading of the format; the specs are rover.rfx with one
to four random edits (tests/test_spec_fuzz.py's pieces). It prints how many ended in records,
in a positioned error, and in anything else (a traceback, or a disagreement with the format),
with the first few of the latter. Nothing else than the first two is a pass.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import tempfile
import time
import traceback
from collections import Counter
from pathlib import Path

from reflexc.errors import SpecError
from reflexc.spec import parse_spec
from tests.test_fuzz_logs import base_log, check_corrupt_gzip, check_log, mutate, write_log
from tests.test_spec_fuzz import PIECES, ROVER_TEXT


def _spec_mutation(rng: random.Random) -> str:
    text = ROVER_TEXT
    for _ in range(rng.randint(1, 4)):
        at = rng.randint(0, len(text))
        span = rng.randint(1, 12)
        piece = rng.choice(PIECES)
        kind = rng.choice(["delete", "insert", "replace"])
        if kind == "delete":
            text = text[:at] + text[at + span :]
        elif kind == "insert":
            text = text[:at] + piece + text[at:]
        else:
            text = text[:at] + piece + text[at + span :]
    return text


def _spec_outcome(text: str) -> str:
    try:
        parse_spec(text, "fuzz.rfx")
    except SpecError as exc:
        if exc.position is None or exc.position.line < 1 or exc.position.column < 1:
            raise AssertionError(f"an error without a position: {exc.message}") from None
        return "refused"
    return "read"


def run(logs: int, gz: int, specs: int, seed: int) -> dict[str, object]:
    rng = random.Random(seed)
    outcomes: dict[str, Counter[str]] = {"logs": Counter(), "gz": Counter(), "specs": Counter()}
    failures: list[str] = []
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for kind, n in (("logs", logs), ("gz", gz), ("specs", specs)):
            for i in range(n):
                try:
                    if kind == "logs":
                        path = Path(tmp) / f"fuzz{i % 4}.jsonl"
                        lines = mutate(rng, base_log(rng))
                        write_log(path, lines)
                        outcome = check_log(path, lines)
                    elif kind == "gz":
                        outcome = check_corrupt_gzip(Path(tmp) / "fuzz.jsonl.gz", rng)
                    else:
                        outcome = _spec_outcome(_spec_mutation(rng))
                except AssertionError as exc:
                    outcome = "disagrees with the format"
                    failures.append(f"{kind} {i}: {exc}")
                except Exception:  # noqa: BLE001 - a traceback is what is counted here
                    outcome = "traceback"
                    failures.append(f"{kind} {i}: {traceback.format_exc(limit=2)}")
                outcomes[kind][outcome] += 1
    return {
        "seed": seed,
        "seconds": round(time.perf_counter() - start, 1),
        "outcomes": {kind: dict(sorted(c.items())) for kind, c in outcomes.items()},
        "failures": failures[:10],
        "failure_count": len(failures),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--logs", type=int, default=20000)
    parser.add_argument("--gz", type=int, default=2000)
    parser.add_argument("--specs", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    result = run(args.logs, args.gz, args.specs, args.seed)
    print(json.dumps(result, indent=1))
    return 1 if result["failure_count"] else 0


if __name__ == "__main__":
    sys.exit(main())
