"""The evaluation commands: `evaluate` (a controller against a random one, or the learning curve of
Fig. 14) and `render-run` (one episode drawn)."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rich.console import Console
from rich.table import Table

from reflexc.cli.console import console, progress_bar
from reflexc.cli.console import out as stdout
from reflexc.cli.options import add_robot_options
from reflexc.cli.progress import stage
from reflexc.errors import ReflexcError
from reflexc.files import write_text_atomic
from reflexc.runs import MODES
from reflexc.spec import load_spec
from reflexc.spec.model import Spec

# What runs a robot is imported where it is used, so that `reflexc compile` and `--help` work
# without the extras the simulator and the plots need (reflexc.errors.need_extra).
if TYPE_CHECKING:
    from reflexc.runs.curve import Checkpoint, CurveSettings
    from reflexc.runs.evaluate import Summary

EXIT_INTERRUPTED = 130


def add_curve_arguments(parser: argparse.ArgumentParser) -> None:
    """The curve's options; `--problems` and `--seed` are the evaluation parser's own."""
    parser.add_argument(
        "--every",
        type=int,
        default=10,
        help="training problems between checkpoints (default 10, as the paper)",
    )
    parser.add_argument("--max-problems", type=int, default=60, help="training problems in all (default 60)")
    parser.add_argument(
        "--mode",
        choices=MODES,
        default="random",
        help="how training moves: random movements only, or the learning loop (default random)",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=None,
        help=(
            "processes: evaluating checkpoints of the curve (default 1), or running a controller's "
            "problems (default every core); figures do not depend on it"
        ),
    )
    parser.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help="where a controller's problems run: a local process pool (default) or Ray",
    )
    parser.add_argument(
        "--address",
        help="with --executor ray: the cluster to join (e.g. ray://head:10001, or auto); default a local Ray",
    )
    parser.add_argument("--resume", metavar="FILE", help="a curve.json written before: keep its checkpoints")
    parser.add_argument(
        "--out", metavar="DIR", default="build/curve", help="output directory (default build/curve)"
    )
    try:
        parser.add_argument("--json", action="store_true", help="print the curve as JSON on stdout")
    except argparse.ArgumentError:
        pass  # the parser has its own --json already (reflexc evaluate does); the curve uses it


def _write(out: Path, settings: CurveSettings, checkpoints: Sequence[Checkpoint]) -> None:
    """All three files, each atomically: an interrupt leaves the last finished checkpoint's."""
    from reflexc.runs.curve import curve_csv, curve_json, plot_curve

    write_text_atomic(out / "curve.json", curve_json(settings, checkpoints))
    write_text_atomic(out / "curve.csv", curve_csv(checkpoints))
    plot_curve(
        checkpoints,
        out / "curve.png",
        title=f"{settings.spec}: seed {settings.seed}, {settings.mode} training",
    )


def _pct(c: Checkpoint, name: str) -> str:
    return f"{c.score(name).success_rate:.0%}"


def _moves(c: Checkpoint, name: str) -> str:
    s = c.score(name)
    return f"{s.mean_movements:.1f}" if s.solved else "-"


def curve_table(checkpoints: Sequence[Checkpoint], problems: int) -> Table:
    table = Table(title=f"learning curve: success on {problems} problems / movements per solved problem")
    for col in (
        "problems",
        "transitions",
        "chain",
        "learned",
        "random",
        "scripted (true state)",
        "Q-learning",
    ):
        table.add_column(col, justify="right")
    for c in checkpoints:
        cells = [f"{_pct(c, n)} / {_moves(c, n)}" for n in ("learned", "random", "oracle", "qlearning")]
        table.add_row(
            str(c.training_problems), str(c.transitions), "complete" if c.complete else "partial", *cells
        )
    return table


def resume_command(spec_path: str, args: argparse.Namespace, curve_file: Path) -> str:
    words = ["reflexc", "evaluate", spec_path, "--problems", str(args.problems), "--seed", str(args.seed)]
    words += ["--every", str(args.every), "--max-problems", str(args.max_problems), "--mode", args.mode]
    words += ["--jobs", str(args.jobs or 1), "--out", str(args.out), "--resume", str(curve_file)]
    return shlex.join(words)


