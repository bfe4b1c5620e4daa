"""Compile time and peak memory against log size: reading, generalizing, chaining, trees, network, verify.

    .venv/bin/python bench/compile_speed.py                          # 10k, 30k, 100k transitions
    .venv/bin/python bench/compile_speed.py --against ../main        # and another checkout, side by side
    .venv/bin/python bench/compile_speed.py --log runs/rover.jsonl --sizes 100000

Writes the rover's 3000 random transitions (`--seed`, 1) repeated to each size (episodes
renumbered), or the first N transitions of `--log`, and times `compile_logs` on it (what
`reflexc compile` runs, outputs aside) in a fresh process each: seconds, that process's peak
resident memory (VmHWM) and the stages' seconds. With `--against`, the other checkout compiles
the same log in turns with this one, `--repeat` times each (the fastest run is kept), and the
ratios are this checkout's over the other's. The growth exponent between sizes is
log(t2/t1) / log(n2/n1): 1.0 is linear. bench/all.py's compile rows are the default sizes
without `--against`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from reflexc.logs.jsonl import RawTransition, header, transition_line
from reflexc.robots.collect import collect
from reflexc.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent
# Run in a fresh process from a checkout: one compile, its wall time, peak MB and stages. The
# peak is the process's own (VmHWM: a new address space starts at zero); ru_maxrss is not: it
# survives exec, so a child of a large parent reports the parent's size. Without /proc, ru_maxrss.
CODE = (
    "import resource, sys, time\n"
    "from reflexc.pipeline import compile_logs\n"
    "from reflexc.spec import load_spec\n"
    "spec = load_spec(sys.argv[1])\n"
    "t = time.perf_counter()\n"
    "c = compile_logs(spec, [sys.argv[2]])\n"
    "seconds = time.perf_counter() - t\n"
    "try:\n"
    "    with open('/proc/self/status') as f:\n"
    "        mb = next(int(l.split()[1]) for l in f if l.startswith('VmHWM:')) / 1024\n"
    "except OSError:\n"
    "    mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024\n"
    "print(seconds, mb, ' '.join(f'{s.name}={s.seconds:.3f}' for s in c.stages))\n"
)


def measure(checkout: Path, spec: Path, log: Path) -> tuple[float, float, str]:
    """compile_logs of `log` with the code of `checkout`, in a fresh process: seconds, peak MB, stages."""
    done = subprocess.run(
        [sys.executable, "-c", CODE, str(spec), str(log)],
        capture_output=True,
        text=True,
        check=True,
        env=dict(os.environ, PYTHONPATH=str(checkout)),
        cwd=checkout,  # `python -c` puts the working folder first on sys.path
    )
    seconds, mb, stages = done.stdout.split(" ", 2)
    return float(seconds), float(mb), stages.strip()


def repeated_lines(raw: Sequence[RawTransition], head: Mapping[str, Any], size: int) -> list[str]:
    """The log lines of `raw` repeated to `size` transitions, each copy's episodes numbered after
    the last copy's; the header `head` first."""
    lines = [json.dumps(head)]
    episodes = max(t.episode for t in raw) + 1
    for k in range(size // len(raw) + 1):
        for t in raw:
            lines.append(
                transition_line(
                    RawTransition(
                        t.episode + k * episodes, t.step, t.before, t.action, t.after, t.ticks, t.solved
                    )
                )
            )
    return lines[: size + 1]


def growth(previous: tuple[int, float] | None, size: int, seconds: float) -> str:
    if previous is None:
        return "-"
    return f"{math.log(seconds / previous[1]) / math.log(size / previous[0]):.2f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", type=Path, default=ROOT / "specs/rover.rfx")
    ap.add_argument("--sizes", type=int, nargs="+", default=[10000, 30000, 100000])
    ap.add_argument(
        "--log", type=Path, help="cut this log to each size instead of repeating 3000 transitions"
    )
    ap.add_argument("--seed", type=int, default=1, help="the seed of the 3000 transitions repeated")
    ap.add_argument("--against", type=Path, help="another checkout, measured in turns with this one")
    ap.add_argument("--repeat", type=int, default=1, help="runs per size and checkout (the best is kept)")
    ap.add_argument("--tmp", type=Path, default=Path(os.environ.get("TMPDIR", "/tmp")))
    args = ap.parse_args()
    if args.log is not None:
        lines = args.log.read_text(encoding="utf-8").splitlines()
    else:
        spec = load_spec(args.spec)
        lines = repeated_lines(list(collect(spec, 3000, args.seed)), header(spec), max(args.sizes))
    checkouts = [("this", ROOT)] + ([] if args.against is None else [("other", args.against)])
    log = args.tmp / f"compile_speed_{os.getpid()}.jsonl"
    previous: dict[str, tuple[int, float] | None] = {name: None for name, _ in checkouts}
    print(f"{'transitions':>11} {'checkout':>8} {'seconds':>8} {'peak MB':>8} {'growth':>7}  stages")
    try:
        for size in args.sizes:
            log.write_text("\n".join(lines[: size + 1]) + "\n", encoding="utf-8")
            best: dict[str, tuple[float, float, str]] = {}
            for _ in range(args.repeat):
                for name, checkout in checkouts:
                    run = measure(checkout, args.spec, log)
                    if name not in best or run[0] < best[name][0]:
                        best[name] = run
            for name, _ in checkouts:
                seconds, mb, stages = best[name]
                print(
                    f"{size:>11} {name:>8} {seconds:>8.2f} {mb:>8.0f} {growth(previous[name], size, seconds):>7}  {stages}"
                )
                previous[name] = (size, seconds)
            if args.against is not None:
                ratio_s = best["this"][0] / best["other"][0]
                ratio_mb = best["this"][1] / best["other"][1]
                print(f"{size:>11} {'ratio':>8} {ratio_s:>8.2f} {ratio_mb:>8.2f}", flush=True)
    finally:
        log.unlink(missing_ok=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
