"""Share of contradicted movements with each robot fault, against the knowledge of a healthy robot.

    .venv/bin/python bench/fault_detection.py --transitions 3000 --seed 1 --problems 8

Compiles knowledge from random movements of the healthy rover, emits its controller.py,
then drives the rover with that module's own `Controller.act` on the same training problems,
healthy and with each fault of reflexc.robots.rover.FAULTS. It prints the Controller's own counts
(`checks`, `discrepancies`) and after how many movements its `needs_relearning` first held.
A fault is detectable where its share stands clear of the healthy one and of the spec's
restart_fraction.

`--strategy directed` takes the knowledge from `reflexc learn` instead (its defaults: 400
random movements, directed rounds of 100, then the calibration that sets the module's
per-episode RELEARN_FRACTION, docs/reference/controller.md). The Controller is reset() at every
problem, so each problem is one episode. The last column averages per problem: each
problem's own share (problems with at least 5 checks), the largest mean over 10 problems in
a row. Contradictions come in bursts within a problem (one obstacle, one limit cycle); a
fault shows in every problem.

`--json FILE` merges the run's figures into FILE (docs/data/fault_detection_*.json), in the
form of its mode: with `--healthy-first`, one row per seed (flagged after the fault, and
whether it was flagged before); with `--strategy directed`, one row per (transitions,
seed); else one row per fault. A row of the same run is replaced; the rest are kept.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from reflexc.files import write_text_atomic
from reflexc.pipeline import compile_raw
from reflexc.robots.collect import TRAIN_STREAM, collect, problem_seed
from reflexc.robots.rover import FAULTS, RoverSim
from reflexc.runs.evaluate import emitted_controller
from reflexc.runs.learn import learn
from reflexc.spec import load_spec
from reflexc.spec.model import Spec

PROBLEM_MIN_CHECKS = 5


@dataclass(frozen=True)
class Run:
    """One fault's drive: the module's own counts and when it first asked to re-learn."""

    fault: str  # "none": the healthy rover
    movements: int
    checked: int
    contradicted: int
    flagged: int | None  # movements (after the fault, with --healthy-first) until needs_relearning held
    early: bool  # it held before the fault was applied (--healthy-first)
    share_10: float  # the largest mean share per problem over 10 problems in a row


def rolling_max(values: list[float], n: int) -> float:
    """The largest mean of `n` consecutive values (of all of them when fewer)."""
    if len(values) <= n:
        return sum(values) / len(values) if values else 0.0
    return max(sum(values[i : i + n]) / n for i in range(len(values) - n + 1))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="specs/rover.rfx")
    ap.add_argument("--transitions", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument(
        "--strategy", choices=["random", "directed"], default="random", help="how the knowledge was learned"
    )
    ap.add_argument("--problems", type=int, default=8)
    ap.add_argument("--steps", type=int, default=150, help="commands per problem at most")
    ap.add_argument("--json", metavar="FILE", help="merge the figures into FILE (see above)")
    ap.add_argument(
        "--healthy-first",
        type=int,
        default=0,
        metavar="P",
        help="the first P problems on the healthy rover, the fault from then on; 'flagged after' counts from the fault",
    )
    args = ap.parse_args()
    spec = load_spec(args.spec)
    if args.strategy == "random":
        knowledge = compile_raw(spec, list(collect(spec, args.transitions, args.seed)))
    else:
        _, knowledge, _ = learn(
            spec, args.transitions, args.seed, random_first=400, round_size=100, strategy="directed"
        )
    with emitted_controller(knowledge.network) as module:
        runs = drive(args, spec, module)
        relearn = module.RELEARN_FRACTION  # None: knowledge from compile, no calibration
    if args.json:
        merge(Path(args.json), args, runs, relearn)
    return 0


def merge(path: Path, args: argparse.Namespace, runs: list[Run], relearn: float | None) -> None:
    """The run's row (or rows) into the file at `path`, replacing those of the same run."""
    doc: dict[str, Any] = json.loads(path.read_text(encoding="utf-8")) if path.exists() else {"rows": []}
    rows: list[dict[str, Any]]
    same: tuple[str, ...]
    if args.healthy_first:
        doc.update(transitions=args.transitions, healthy_first=args.healthy_first)
        faulty = [r for r in runs if r.fault != "none"]
        rows = [
            {
                "seed": args.seed,
                "alarm_before_fault": any(r.early for r in runs),
                "flagged_after_fault": {r.fault: None if r.early else r.flagged for r in faulty},
            }
        ]
        same = ("seed",)
    elif args.strategy == "directed":
        row: dict[str, Any] = {
            "transitions": args.transitions,
            "seed": args.seed,
            "relearn_fraction": relearn,
            "flagged_after": {("healthy" if r.fault == "none" else r.fault): r.flagged for r in runs},
        }
        missed = {r.fault: round(r.share_10, 3) for r in runs if r.fault != "none" and r.flagged is None}
        if missed:
            row["missed_episode_share"] = missed
        rows = [row]
        same = ("transitions", "seed")
    else:
        rows = [
            {
                "fault": r.fault,
                "movements": r.movements,
                "checked": r.checked,
                "contradicted": r.contradicted,
                "needs_relearning_after": r.flagged,
                "episode_share_10": round(r.share_10, 3),
            }
            for r in runs
        ]
        same = ("fault",)
    keys = {tuple(row[k] for k in same) for row in rows}
    kept = [row for row in doc["rows"] if tuple(row.get(k) for k in same) not in keys]
    doc["rows"] = kept + rows
    write_text_atomic(path, json.dumps(doc, indent=1) + "\n")


