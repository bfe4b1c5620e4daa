"""Other escapes from limit cycles than the spec's one action, on the same knowledge (measured, not adopted).

    .venv/bin/python bench/escape_sequences.py --transitions 600 --problems 200 \
        --escapes TL TL+MB MB+TL --seeds 1 2 3 4 5

The emitted Controller.act (and reflexc.plan.executor.CycleGuard) issues the spec's
`cycle_escape` action `cycle_escape_moves` times whenever a limit cycle repeats. An escape
written `A+B` here issues A at a problem's first cycle, B at its second, A at its third and
so on. Knowledge from `reflexc learn --strategy directed --random-first 400 --round-size 100`;
the in-memory network (the same decisions as the emitted module, tests/test_emit_*) on the
fresh problems of `reflexc evaluate --seed S`. Printed: problems solved per escape.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence

from reflexc.plan.executor import CycleGuard, Executor
from reflexc.robots.rover import RoverSim
from reflexc.runs.curve import eval_seeds
from reflexc.runs.evaluate import run_episode
from reflexc.runs.learn import learn
from reflexc.spec import load_spec


class RotatingEscape(CycleGuard):
    """CycleGuard whose escape action is the next of `escapes` at each cycle of a problem."""

    def __init__(self, executor: Executor, escapes: Sequence[str]):
        self.escapes = list(escapes)
        self.found = 0  # cycles in this problem
        super().__init__(executor)

    def reset(self) -> None:
        super().reset()
        self.found = 0

    def __call__(self, readings: Mapping[str, float]) -> str | None:
        # The escape of the latest cycle (moves of it may still be due), or the first one.
        self.escape = self.escapes[max(self.found - 1, 0) % len(self.escapes)]
        cycles = self.cycles
        action = super().__call__(readings)
        self.found += self.cycles - cycles
        return action


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="specs/rover.rfx")
    ap.add_argument("--transitions", type=int, default=600)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--problems", type=int, default=200)
    ap.add_argument("--escapes", nargs="+", default=["TL", "TL+MB", "MB+TL"])
    args = ap.parse_args()
    spec = load_spec(args.spec)
    unknown = {a for e in args.escapes for a in e.split("+")} - set(spec.action_names)
    if unknown:
        ap.error(
            f"--escapes: {', '.join(sorted(unknown))} not among the spec's actions {', '.join(spec.action_names)}"
        )
    print("seed " + " ".join(f"{e:>8}" for e in args.escapes))
    for seed in args.seeds:
        _, knowledge, _ = learn(
            spec, args.transitions, seed, random_first=400, round_size=100, strategy="directed"
        )
        executor = Executor(knowledge.network)
        row = []
        for escape in args.escapes:
            guard = RotatingEscape(executor, escape.split("+"))
            sim = RoverSim(spec)
            solved = sum(run_episode(spec, sim, guard, s).solved for s in eval_seeds(seed, args.problems))
            row.append(f"{solved:>4}/{args.problems}")
        print(f"{seed:>4} " + " ".join(f"{r:>8}" for r in row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
