"""How many movements the emitted controller checks on a robot whose movements end on its time
limit, with and without being told so (Controller.act(readings, ended=...)).

    .venv/bin/python bench/time_limit_checks.py --robot-spec specs/gripper.rfx --fault swapped_rail \\
        --transitions 3000 --seed 1 --problems 20

The knowledge is compiled from `--transitions` random movements of the healthy robot; the
controller then drives `--problems` problems with the fault, through `reflexc evaluate`'s
episode loop, which tells it how each movement ended. "not told" drives the same problems
with a robot that never says.
"""

from __future__ import annotations

import argparse
import sys

from reflexc.pipeline import compile_raw
from reflexc.robots.collect import collect
from reflexc.robots.registry import open_robot
from reflexc.runs.evaluate import ModulePolicy, emitted_controller, run_episode
from reflexc.spec import load_spec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robot-spec", default="specs/gripper.rfx")
    ap.add_argument("--fault", default="swapped_rail")
    ap.add_argument("--transitions", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--problems", type=int, default=20)
    args = ap.parse_args()
    spec = load_spec(args.robot_spec)
    knowledge = compile_raw(spec, list(collect(spec, args.transitions, args.seed)))
    for told in (True, False):
        with emitted_controller(knowledge.network) as module:
            policy = ModulePolicy(module)
            if not told:
                policy.ended = lambda how: None  # type: ignore[method-assign]  # a robot that never says
            sim = open_robot(spec, fault=args.fault)
            solved = sum(run_episode(spec, sim, policy, 1000 + p).solved for p in range(args.problems))
            c = policy.controller
            print(
                f"{'told' if told else 'not told'}: {solved} of {args.problems} solved, {c.checks} movements "
                f"checked, {c.discrepancies} contradicted, needs_relearning {c.needs_relearning}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
