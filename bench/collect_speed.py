"""How fast random collection runs: transitions/s with 1 and 2 jobs, time per physics tick, a profile.

    .venv/bin/python bench/collect_speed.py --transitions 6000 --profile 2000
    .venv/bin/python bench/collect_speed.py --against ../before --transitions 3000 --rounds 3

Prints, in one run: transitions/s for each job count side by side (per wall second, per core
and per CPU second), what starting the worker processes costs, the time of one bare pymunk
step and of one simulator tick (physics plus the sensor reads that decide whether the action
has ended), and the top cProfile entries of a one-process collection.
The target is 3,000 transitions per CPU second (docs/speed.md). With --against, one process
collects in this checkout and one in the other, in turns, each in a fresh interpreter, and the
table gives both and their ratio.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import pstats
import resource
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

from reflexc.robots.collect import collect
from reflexc.robots.parallel import collect_parallel
from reflexc.robots.rover import RoverSim
from reflexc.spec import load_spec
from reflexc.spec.model import Spec

TARGET_PER_CPU_SECOND = 3000.0
ROOT = Path(__file__).resolve().parent.parent

# One timed collection in a fresh interpreter, on whichever reflexc PYTHONPATH finds first.
_ONE_RUN = """
import json, resource, sys, time
import reflexc
from reflexc.robots.collect import collect
from reflexc.spec import load_spec
spec = load_spec(sys.argv[1])
n, seed = int(sys.argv[2]), int(sys.argv[3])
list(collect(spec, 50, seed + 1))  # imports and first-call work, outside the timing
use = resource.getrusage(resource.RUSAGE_SELF)
cpu0, start = use.ru_utime + use.ru_stime, time.perf_counter()
got = list(collect(spec, n, seed))
wall = time.perf_counter() - start
use = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"cpu": use.ru_utime + use.ru_stime - cpu0, "wall": wall,
                  "ticks": sum(t.ticks or 0 for t in got), "n": len(got), "where": reflexc.__file__}))
"""


def one_run(tree: Path, spec: str, transitions: int, seed: int) -> dict[str, float]:
    """collect() of `transitions` in a fresh interpreter importing reflexc from `tree`."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run(
        [sys.executable, "-c", _ONE_RUN, spec, str(transitions), str(seed)],
        env=env,
        cwd=tree,
        check=True,
        capture_output=True,
        text=True,
    )
    got: dict[str, float] = json.loads(out.stdout.strip().splitlines()[-1])
    where = Path(str(got.pop("where"))).resolve()
    if tree.resolve() not in where.parents:  # e.g. an installed reflexc shadowing the checkout
        raise SystemExit(f"the run meant for {tree} imported reflexc from {where}")
    return got


def side_by_side(other: Path, spec: str, transitions: int, seed: int, rounds: int) -> None:
    """This checkout and `other` in turns: transitions per CPU second and CPU µs per tick."""
    print(
        f"{'round':>5}  {'tree':<40}  {'CPU s':>6}  {'per CPU-s':>9}  {'µs/tick (CPU)':>13}  {'µs/tick (wall)':>14}"
    )
    ratios = []
    for k in range(1, rounds + 1):
        figures = {}
        for name, tree in (("other", other), ("this", ROOT)):
            r = one_run(tree, spec, transitions, seed)
            figures[name] = r
            print(
                f"{k:>5}  {str(tree):<40}  {r['cpu']:>6.2f}  {r['n'] / r['cpu']:>9.0f}  "
                f"{r['cpu'] / r['ticks'] * 1e6:>13.1f}  {r['wall'] / r['ticks'] * 1e6:>14.1f}"
            )
        ratio = figures["other"]["cpu"] / figures["this"]["cpu"]
        ratios.append(ratio)
        print(f"{'':>5}  this checkout is {ratio:.2f} times as fast (CPU seconds, same transitions)")
    print(f"ratios: {', '.join(f'{v:.2f}' for v in ratios)}")


