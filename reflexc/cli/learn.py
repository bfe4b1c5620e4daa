"""The simulator learning commands: `learn` (the paper's Fig. 9 loop) and `demo` (learn, then evaluate)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from rich.table import Table

from reflexc.cli.compile import check_chain, check_verified, write_compiled
from reflexc.cli.console import console, progress_bar
from reflexc.cli.evaluate import evaluate_controller
from reflexc.cli.options import add_robot_options
from reflexc.cli.progress import stage
from reflexc.errors import ReflexcError
from reflexc.files import AtomicWriter, write_text_atomic
from reflexc.logs.jsonl import header, transition_line
from reflexc.pipeline import verify_raw
from reflexc.plan.network import Knowledge
from reflexc.spec import load_spec
from reflexc.spec.model import Spec


def _check_learning_options(args: argparse.Namespace) -> None:
    """The numbers `reflexc learn` and `demo` take, each within its range, before any work."""
    limits = [
        ("--transitions", args.transitions, 1, "at least one movement to learn from"),
        ("--random-first", args.random_first, 0, "0 or more random movements"),
        ("--round-size", args.round_size, 1, "at least one movement per round"),
        ("--curve", args.curve, 0, "0 (no curve) or the number of problems per point"),
        ("--curve-every", args.curve_every, 1, "at least one transition between points"),
    ]
    if getattr(args, "fault_at", None) is not None:
        limits.append(("--fault-at", args.fault_at, 0, "0 or more transitions"))
    for option, value, least, what in limits:
        if value < least:
            raise ReflexcError(f"{option} {value}: give {what}")
    if not 0.0 <= args.explore <= 1.0:
        raise ReflexcError(f"--explore {args.explore}: give a share between 0 and 1")


def learn_into(spec: Spec, args: argparse.Namespace, out_dir: Path) -> Knowledge:
    _check_learning_options(args)
    from reflexc.runs.curve import LoopPoint, eval_seeds, learned_score
    from reflexc.runs.learn import Round, learn

    fault, fault_at = getattr(args, "fault", None), getattr(args, "fault_at", None)
    robot = getattr(args, "robot", None)
    curve_problems = int(getattr(args, "curve", 0) or 0)
    points: list[LoopPoint] = []
    with progress_bar() as progress:
        task = progress.add_task("learning", total=args.transitions, info="")

        def on_round(r: Round) -> None:
            how = "with a complete chain" if r.complete else "no complete chain yet"
            if r.stone:
                toward = f", seeking {r.within} there" if r.within else ""
                how += f" (exploring from {r.stone}{toward})"
            progress.update(task, completed=r.spent, info=f"last round {how}, {r.solved} solved")
            stage(
                f"learning: {r.spent} of {args.transitions} transitions, last round {how}, {r.solved} solved"
            )

        measured = [-args.curve_every]  # transitions at the last measurement

        def on_knowledge(spent: int, knowledge: Knowledge) -> None:
            due = spent - measured[0] >= args.curve_every or spent >= args.transitions or spent == fault_at
            if not curve_problems or not due:
                return
            measured[0] = spent
            progress.update(task, info=f"measuring the controller at {spent} on {curve_problems} problems")
            stage(f"learning: measuring the controller at {spent} transitions on {curve_problems} problems")
            faulty = fault is not None and fault_at is not None and spent >= fault_at
            score = learned_score(
                spec, knowledge, eval_seeds(args.seed, curve_problems), fault if faulty else None, robot
            )
            points.append(LoopPoint(spent, knowledge.transitions, faulty, score))

        raw, knowledge, rounds = learn(
            spec,
            args.transitions,
            args.seed,
            args.random_first,
            args.round_size,
            args.explore,
            on_round,
            fault,
            fault_at,
            args.strategy,
            on_knowledge,
            robot,
        )
    for r in rounds:
        if r.event:
            console.print(f"  {r.event}", highlight=False, markup=False)
    out_dir.mkdir(parents=True, exist_ok=True)
    with AtomicWriter(out_dir / "transitions.jsonl") as handle:
        handle.write(json.dumps(header(spec)) + "\n")
        for t in raw:
            handle.write(transition_line(t) + "\n")
    knowledge_rounds = sum(r.complete for r in rounds)
    console.print(
        f"learned from {len(raw)} transitions: {min(args.random_first, args.transitions)} random, then "
        f"{len(rounds)} rounds ({knowledge_rounds} knowledge-oriented, explore {args.explore:.0%}, "
        f"strategy {args.strategy}); "
        f"log in {out_dir}/transitions.jsonl"
    )
    calibration = knowledge.network.metadata.get("calibration")
    if isinstance(calibration, dict):
        console.print(
            f"controller.py flags a changed robot past {knowledge.network.metadata['relearn_fraction']:.1%} "
            f"contradicted movements per episode (driving {calibration['problems']} more problems alone it "
            f"contradicted {float(calibration['episode_mean']):.1%} per problem; relearn_ratio "
            f"{spec.settings.relearn_ratio} x that, at least relearn_floor {spec.settings.relearn_floor:.0%})",
            highlight=False,
            markup=False,
        )
    verification = verify_raw(spec, knowledge, raw)
    write_compiled(spec, knowledge, out_dir, verification)
    if points:
        _write_loop_curve(
            points, out_dir, fault_at if fault else None, [r.spent for r in rounds if "restart" in r.event]
        )
    check_chain(knowledge, args.allow_partial)
    check_verified(verification, getattr(args, "strict", False))
    return knowledge


def _write_loop_curve(points, out_dir: Path, fault_at: int | None, restarts: list[int]) -> None:  # type: ignore[no-untyped-def]
    from reflexc.runs.curve import loop_curve_json, plot_loop_curve

    write_text_atomic(out_dir / "loop_curve.json", loop_curve_json(points))
    picture = plot_loop_curve(points, out_dir / "loop_curve.png", fault_at, restarts)
    table = Table(title="the controller after each re-learning, on fresh problems")
    for column in ("transitions made", "learned from", "robot", "success", "movements per solved"):
        table.add_column(column, justify="right")
    for q in points:
        table.add_row(
            str(q.spent),
            str(q.kept),
            "faulty" if q.faulty else "healthy",
            f"{q.learned.success_rate:.0%} ({q.learned.solved}/{q.learned.problems})",
            f"{q.learned.mean_movements:.1f}" if q.learned.solved else "-",
        )
    console.print(table)
    console.print(f"learning curve: {picture} (and {out_dir}/loop_curve.json)", highlight=False)


def cmd_learn(args: argparse.Namespace) -> int:
    spec = load_spec(args.spec)
    learn_into(spec, args, Path(args.output))
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    spec = load_spec(args.spec)
    out_dir = Path(args.output)
    args.allow_partial = True
    learn_into(spec, args, out_dir)
    evaluate_controller(spec, out_dir, args.problems, args.seed, as_json=False, robot=args.robot)
    return 0


def _add_learning_options(p: argparse.ArgumentParser, transitions: int, curve: int = 0) -> None:
    from reflexc.runs import STRATEGIES

    p.add_argument(
        "--transitions", type=int, default=transitions, help=f"transitions in all (default {transitions})"
    )
    p.add_argument(
        "--curve",
        type=int,
        default=curve,
        metavar="N",
        help="after every re-learning, run the controller.py emitted then on N fresh problems and draw "
        f"success against transitions in DIR/loop_curve.png (default {curve}{': off' if not curve else ''})",
    )
    p.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    p.add_argument(
        "--curve-every",
        type=int,
        default=500,
        metavar="T",
        help="with --curve: measure at most once every T transitions, and at the end (default 500)",
    )
    p.add_argument(
        "--random-first",
        type=int,
        default=400,
        help="random movements before the knowledge is used (default 400; the paper's loop: 1000)",
    )
    p.add_argument(
        "--round-size", type=int, default=100, help="transitions between re-learnings (default 100)"
    )
    p.add_argument(
        "--explore",
        type=float,
        default=0.2,
        help="share of random commands while moving by the knowledge (default 0.2; 1.0 = random only)",
    )
    p.add_argument(
        "--strategy",
        choices=sorted(STRATEGIES),
        default="directed",
        help="; ".join(f"{name}: {what}" for name, what in STRATEGIES.items())
        + " (default directed; the paper's loop: --strategy loop --random-first 1000 --round-size 500)",
    )


def add_commands(sub: Any) -> None:
    """Register `learn` and `demo` on the `reflexc` subparsers object."""
    p = sub.add_parser(
        "learn",
        help="the loop of the paper's Fig. 9 in the simulator: move, learn, compile, repeat",
        description=(
            "The paper's Fig. 9 in the simulator: random movements, then movements chosen by the "
            "knowledge (untried actions first in each layer's situation, some at random), re-learning "
            "from all data after every round and checking every knowledge-chosen movement; when too many "
            "contradict the knowledge, the data are discarded and learning starts again "
            "(docs/guides/learning.md). Writes the log, knowledge.json, report.md, controller.py and diagrams; "
            "with --curve, the success of each re-learned controller."
        ),
    )
    p.add_argument("spec")
    _add_learning_options(p, 3000)
    add_robot_options(p)
    p.add_argument(
        "--fault-at", type=int, default=0, help="with --fault: after this many transitions (default 0)"
    )
    p.add_argument(
        "--allow-partial", action="store_true", help="write the network even without a complete chain"
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="exit 1 when verify finds a cycle, a dead end or an unused layer",
    )
    p.add_argument("-o", "--output", required=True, help="output directory")
    p.set_defaults(func=cmd_learn)

    p = sub.add_parser(
        "demo",
        help="learn (collect -> compile, repeated) then evaluate, end to end",
        description="`reflexc learn`, then `reflexc evaluate` of the emitted controller.py against a random one.",
    )
    p.add_argument("spec")
    _add_learning_options(p, 3000, curve=20)
    add_robot_options(p, fault=False)
    p.add_argument("--problems", type=int, default=40, help="fresh problems to evaluate on (default 40)")
    p.add_argument("-o", "--output", default="build/demo", help="output directory (default build/demo)")
    p.set_defaults(func=cmd_demo)
