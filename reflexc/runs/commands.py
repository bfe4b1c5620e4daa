"""Simulator-tooling commands for the CLI: `render-run`, and the log writer behind `collect --jobs`."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

from reflexc.errors import ReflexcError
from reflexc.logs.jsonl import AtomicWriter, RawTransition, header, transition_line
from reflexc.runs.collect import EVAL_STREAM, CollectStats, collect, problem_seed
from reflexc.runs.parallel import PROGRESS_EVERY, Progress, collect_parallel
from reflexc.spec.model import Spec


def count(stats: CollectStats, goal_sensors: tuple[str, ...], t: RawTransition) -> None:
    """Add one transition to `stats` the way `collect` counts (problems by new episode numbers)."""
    if stats.transitions == 0 or t.step == 0:
        stats.problems += 1
    stats.transitions += 1
    stats.solved += t.solved
    for name in goal_sensors:
        if t.after[name] != t.before[name]:
            per = stats.goal_values.setdefault(name, {})
            key = str(int(t.after[name]))
            per[key] = per.get(key, 0) + 1


def write_log(
    spec: Spec,
    path: str | os.PathLike[str],
    transitions: int,
    seed: int,
    jobs: int = 1,
    progress: Progress | None = None,
) -> CollectStats:
    """Collect with `jobs` processes and write header + transitions to `path` whole or not at all.

    jobs=1 streams `collect` straight into the file (the same bytes `reflexc collect` writes);
    more jobs collect in memory with `collect_parallel`, then write. Any exception, Ctrl-C
    included, leaves no file (and no temp file) behind and propagates to the caller.
    `progress(done, total)` is called every PROGRESS_EVERY transitions and at the end.
    """
    goal_sensors = tuple(s.name for s in spec.sensors if s.goal)
    stats = CollectStats()
    with AtomicWriter(path) as handle:
        handle.write(json.dumps(header(spec)) + "\n")
        if jobs == 1:
            # Streaming keeps memory flat for long single-process runs.
            source = collect(spec, transitions, seed)
        else:
            source = iter(collect_parallel(spec, transitions, seed, jobs, progress))
        for t in source:
            handle.write(transition_line(t) + "\n")
            count(stats, goal_sensors, t)
            if jobs == 1 and progress is not None and stats.transitions % PROGRESS_EVERY == 0:
                progress(stats.transitions, transitions)
    if jobs == 1 and progress is not None and stats.transitions % PROGRESS_EVERY:
        progress(stats.transitions, transitions)
    return stats


# ---- render-run ---------------------------------------------------------------------------------


def _controller_policy(spec: Spec, directory: str) -> tuple[Any, str]:
    from reflexc.runs.evaluate import load_controller

    module = load_controller(directory)
    decide = getattr(module, "decide", None)
    sensors = getattr(module, "SENSORS", None)
    if decide is None or sensors is None:
        raise ReflexcError(f"{directory}: not a reflexc controller module (no SENSORS or decide)")
    if tuple(sensors) != spec.sensor_names:
        raise ReflexcError(
            f"{directory}: the controller reads sensors {', '.join(sensors)}, but the spec declares "
            f"{', '.join(spec.sensor_names)}; compile it from this spec"
        )
    return decide, "learned controller"


def cmd_render_run(args: argparse.Namespace) -> int:
    """Draw one episode of an emitted controller (or a random one) on a fresh problem."""
    from reflexc.runs.evaluate import random_policy
    from reflexc.sim.render import FORMATS, outcome_text, record_episode, render_episode
    from reflexc.spec import load_spec

    out = Path(args.output)
    if out.suffix.lower() not in FORMATS:
        raise ReflexcError(f"{out}: -o must name a .svg or .png file")
    if args.problem < 0:
        raise ReflexcError(f"--problem must be 0 or more, not {args.problem}")
    spec = load_spec(args.spec)
    if args.random:
        policy, who = random_policy(spec, args.seed), "uniformly random controller"
    else:
        policy, who = _controller_policy(spec, args.controller)
    # The problem `reflexc evaluate --seed S` runs as its problem number --problem.
    seed = problem_seed(EVAL_STREAM, args.seed, args.problem)
    problem, trajectory, marks, episode = record_episode(spec, policy, seed)
    outcome = outcome_text(episode)
    render_episode(
        problem, trajectory, marks, out, title=f"{spec.name}, {who}, problem {args.problem}: {outcome}"
    )
    print(f"{who} on problem {args.problem} (evaluation seed {args.seed}): {outcome}")
    print(f"wrote {out}")
    return 0


def add_commands(sub: Any) -> None:
    """Register this module's commands on the `reflexc` subparsers object."""
    p = sub.add_parser(
        "render-run",
        help="draw one episode of a compiled controller (or a random one) as SVG or PNG",
        description=(
            "Run a controller on one fresh problem and draw it as in the paper's Figs. 15-16: "
            "known and unknown obstacles, touch marks, planned paths, the trajectory."
        ),
    )
    p.add_argument("spec", help="the .rfx spec file")
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--controller", metavar="DIR", help="directory holding controller.py (or the file)")
    who.add_argument("--random", action="store_true", help="a uniformly random controller instead")
    p.add_argument(
        "--seed",
        type=int,
        default=1,
        help="evaluation seed: the problems are those of `reflexc evaluate --seed S` (default 1)",
    )
    p.add_argument("--problem", type=int, default=0, help="which of those problems, from 0 (default 0)")
    p.add_argument("-o", "--output", required=True, help="picture to write (.svg or .png)")
    p.set_defaults(func=cmd_render_run)
