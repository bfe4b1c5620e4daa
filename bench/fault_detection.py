"""Share of contradicted movements with each robot fault, against the knowledge of a healthy robot.

    .venv/bin/python bench/fault_detection.py --transitions 3000 --seed 1 --problems 8

Compiles knowledge from random movements of the healthy rover, then drives the rover with
that knowledge (through the limit-cycle guard) on the same training problems, healthy and
with each fault of reflexc.sim.FAULTS, and prints how many of the checked movements the
learned outcome table contradicts. A fault is detectable where its share stands clear of
the healthy one and of the spec's restart_fraction.
"""

from __future__ import annotations

import argparse
import sys

from reflexc.logs.jsonl import RawTransition
from reflexc.plan.executor import CycleGuard, Executor
from reflexc.runs.collect import TRAIN_STREAM, collect, problem_seed
from reflexc.runs.learn import compile_raw, contradicted
from reflexc.sim import FAULTS, RoverSim
from reflexc.spec import load_spec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="specs/rover.rfx")
    ap.add_argument("--transitions", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--problems", type=int, default=8)
    ap.add_argument("--steps", type=int, default=150, help="commands per problem at most")
    args = ap.parse_args()
    spec = load_spec(args.spec)
    knowledge = compile_raw(spec, list(collect(spec, args.transitions, args.seed)))
    predictions = knowledge.network.metadata["predictions"]
    assert isinstance(predictions, dict)
    print(f"restart_fraction {spec.parameters['restart_fraction']}")
    print(f"{'fault':<14} {'checked':>8} {'contradicted':>13} {'share':>6}")
    for fault in (None, *sorted(FAULTS)):
        sim = RoverSim(spec)
        sim.set_fault(fault)
        guard = CycleGuard(Executor(knowledge.network))
        checked = bad = 0
        for problem in range(args.problems):
            readings = sim.reset(problem_seed(TRAIN_STREAM, 99, problem))
            guard.reset()
            for step in range(args.steps):
                action = guard(readings)
                if action is None:
                    break
                result = sim.execute(action)
                verdict = contradicted(
                    spec, predictions, RawTransition(0, step, result.before, action, result.after)
                )
                if verdict is not None:
                    checked += 1
                    bad += verdict
                readings = result.after
                if sim.solved:
                    break
        print(f"{fault or 'none':<14} {checked:>8} {bad:>13} {bad / max(checked, 1):>6.1%}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
