"""How close to 100% a rover controller can get on these problems: the all-seeing scripted rover
against the learned controller, problem by problem.

    .venv/bin/python bench/ceiling.py --transitions 600 --seeds 1 2 3 4 5 --problems 200 \
        --json docs/data/ceiling.json

For each seed: the scripted rover of reflexc.runs.baselines (it sees every obstacle and
drives the same rover through the same high-level actions) and the emitted controller that
`reflexc learn --strategy directed --transitions T --random-first 400 --round-size 100`
writes, on the same fresh problems (`reflexc evaluate --seed S`). Printed per seed: how many
each solved, which problems each failed and why, and which failures they share. A problem
the scripted rover fails too is one where the designer-given path planner (PP) leads into a
gap the rover cannot drive through; no learned controller that uses PP is likely to solve it.

    .venv/bin/python bench/ceiling.py --scripted-only --seeds 1 2 3 4 5 --problems 200 --jobs 2 \
        --json docs/data/ceiling_scripted.json

measures the scripted rover alone (no learning; one process per seed), with its mean commands
and movements per solved problem.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from reflexc.robots.rover import RoverSim
from reflexc.robots.rover.reference import oracle_policy
from reflexc.runs.curve import eval_seeds
from reflexc.runs.evaluate import MAX_COMMANDS, Episode, ModulePolicy, emitted_controller, run_episode
from reflexc.runs.learn import learn
from reflexc.runs.render import render_side_by_side
from reflexc.spec import load_spec
from reflexc.spec.model import Spec


def failures(episodes: list[Episode]) -> dict[int, str]:
    return {i: e.reason for i, e in enumerate(episodes) if not e.solved}


def scripted_row(spec_path: str, seed: int, problems: int, max_commands: int) -> dict[str, object]:
    """The scripted rover on one seed's evaluation problems: what it failed and why, and its cost."""
    spec = load_spec(spec_path)
    settings = dict(spec.simulator.settings) if spec.simulator is not None else {}
    sim = RoverSim(spec, settings)
    policy = oracle_policy(spec, sim)
    episodes = [run_episode(spec, sim, policy, s, max_commands) for s in eval_seeds(seed, problems)]
    solved = [e for e in episodes if e.solved]
    n = max(len(solved), 1)
    return {
        "seed": seed,
        "problems": problems,
        "scripted_failed": {str(k): v for k, v in failures(episodes).items()},
        "mean_commands": round(sum(e.commands for e in solved) / n, 2),
        "mean_movements": round(sum(e.movements for e in solved) / n, 2),
    }


def scripted_only(args: argparse.Namespace) -> int:
    """The scripted rover alone on every seed, one process per seed (`--jobs` at once)."""
    print(f"{'seed':>4} {'scripted':>9} {'commands':>9} {'movements':>10}  failures (problem: reason)")
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = [
            pool.submit(scripted_row, args.spec, seed, args.problems, args.max_commands)
            for seed in args.seeds
        ]
        rows = []
        for future in futures:
            row = future.result()
            failed = row["scripted_failed"]
            assert isinstance(failed, dict)
            n = args.problems
            print(
                f"{row['seed']:>4} {n - len(failed):>5}/{n} {row['mean_commands']:>9} "
                f"{row['mean_movements']:>10}  {failed}",
                flush=True,
            )
            rows.append(row)
    if args.json:
        command = "bench/ceiling.py --scripted-only " + " ".join(
            [
                f"--seeds {' '.join(map(str, args.seeds))}",
                f"--problems {args.problems}",
                f"--jobs {args.jobs}",
            ]
            + ([f"--max-commands {args.max_commands}"] if args.max_commands != MAX_COMMANDS else [])
            + [f"--json {args.json}"]
        )
        data = {"command": f".venv/bin/python {command}", "rows": rows}
        Path(args.json).write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    return 0


def draw(spec: Spec, settings: dict[str, object], which: list[str], output: str, max_commands: int) -> int:
    """The scripted rover's episodes on the named problems, side by side."""
    panels = []
    for item in which:
        seed_text, _, index_text = item.partition(":")
        if not (seed_text.isdigit() and index_text.isdigit()):
            print(f"--draw {item}: expected SEED:PROBLEM, two whole numbers such as 3:2", file=sys.stderr)
            return 2
        seed, index = int(seed_text), int(index_text)
        sim = RoverSim(spec, settings)
        episode = run_episode(
            spec, sim, oracle_policy(spec, sim), eval_seeds(seed, index + 1)[index], max_commands
        )
        title = f"seed {seed} #{index}: " + ("solved" if episode.solved else f"not solved ({episode.reason})")
        panels.append((sim.problem, list(sim.trajectory), list(sim.marks), title))
    print(f"wrote {render_side_by_side(panels, output)}")
    return 0