def run_curve(spec: Spec, args: argparse.Namespace, console: Console) -> int:
    """Run the curve with a progress bar; write DIR/curve.{json,csv,png}; print a table (or JSON)."""
    from reflexc.runs.curve import curve_json, curve_settings, learning_curve

    out = Path(args.out)
    settings = curve_settings(spec, args.seed, args.every, args.problems, args.mode)
    wanted = max(0, args.max_problems // max(1, args.every))
    kept: list[Checkpoint] = []
    progress = progress_bar(console)

    def on_checkpoint(c: Checkpoint, finished: list[Checkpoint]) -> None:
        kept[:] = finished
        _write(out, settings, finished)
        progress.update(
            task,
            completed=len(finished),
            info=f"{c.transitions} transitions: learned {_pct(c, 'learned')}, Q-learning {_pct(c, 'qlearning')}",
        )
        stage(
            f"learning curve: checkpoint {len(finished)} of {wanted}, {c.transitions} transitions: "
            f"learned {_pct(c, 'learned')}, Q-learning {_pct(c, 'qlearning')}"
        )

    try:
        with progress:
            task = progress.add_task("learning curve", total=wanted, info="")
            checkpoints = learning_curve(
                spec,
                args.seed,
                every=args.every,
                problems=args.problems,
                max_problems=args.max_problems,
                mode=args.mode,
                jobs=args.jobs or 1,
                on_checkpoint=on_checkpoint,
                resume=args.resume,
            )
    except KeyboardInterrupt:
        if kept:
            console.print(
                f"interrupted: {len(kept)} of {wanted} checkpoints kept in {out}/curve.json; go on with:",
                style="yellow",
            )
            console.print(
                f"  {resume_command(getattr(args, 'spec', spec.source_path), args, out / 'curve.json')}"
            )
        elif args.resume:
            console.print(
                f"interrupted before a new checkpoint finished: {args.resume} unchanged", style="yellow"
            )
        else:
            console.print("interrupted before the first checkpoint finished: nothing written", style="yellow")
        return EXIT_INTERRUPTED
    _write(out, settings, checkpoints)
    if args.json:
        sys.stdout.write(curve_json(settings, checkpoints))
    else:
        console.print(curve_table(checkpoints, args.problems))
    console.print(
        f"wrote {out}/curve.json, {out}/curve.csv and {out}/curve.png ({len(checkpoints)} checkpoints)"
    )
    return 0


# ---- evaluate a controller -------------------------------------------------------------


def _print_summaries(summaries: Sequence[Summary], as_json: bool) -> None:
    if as_json:
        doc = [
            {
                "controller": s.name,
                "problems": s.problems,
                "solved": s.solved,
                "success_rate": s.success_rate,
                "mean_commands": s.mean_commands,
                "mean_movements": s.mean_movements,
                "failures": {
                    r: sum(1 for e in s.episodes if e.reason == r)
                    for r in sorted({e.reason for e in s.episodes})
                },
            }
            for s in summaries
        ]
        stdout.print_json(json.dumps(doc))
        return
    table = Table(title="evaluation on the same fresh problems")
    for col in (
        "controller",
        "success rate",
        "mean commands / solved",
        "mean movements / solved",
        "failures",
    ):
        table.add_column(col)
    for s in summaries:
        fails = ", ".join(
            f"{r}: {sum(1 for e in s.episodes if e.reason == r)}"
            for r in sorted({e.reason for e in s.episodes} - {"solved"})
        )
        table.add_row(
            s.name,
            f"{s.success_rate:.1%} ({s.solved}/{s.problems})",
            f"{s.mean_commands:.1f}",
            f"{s.mean_movements:.1f}",
            fails or "-",
        )
    stdout.print(table)


def evaluate_controller(
    spec: Spec,
    controller_dir: Path,
    problems: int,
    seed: int,
    as_json: bool,
    fault: str | None = None,
    robot: str | None = None,
    executor: str = "local",
    jobs: int | None = None,
    address: str | None = None,
) -> None:
    """The learned controller and a random one on the same fresh problems, as a table or JSON;
    the problems run on `executor` (reflexc.robots.executors) with `jobs` workers."""
    from reflexc.robots.executors import make_executor, pool_closed
    from reflexc.robots.registry import check_robot
    from reflexc.runs.evaluate import EmittedPolicy, RandomPolicy, Recipe, evaluate, load_controller

    robot_class = check_robot(spec, robot)  # the robot's errors (a missing extra among them) first
    module = load_controller(controller_dir)  # a module that does not import is an error here
    assert module.__file__ is not None
    policies: dict[str, Recipe] = {
        "learned (controller.py)": EmittedPolicy(Path(module.__file__).read_text(encoding="utf-8")),
        "uniformly random": RandomPolicy(spec, seed),
    }
    done: dict[str, int] = {}

    def on_episode(name: str, episode: object) -> None:
        progress.advance(task)
        done[name] = done.get(name, 0) + 1
        if done[name] == problems:
            stage(f"evaluating: {name} done on {problems} problems")

    pool = make_executor(executor, jobs, address)
    with pool_closed(pool), progress_bar() as progress:
        rows = len(policies) + hasattr(robot_class, "reference")
        task = progress.add_task("evaluating", total=problems * rows, info="")
        summaries = evaluate(
            spec,
            policies,
            problems,
            seed,
            on_episode=on_episode,
            fault=fault,
            robot=robot,
            reference="scripted (true state)",
            executor=pool,
        )
    _print_summaries(summaries, as_json)


def cmd_evaluate(args: argparse.Namespace) -> int:
    spec = load_spec(args.spec)
    if args.controller is None:
        if args.executor != "local" or args.address is not None:
            raise ReflexcError(
                "--executor and --address apply to one controller (--controller DIR); the learning "
                "curve runs its checkpoints on --jobs local processes"
            )
        for option in ("robot", "fault"):
            if getattr(args, option, None) is not None:
                raise ReflexcError(
                    f"--{option} applies to one controller (--controller DIR); the learning curve runs "
                    "the spec's own robot, healthy: name the robot in the spec's `simulator` block"
                )
        return run_curve(spec, args, console)
    evaluate_controller(
        spec,
        Path(args.controller),
        args.problems,
        args.seed,
        args.json,
        args.fault,
        args.robot,
        args.executor,
        args.jobs,
        args.address,
    )
    return 0


# ---- render-run ---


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


def _default_picture(args: argparse.Namespace) -> Path:
    """Where render-run draws without -o: in the controller's build folder, never the current
    folder (DIR/episode-P.svg; with --random, build/random-episode-P.svg)."""
    if args.random:
        return Path("build") / f"random-episode-{args.problem}.svg"
    folder = Path(args.controller)
    if folder.suffix == ".py":
        folder = folder.parent
    return folder / f"episode-{args.problem}.svg"


def cmd_render_run(args: argparse.Namespace) -> int:
    """Draw one episode of an emitted controller (or a random one) on a fresh problem."""
    from reflexc.robots.collect import EVAL_STREAM, problem_seed
    from reflexc.runs.evaluate import random_policy
    from reflexc.runs.render import FORMATS, outcome_text, record_episode, render_episode

    out = Path(args.output) if args.output else _default_picture(args)
    if out.suffix.lower() not in FORMATS:
        raise ReflexcError(f"{out}: -o must name a .svg or .png file")
    if args.problem < 0:
        raise ReflexcError(f"--problem must be 0 or more, not {args.problem}")
    spec = load_spec(args.spec)
    from reflexc.robots.registry import check_robot

    robot = check_robot(spec, args.robot)
    if not getattr(robot, "DRAWS_EPISODES", False):
        raise ReflexcError(f"robot {robot.NAME} does not draw its episodes; render-run draws the rover's")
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
    say = f"{who} on problem {args.problem} (evaluation seed {args.seed}): {outcome}\nwrote {out}"
    stdout.print(say, highlight=False, markup=False, soft_wrap=True)
    return 0


def add_commands(sub: Any) -> None:
    """Register `evaluate` and `render-run` on the `reflexc` subparsers object."""
    p = sub.add_parser(
        "evaluate",
        help="run a compiled controller.py and a random controller on the same fresh problems",
        description="Prints success rate, mean commands and mean movements per solved problem (paper Sec. 4).",
    )
    p.add_argument("spec")
    p.add_argument(
        "--controller",
        help="directory holding controller.py (or the file); without it, run the paper's learning curve",
    )
    p.add_argument("--problems", type=int, default=40, help="fresh random problems (default 40)")
    p.add_argument("--seed", type=int, default=1, help="evaluation seed (default 1)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    add_robot_options(p)
    add_curve_arguments(p)
    p.set_defaults(func=cmd_evaluate)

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
    p.add_argument(
        "-o",
        "--output",
        help="picture to write, .svg or .png (default: DIR/episode-P.svg in the controller's folder; "
        "with --random, build/random-episode-P.svg)",
    )
    add_robot_options(p, fault=False)
    p.set_defaults(func=cmd_render_run)
