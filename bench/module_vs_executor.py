"""The emitted controller.py and the in-memory executor on the same fresh problems, episode by episode.

    .venv/bin/python bench/module_vs_executor.py --controller build/rover --problems 40 --seed 1

Prints how many of the problems gave identical episodes (solved, commands, movements,
reason) and the success rate of each; exits 1 on any difference.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from reflexc.plan.executor import CycleGuard, Executor
from reflexc.plan.store import load_network
from reflexc.runs.evaluate import ModulePolicy, evaluate, load_controller
from reflexc.spec import load_spec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="specs/rover.rfx")
    ap.add_argument("--controller", default="build/rover")
    ap.add_argument("--problems", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    spec = load_spec(args.spec)
    network = load_network((Path(args.controller) / "knowledge.json").read_text())
    policies = {
        "controller.py": ModulePolicy(load_controller(args.controller)),
        "executor": CycleGuard(Executor(network)),
    }
    module, executor = evaluate(spec, policies, args.problems, args.seed)
    same = sum(a == b for a, b in zip(module.episodes, executor.episodes))
    print(f"identical episodes: {same}/{args.problems}")
    print(f"controller.py: {module.success_rate:.1%} solved; executor: {executor.success_rate:.1%} solved")
    return 0 if same == args.problems else 1


if __name__ == "__main__":
    sys.exit(main())