def retry(
    spec: Spec, settings: dict[str, object], path: str, transitions: int, seeds: list[int], max_commands: int
) -> int:
    """The problems a ceiling run's scripted rover and learned controller both failed, under
    controllers learned from other seeds: is any of them solvable by a learned controller?"""
    rows = json.loads(Path(path).read_text(encoding="utf-8"))
    hard = [(row["seed"], index, row["problems"]) for row in rows for index in row["both_failed"]]
    print(f"{len(hard)} problems: " + " ".join(f"{s}#{i}" for s, i, _ in hard))
    for seed in seeds:
        _, knowledge, _ = learn(
            spec, transitions, seed, random_first=400, round_size=100, strategy="directed"
        )
        with emitted_controller(knowledge.network) as module:
            policy = ModulePolicy(module)
            solved = []
            for problem_seed_, index, problems in hard:
                episode = run_episode(
                    spec,
                    RoverSim(spec, settings),
                    policy,
                    eval_seeds(problem_seed_, problems)[index],
                    max_commands,
                )
                if episode.solved:
                    solved.append(f"{problem_seed_}#{index}")
        print(
            f"learned from {transitions} transitions, seed {seed}: solves {' '.join(solved) or 'none'}",
            flush=True,
        )
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="specs/rover.rfx")
    ap.add_argument("--transitions", type=int, default=600)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--problems", type=int, default=200)
    ap.add_argument("--max-commands", type=int, default=MAX_COMMANDS, help="commands per problem at most")
    ap.add_argument("--json", help="write the rows to this JSON file")
    ap.add_argument(
        "--draw",
        nargs="+",
        metavar="SEED:PROBLEM",
        help="instead, draw the scripted rover on these problems (problem P of `reflexc evaluate --seed S`)",
    )
    ap.add_argument(
        "-o", "--output", default="scripted_failures.png", help="--draw: the picture (.png or .svg)"
    )
    ap.add_argument(
        "--retry",
        metavar="CEILING_JSON",
        help="instead, run controllers learned with --transitions on --seeds on the problems both failed there",
    )
    ap.add_argument(
        "--scripted-only", action="store_true", help="instead, measure the scripted rover alone (no learning)"
    )
    ap.add_argument("--jobs", type=int, default=1, help="--scripted-only: processes, one seed each")
    args = ap.parse_args()
    if args.scripted_only:
        return scripted_only(args)
    spec = load_spec(args.spec)
    settings = dict(spec.simulator.settings) if spec.simulator is not None else {}
    if args.draw:
        return draw(spec, settings, args.draw, args.output, args.max_commands)
    if args.retry:
        return retry(spec, settings, args.retry, args.transitions, args.seeds, args.max_commands)
    rows = []
    print(f"{'seed':>4} {'scripted':>9} {'learned':>8} {'both failed':>12}  failures (problem: reason)")
    for seed in args.seeds:
        problems = eval_seeds(seed, args.problems)
        sim = RoverSim(spec, settings)
        scripted = oracle_policy(spec, sim)
        oracle = failures([run_episode(spec, sim, scripted, s, args.max_commands) for s in problems])
        _, knowledge, _ = learn(
            spec, args.transitions, seed, random_first=400, round_size=100, strategy="directed"
        )
        with emitted_controller(knowledge.network) as module:
            policy = ModulePolicy(module)
            sim = RoverSim(spec, settings)
            learned = failures([run_episode(spec, sim, policy, s, args.max_commands) for s in problems])
        both = sorted(set(oracle) & set(learned))
        n = args.problems
        print(
            f"{seed:>4} {n - len(oracle):>5}/{n} {n - len(learned):>4}/{n} {len(both):>12}  "
            f"scripted {oracle}; learned {learned}",
            flush=True,
        )
        rows.append(
            {
                "seed": seed,
                "problems": n,
                "transitions": args.transitions,
                "scripted_failed": {str(k): v for k, v in oracle.items()},
                "learned_failed": {str(k): v for k, v in learned.items()},
                "both_failed": both,
            }
        )
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
