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
"""

from __future__ import annotations

import argparse
import sys
from types import ModuleType

from reflexc.pipeline import compile_raw
from reflexc.robots.collect import TRAIN_STREAM, collect, problem_seed
from reflexc.robots.rover import FAULTS, RoverSim
from reflexc.runs.evaluate import emitted_controller
from reflexc.runs.learn import learn
from reflexc.spec import load_spec
from reflexc.spec.model import Spec

PROBLEM_MIN_CHECKS = 5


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
        drive(args, spec, module)
    return 0


def drive(args: argparse.Namespace, spec: Spec, module: ModuleType) -> None:
    """The module's own Controller on the rover, healthy and with each fault; a row each."""
    print(
        f"RESTART_FRACTION {module.RESTART_FRACTION} of all checks, RELEARN_FRACTION {module.RELEARN_FRACTION}"
        f" per episode; at least {module.MIN_CHECKS} checks"
    )
    print(
        f"{'fault':<14} {'movements':>9} {'checked':>8} {'contradicted':>13} {'share':>6} {'flagged after':>14}"
        f" {'per problem, 10 in a row':>25}"
    )
    for fault in (None, *sorted(FAULTS)):
        sim = RoverSim(spec)
        controller = module.Controller()
        movements = 0
        flagged: str | None = None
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
                    flagged = f"{movements} healthy!" if early else str(movements - since)
                if sim.solved:
                    break
            controller.step(readings)  # the problem's last movement ends
            checks, bad = controller.checks - before[0], controller.discrepancies - before[1]
            if checks >= PROBLEM_MIN_CHECKS:
                shares.append(bad / checks)
        checked, bad = controller.checks, controller.discrepancies
        print(
            f"{fault or 'none':<14} {movements:>9} {checked:>8} {bad:>13} {bad / max(checked, 1):>6.1%}"
            f" {flagged or '-':>14} {rolling_max(shares, 10):>25.1%}",
            flush=True,
        )


if __name__ == "__main__":
    sys.exit(main())