def drive(args: argparse.Namespace, spec: Spec, module: ModuleType) -> list[Run]:
    """The module's own Controller on the rover, healthy and with each fault; a row each."""
    print(
        f"RESTART_FRACTION {module.RESTART_FRACTION} of all checks, RELEARN_FRACTION {module.RELEARN_FRACTION}"
        f" per episode; at least {module.MIN_CHECKS} checks"
    )
    print(
        f"{'fault':<14} {'movements':>9} {'checked':>8} {'contradicted':>13} {'share':>6} {'flagged after':>14}"
        f" {'per problem, 10 in a row':>25}"
    )
    runs = []
    for fault in (None, *sorted(FAULTS)):
        sim = RoverSim(spec)
        controller = module.Controller()
        movements = 0
        flagged: int | None = None  # movements (after the fault) until needs_relearning first held
        early = False
        since = 0  # movements when the fault was applied
        shares: list[float] = []  # per problem with at least PROBLEM_MIN_CHECKS checks
        for problem in range(args.problems):
            if problem == args.healthy_first:
                sim.set_fault(fault)
                since = movements
            before = (controller.checks, controller.discrepancies)
            readings = sim.reset(problem_seed(TRAIN_STREAM, 99, problem))
            controller.reset()
            for _ in range(args.steps):
                action = controller.act(readings)
                if action is None:
                    break
                readings = sim.execute(action).after
                movements += action in ("TL", "TR", "MF", "MB")
                if flagged is None and controller.needs_relearning:
                    early = problem < args.healthy_first  # before the fault: a false alarm
                    flagged = movements if early else movements - since
                if sim.solved:
                    break
            controller.step(readings)  # the problem's last movement ends
            checks, bad = controller.checks - before[0], controller.discrepancies - before[1]
            if checks >= PROBLEM_MIN_CHECKS:
                shares.append(bad / checks)
        checked, bad = controller.checks, controller.discrepancies
        print(
            f"{fault or 'none':<14} {movements:>9} {checked:>8} {bad:>13} {bad / max(checked, 1):>6.1%}"
            f" {'-' if flagged is None else f'{flagged} healthy!' if early else flagged:>14}"
            f" {rolling_max(shares, 10):>25.1%}",
            flush=True,
        )
        runs.append(Run(fault or "none", movements, checked, bad, flagged, early, rolling_max(shares, 10)))
    return runs


if __name__ == "__main__":
    sys.exit(main())
