"""What a robot with a fault can learn when it has the fault from the first movement.

    .venv/bin/python bench/fault_ceiling.py --faults dead_touch swap_turns --seeds 1 2 3 \
        --checkpoints 1000 2000 3000 --json docs/data/fault_ceiling.json

`reflexc learn` (the directed strategy: 400 random movements, rounds of 100) runs on a rover
that has the fault (reflexc.robots.rover.FAULTS) from the start; at each checkpoint the emitted
controller is run on 40 fresh problems with the same fault. This is the most that
re-learning after a restart can give back: after a fault is noticed, the loop discards its
data and learns again from nothing on the faulty robot, which is this run.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from reflexc.plan.network import Knowledge
from reflexc.robots.rover import FAULTS
from reflexc.runs.curve import eval_seeds, learned_score
from reflexc.runs.learn import learn
from reflexc.spec import load_spec
from reflexc.spec.model import Spec


def learn_with_fault(
    spec: Spec, fault: str, seed: int, checkpoints: list[int], problems: int
) -> list[dict[str, object]]:
    """One learning run on the faulty rover, scored at the first compilation at or past each checkpoint."""
    seeds = eval_seeds(seed, problems)
    pending = sorted(checkpoints)
    rows: list[dict[str, object]] = []

    def checkpoint(spent: int, knowledge: Knowledge) -> None:
        if not pending or spent < pending[0]:
            return  # (a restart can shift the rounds, so checkpoints are not exact multiples)
        while pending and pending[0] <= spent:
            pending.pop(0)
        s = learned_score(spec, knowledge, seeds, fault=fault)
        print(
            f"{fault:<14} {seed:>4} {spent:>11} {s.solved / s.problems:>8.0%} {s.mean_movements:>9.1f}",
            flush=True,
        )
        rows.append(
            {
                "fault": fault,
                "seed": seed,
                "transitions": spent,
                "solved": s.solved,
                "problems": s.problems,
                "mean_movements": round(s.mean_movements, 2),
                # Fewer than `transitions` after a restart: the data the check discarded are gone.
                "learned_from": knowledge.transitions,
            }
        )

    _, _, rounds = learn(
        spec,
        max(checkpoints),
        seed,
        random_first=400,
        round_size=100,
        strategy="directed",
        fault=fault,
        fault_at=0,
        on_knowledge=checkpoint,
    )
    for r in rounds:
        if "restart" in r.event:
            print(f"{fault:<14} {seed:>4} {r.event}", flush=True)
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="specs/rover.rfx")
    ap.add_argument("--faults", nargs="+", default=sorted(FAULTS), choices=sorted(FAULTS))
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--checkpoints", type=int, nargs="+", default=[1000, 2000, 3000])
    ap.add_argument("--problems", type=int, default=40)
    ap.add_argument("--json", help="write the rows to this JSON file")
    args = ap.parse_args()
    spec = load_spec(args.spec)
    rows: list[dict[str, object]] = []
    print(f"{'fault':<14} {'seed':>4} {'transitions':>11} {'success':>8} {'movements':>9}")
    for fault in args.faults:
        for seed in args.seeds:
            rows += learn_with_fault(spec, fault, seed, args.checkpoints, args.problems)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
