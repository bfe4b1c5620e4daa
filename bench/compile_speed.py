"""Compile time against log size: generalize + chain + trees + network on 1k, 10k and 100k transitions.

    .venv/bin/python bench/compile_speed.py --sizes 1000 10000 100000 --seed 1

Collects max(sizes) random transitions once (not timed), then times compile_records on
each prefix (best of --repeat runs) and prints seconds, transitions per second and the
growth exponent between sizes (1.0 = linear; n log n shows as slightly above 1).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from reflexc.logs.jsonl import quantize_transition
from reflexc.pipeline import compile_records
from reflexc.robots.collect import collect
from reflexc.spec import load_spec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="specs/rover.rfx")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    spec = load_spec(args.spec)
    sensors = spec.sensors_ir()
    start = time.perf_counter()
    records = [quantize_transition(sensors, t) for t in collect(spec, max(args.sizes), args.seed)]
    print(
        f"collected {len(records)} transitions in {time.perf_counter() - start:.1f} s (not part of the figures)"
    )
    print(f"{'transitions':>11} {'seconds':>8} {'per second':>11} {'growth exponent':>16}")
    previous: tuple[int, float] | None = None
    for size in args.sizes:
        best = math.inf
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            compile_records(spec, records[:size])
            best = min(best, time.perf_counter() - t0)
        growth = ""
        if previous is not None:
            growth = f"{math.log(best / previous[1]) / math.log(size / previous[0]):.2f}"
        print(f"{size:>11} {best:>8.2f} {size / best:>11.0f} {growth:>16}", flush=True)
        previous = (size, best)
    return 0


if __name__ == "__main__":
    sys.exit(main())