def _cpu_seconds() -> float:
    """CPU time of this process and its finished children (the spawned workers, once joined).

    On a shared machine wall-clock rates drop when other work holds a core; CPU seconds per
    transition do not, so the per-core target is judged on them.
    """
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def bare_physics_step(spec: Spec, steps: int) -> float:
    """Seconds per pymunk step of a problem's space, the rover driving forward, nothing else."""
    sim = RoverSim(spec)
    sim.reset(1)
    physics = sim._physics  # noqa: SLF001 - a benchmark may look inside
    start = time.perf_counter()
    for _ in range(steps):
        physics.step(0.3, 0.0, 0.02)
    return (time.perf_counter() - start) / steps


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="specs/rover.rfx")
    ap.add_argument("--transitions", type=int, default=6000, help="per timed run (default 6000)")
    ap.add_argument("--jobs", type=int, nargs="+", default=[1, 2], help="job counts to time (default 1 2)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--profile", type=int, default=2000, help="transitions to profile in-process (0: skip)")
    ap.add_argument("--top", type=int, default=15, help="profile entries to print (default 15)")
    ap.add_argument("--against", type=Path, help="another checkout to time side by side (then nothing else)")
    ap.add_argument("--rounds", type=int, default=3, help="turns of each with --against (default 3)")
    args = ap.parse_args()
    if args.against is not None:
        spec_path = str(Path(args.spec).resolve())
        side_by_side(args.against.resolve(), spec_path, args.transitions, args.seed, args.rounds)
        return 0
    spec = load_spec(args.spec)

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"cores available: {cores}; 1-min load average before the runs: {load:.2f}")
    print(
        f"{'jobs':>4}  {'transitions':>11}  {'wall s':>7}  {'transitions/s':>13}  {'per core/s':>10}  "
        f"{'CPU s':>6}  {'per CPU-s':>9}  target (per CPU-s)"
    )
    ticks = 0
    one_job_seconds = 0.0
    for jobs in args.jobs:
        cpu0 = _cpu_seconds()
        start = time.perf_counter()
        got = collect_parallel(spec, args.transitions, args.seed, jobs)
        seconds = time.perf_counter() - start
        cpu = _cpu_seconds() - cpu0
        rate = len(got) / seconds
        per_core = rate / min(jobs, cores)
        per_cpu = len(got) / cpu
        ok = "met" if per_cpu >= TARGET_PER_CPU_SECOND else "MISSED"
        print(
            f"{jobs:>4}  {len(got):>11}  {seconds:>7.2f}  {rate:>13.0f}  {per_core:>10.0f}  "
            f"{cpu:>6.2f}  {per_cpu:>9.0f}  {ok}"
        )
        if jobs == 1:
            ticks = sum(t.ticks or 0 for t in got)
            one_job_seconds = seconds

    many = [j for j in args.jobs if j > 1]
    if many:
        # One transition per worker: what starting the spawned workers costs on its own.
        cpu0, start = _cpu_seconds(), time.perf_counter()
        collect_parallel(spec, many[0], args.seed, many[0])
        print(
            f"\nstarting {many[0]} spawned workers (1 transition each): "
            f"{time.perf_counter() - start:.2f} s wall, {_cpu_seconds() - cpu0:.2f} CPU s"
        )

    bare = bare_physics_step(spec, 20000)
    print(f"bare pymunk step (space.step, rover driving, no sensors): {bare * 1e6:.1f} us")
    if ticks:
        print(
            f"simulator tick inside collection (physics + per-tick sensor reads), 1 job: "
            f"{one_job_seconds / ticks * 1e6:.1f} us over {ticks} ticks "
            f"({ticks / args.transitions:.1f} ticks per transition)"
        )

    if args.profile:
        profiler = cProfile.Profile()
        profiler.enable()
        for _ in collect(spec, args.profile, args.seed):
            pass
        profiler.disable()
        for key in ("tottime", "cumulative"):
            text = io.StringIO()
            pstats.Stats(profiler, stream=text).sort_stats(key).print_stats(args.top)
            # Paths relative to the repository and site-packages, so the table fits a page.
            body = text.getvalue().replace(sysconfig.get_paths()["purelib"] + os.sep, "")
            body = body.replace(os.getcwd() + os.sep, "")
            # Drop pstats' preamble; keep the table from its column header on.
            print(f"\ncProfile of {args.profile} transitions in one process, top {args.top} by {key}:")
            print(body[body.index("   ncalls") :].rstrip())
    return 0


if __name__ == "__main__":  # spawned workers import this file; only the parent runs the bench
    raise SystemExit(main())
