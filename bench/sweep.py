"""Success of learned controllers against training size: collect -> compile -> evaluate, per seed.

    .venv/bin/python bench/sweep.py --sizes 1000 3000 10000 --seeds 1 2 3 --problems 40

Each row: transitions, seed, whether the chain is complete, layers, and the emitted
controller's success rate, mean commands and mean movements per solved problem on fresh
problems, with a uniformly random controller on the same problems for reference. The seeds
run in parallel on a local process pool (`--jobs`), or on Ray (`--executor ray --address
ADDR`); the rows are the same either way.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from reflexc.logs.jsonl import quantize_transition
from reflexc.pipeline import compile_records
from reflexc.robots.collect import collect
from reflexc.robots.executors import EXECUTORS, make_executor
from reflexc.runs import STRATEGIES
from reflexc.runs.evaluate import ModulePolicy, emitted_controller, evaluate, random_policy
from reflexc.runs.learn import learn
from reflexc.spec import load_spec
from reflexc.spec.model import Spec


def run_seed(spec: Spec, options: dict[str, Any], seed: int) -> list[tuple[dict[str, Any], str]]:
    """Every size of one seed: its rows and their printed lines (a job for any process)."""
    args = argparse.Namespace(**options)
    sensors = spec.sensors_ir()
    out = []
    raw = list(collect(spec, max(args.sizes), seed)) if args.mode == "random" else []
    for size in args.sizes:
        start = time.perf_counter()
        if args.mode == "random":
            records = [quantize_transition(sensors, t) for t in raw[:size]]
            knowledge = compile_records(spec, records)
        else:
            _, knowledge, _ = learn(
                spec,
                size,
                seed,
                args.random_first,
                args.round_size,
                args.explore,
                strategy=args.strategy,
            )
        with emitted_controller(knowledge.network) as module:
            policies = {"learned": ModulePolicy(module)}
            if args.random:
                policies["random"] = random_policy(spec, seed)
            summaries = evaluate(spec, policies, args.problems, seed)
        learned = summaries[0]
        row = {
            "transitions": size,
            "seed": seed,
            "complete": knowledge.chain.complete,
            "layers": len(knowledge.network.layers),
            "success": learned.success_rate,
            "commands": learned.mean_commands,
            "movements": learned.mean_movements,
            "failures": {
                r: sum(1 for e in learned.episodes if e.reason == r) for r in ("budget", "stuck", "no action")
            },
        }
        if args.random:
            row["random_success"] = summaries[1].success_rate
        extra = f" {summaries[1].success_rate:.0%}" if args.random else ""
        line = (
            f"{size:>11} {seed:>4} {str(row['complete']):>8} {row['layers']:>6} {learned.success_rate:>7.0%} "
            f"{learned.mean_commands:>8.1f} {learned.mean_movements:>9.1f}{extra} {time.perf_counter() - start:.1f}"
        )
        out.append((row, line))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="specs/rover.rfx")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 3000, 10000])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--problems", type=int, default=40)
    ap.add_argument("--generalizer", default=None, help="override the spec's generalizer")
    ap.add_argument("--random", action="store_true", help="also evaluate a uniformly random controller")
    ap.add_argument("--json", help="write rows to this JSON file")
    ap.add_argument(
        "--mode",
        choices=("random", "learn"),
        default="random",
        help="random: the paper's random movements only; learn: the loop of reflexc.runs.learn",
    )
    ap.add_argument("--explore", type=float, default=0.2, help="learn mode: share of random commands")
    ap.add_argument("--random-first", type=int, default=1000, help="learn mode: random transitions first")
    ap.add_argument("--round-size", type=int, default=500, help="learn mode: transitions per round")
    ap.add_argument(
        "--strategy", choices=sorted(STRATEGIES), default="loop", help="learn mode: how to explore"
    )
    ap.add_argument("--jobs", type=int, default=None, help="seeds run at once (default every core)")
    ap.add_argument(
        "--executor", choices=EXECUTORS, default="local", help="where the seeds run (default local)"
    )
    ap.add_argument("--address", help="with --executor ray: the cluster to join")
    args = ap.parse_args()
    spec = load_spec(args.spec)
    if args.generalizer:
        from dataclasses import replace

        from reflexc.spec.model import Parameters

        values = dict(spec.parameters.values)
        values["generalizer"] = args.generalizer
        spec = replace(spec, parameters=Parameters(values))
    rows = []
    print("transitions seed complete layers success commands movements [random success] seconds")
    executor = make_executor(args.executor, args.jobs, args.address)
    try:
        # One job per seed (its sizes share one collection), on the executor; rows in seed order.
        for done in executor.map(run_seed, [(spec, vars(args), seed) for seed in args.seeds]):
            for row, line in done:
                rows.append(row)
                print(line, flush=True)
    finally:
        executor.close()
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":  # spawned workers import this file; only the parent runs the sweep
    sys.exit(main())
