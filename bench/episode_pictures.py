"""Episode pictures in the style of the paper's Fig. 16: one problem, little data against much.

    .venv/bin/python bench/episode_pictures.py --sizes 500 3000 --seed 1 --problem 0 -o docs/img/fig16.svg

Compiles a controller from the first N random transitions for each size, emits it, and draws
the same fresh problem (problem P of `reflexc evaluate --seed S`) under each, side by side.
"""

from __future__ import annotations

import argparse
import sys

from reflexc.logs.jsonl import quantize_transition
from reflexc.pipeline import compile_records
from reflexc.robots.collect import EVAL_STREAM, collect, problem_seed
from reflexc.runs.evaluate import ModulePolicy, emitted_controller
from reflexc.runs.render import record_episode, render_side_by_side
from reflexc.spec import load_spec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="specs/rover.rfx")
    ap.add_argument("--sizes", type=int, nargs="+", default=[500, 3000])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--problem", type=int, default=0)
    ap.add_argument("-o", "--output", default="docs/img/fig16.svg")
    args = ap.parse_args()
    spec = load_spec(args.spec)
    sensors = spec.sensors_ir()
    raw = list(collect(spec, max(args.sizes), args.seed))
    panels = []
    for size in args.sizes:
        knowledge = compile_records(spec, [quantize_transition(sensors, t) for t in raw[:size]])
        with emitted_controller(knowledge.network) as module:
            policy = ModulePolicy(module)
            problem, trajectory, marks, episode = record_episode(
                spec, policy, problem_seed(EVAL_STREAM, args.seed, args.problem)
            )
        outcome = (
            f"solved in {episode.commands} commands" if episode.solved else f"not solved ({episode.reason})"
        )
        print(f"{size} transitions: {outcome}")
        panels.append((problem, trajectory, marks, f"{size} transitions: {outcome}"))
    print(f"wrote {render_side_by_side(panels, args.output)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
