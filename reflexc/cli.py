"""The `reflexc` command line: check, collect, compile, evaluate, and the end-to-end demo."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from reflexc import __version__
from reflexc.errors import ReflexcError
from reflexc.progress import progress_bar

console = Console(stderr=True)
out = Console()


def _load_spec(path: str):  # type: ignore[no-untyped-def]
    from reflexc.spec import load_spec

    return load_spec(path)


def _progress() -> Progress:
    return progress_bar(console)


def cmd_check(args: argparse.Namespace) -> int:
    from reflexc.spec.summary import summary_renderables

    spec = _load_spec(args.spec)
    for renderable in summary_renderables(spec):
        out.print(renderable)
    out.print(f"[green]{args.spec}: ok[/green]")
    return 0


def _collect_to(spec, path: Path, transitions: int, seed: int, jobs: int = 1) -> None:  # type: ignore[no-untyped-def]
    from reflexc.runs.commands import write_log

    start = time.perf_counter()
    with _progress() as progress:
        task = progress.add_task("collecting", total=transitions, info="")

        def on_progress(done: int, total: int) -> None:
            rate = done / max(time.perf_counter() - start, 1e-9)
            progress.update(task, completed=done, info=f"{rate:.0f} transitions/s")

        try:
            stats = write_log(spec, path, transitions, seed, jobs, on_progress)
        except KeyboardInterrupt:
            console.print(f"[yellow]interrupted: nothing written to {path}[/yellow]")
            raise SystemExit(130) from None
    elapsed = time.perf_counter() - start
    console.print(
        f"wrote {path}: {stats.transitions} transitions over {stats.problems} problems "
        f"({stats.solved} solved at random) in {elapsed:.1f} s"
    )
    _print_goal_values(spec, stats.goal_values)


def _print_goal_values(spec, goal_values: dict[str, dict[str, int]]) -> None:  # type: ignore[no-untyped-def]
    table = Table(title="transitions that changed each goal sensor, by value reached")
    table.add_column("goal sensor")
    table.add_column("values reached")
    for s in spec.sensors:
        if s.goal:
            per = goal_values.get(s.name, {})
            table.add_row(s.name, ", ".join(f"{v}: {n}" for v, n in sorted(per.items())) or "none")
    console.print(table)


def cmd_collect(args: argparse.Namespace) -> int:
    spec = _load_spec(args.spec)
    _collect_to(spec, Path(args.output), args.transitions, args.seed, args.jobs)
    return 0


def _write_outputs(spec, knowledge, out_dir: Path) -> None:  # type: ignore[no-untyped-def]
    from reflexc.emit import emit_python
    from reflexc.emit.dot import write_diagrams
    from reflexc.logs.jsonl import write_text_atomic
    from reflexc.plan.pddl import write_pddl
    from reflexc.plan.report import report_markdown
    from reflexc.plan.store import knowledge_to_json

    out_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out_dir / "knowledge.json", knowledge_to_json(knowledge))
    write_text_atomic(out_dir / "report.md", report_markdown(knowledge))
    write_text_atomic(out_dir / "controller.py", emit_python(knowledge.network))
    write_diagrams(knowledge, out_dir, warn=lambda msg: console.print(f"[yellow]note:[/yellow] {msg}"))
    write_pddl(spec, knowledge, out_dir)
    table = Table(title=f"reflexion network of {spec.name} ({knowledge.transitions} transitions)")
    for col in ("#", "layer", "IF", "by"):
        table.add_column(col)
    for layer in knowledge.network.layers:
        table.add_row(str(layer.index), layer.name, str(layer.condition), layer.action or "tree")
    console.print(table)
    console.print(
        f"wrote {out_dir}/knowledge.json, report.md, controller.py, domain.pddl and diagrams (network, plan, trees/)"
    )


def _check_chain(knowledge, allow_partial: bool) -> None:  # type: ignore[no-untyped-def]
    if knowledge.chain.complete:
        return
    missing = ", ".join(f"{lit} (needed by {by or 'the goal'})" for lit, by in knowledge.chain.missing)
    msg = f"no complete chain to the goal: no learned or known transition achieves {missing}"
    if not allow_partial:
        raise ReflexcError(msg + "; collect more data, or pass --allow-partial to write it anyway")
    console.print(f"[yellow]warning: {msg}[/yellow]")


def _compile(
    spec, logs: Sequence[str], out_dir: Path, allow_partial: bool, skip_bad_lines: bool = False
) -> object:  # type: ignore[no-untyped-def]
    from reflexc.logs.jsonl import load_records
    from reflexc.plan.network import compile_knowledge

    records, stats = load_records(logs, spec, skip_bad_lines)
    if stats.skipped:
        console.print(f"[yellow]skipped {len(stats.skipped)} bad lines:[/yellow]")
        for reason in stats.skipped[:10]:
            console.print(f"  {reason}", highlight=False, markup=False)
    if not records:
        raise ReflexcError(f"{', '.join(logs)}: no transitions to learn from")
    with console.status(f"learning from {len(records)} transitions"):
        knowledge = compile_knowledge(spec, records)
    _write_outputs(spec, knowledge, out_dir)
    _check_chain(knowledge, allow_partial)
    return knowledge


def cmd_compile(args: argparse.Namespace) -> int:
    spec = _load_spec(args.spec)
    out_dir = Path(args.output)
    logs = list(args.logs or [])
    if not logs:
        if spec.simulator is None:
            raise ReflexcError(
                f"{args.spec}: no --logs given and the spec binds no simulator to collect them"
            )
        path = out_dir / "transitions.jsonl"
        _collect_to(spec, path, args.transitions, args.seed)
        logs = [str(path)]
    _compile(spec, logs, out_dir, args.allow_partial, args.skip_bad_lines)
    return 0


def _print_summaries(summaries, as_json: bool) -> None:  # type: ignore[no-untyped-def]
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
        out.print_json(json.dumps(doc))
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
    out.print(table)


def _evaluate(
    spec, controller_dir: Path, problems: int, seed: int, as_json: bool, fault: str | None = None
) -> None:  # type: ignore[no-untyped-def]
    from reflexc.runs.evaluate import ModulePolicy, Policy, evaluate, load_controller, random_policy

    module = load_controller(controller_dir)
    policies: dict[str, Policy] = {
        "learned (controller.py)": ModulePolicy(module),
        "uniformly random": random_policy(spec, seed),
    }
    with _progress() as progress:
        task = progress.add_task("evaluating", total=problems * len(policies), info="")
        summaries = evaluate(
            spec, policies, problems, seed, on_episode=lambda name, ep: progress.advance(task), fault=fault
        )
    _print_summaries(summaries, as_json)


def cmd_evaluate(args: argparse.Namespace) -> int:
    spec = _load_spec(args.spec)
    if args.controller is None:
        from reflexc.runs.curve_command import run_curve

        return run_curve(spec, args, console)
    _evaluate(spec, Path(args.controller), args.problems, args.seed, args.json, args.fault)
    return 0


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


def _learn(spec, args: argparse.Namespace, out_dir: Path) -> object:  # type: ignore[no-untyped-def]
    _check_learning_options(args)
    from reflexc.logs.jsonl import AtomicWriter, header, transition_line
    from reflexc.plan.network import Knowledge
    from reflexc.runs.curve import LoopPoint, eval_seeds, learned_score
    from reflexc.runs.learn import Round, learn

    fault, fault_at = getattr(args, "fault", None), getattr(args, "fault_at", None)
    curve_problems = int(getattr(args, "curve", 0) or 0)
    points: list[LoopPoint] = []
    with _progress() as progress:
        task = progress.add_task("learning", total=args.transitions, info="")

        def on_round(r: Round) -> None:
            how = "with a complete chain" if r.complete else "no complete chain yet"
            progress.update(task, completed=r.spent, info=f"last round {how}, {r.solved} solved")

        measured = [-args.curve_every]  # transitions at the last measurement

        def on_knowledge(spent: int, knowledge: Knowledge) -> None:
            due = spent - measured[0] >= args.curve_every or spent >= args.transitions or spent == fault_at
            if not curve_problems or not due:
                return
            measured[0] = spent
            progress.update(task, info=f"measuring the controller at {spent} on {curve_problems} problems")
            faulty = fault is not None and fault_at is not None and spent >= fault_at
            score = learned_score(
                spec, knowledge, eval_seeds(args.seed, curve_problems), fault if faulty else None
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
            f"{spec.parameters['relearn_ratio']} x that, at least relearn_floor {spec.parameters['relearn_floor']:.0%})",
            highlight=False,
            markup=False,
        )
    _write_outputs(spec, knowledge, out_dir)
    if points:
        _write_loop_curve(
            points, out_dir, fault_at if fault else None, [r.spent for r in rounds if "restart" in r.event]
        )
    _check_chain(knowledge, args.allow_partial)
    return knowledge


def _write_loop_curve(points, out_dir: Path, fault_at: int | None, restarts: list[int]) -> None:  # type: ignore[no-untyped-def]
    from reflexc.logs.jsonl import write_text_atomic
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
    spec = _load_spec(args.spec)
    _learn(spec, args, Path(args.output))
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    spec = _load_spec(args.spec)
    out_dir = Path(args.output)
    args.allow_partial = True
    _learn(spec, args, out_dir)
    _evaluate(spec, out_dir, args.problems, args.seed, as_json=False)
    return 0


def _add_learning_options(p: argparse.ArgumentParser, transitions: int, curve: int = 0) -> None:
    from reflexc.runs.learn import STRATEGIES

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


def _add_fault_option(p: argparse.ArgumentParser) -> None:
    from reflexc.sim import FAULTS

    p.add_argument(
        "--fault",
        choices=sorted(FAULTS),
        help="give the simulated robot a fault: " + "; ".join(f"{k}: {v}" for k, v in sorted(FAULTS.items())),
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="reflexc",
        description=(
            "Learn a reflexion-based robot controller from logged random movements and compile it "
            "into one dependency-free Python file (Nakasuka, Yairi and Wajima, 1996)."
        ),
        epilog="Start with: reflexc demo specs/rover.rfx  (collect -> compile -> evaluate on the bundled rover)",
    )
    parser.add_argument("--version", action="version", version=f"reflexc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("check", help="parse and check a .rfx spec, print its summary")
    p.add_argument("spec", help="the .rfx spec file")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser(
        "collect",
        help="make random movements in the spec's simulator and write a transition log",
        description="Pick actions uniformly at random (the paper's Step 1) and log each transition as JSON Lines.",
    )
    p.add_argument("spec")
    p.add_argument("--transitions", type=int, default=3000, help="how many transitions to log (default 3000)")
    p.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1; output depends on it)")
    p.add_argument("-o", "--output", required=True, help="log file to write (.jsonl or .jsonl.gz)")
    p.set_defaults(func=cmd_collect)

    p = sub.add_parser(
        "compile",
        help="learn from logs and write knowledge.json, report.md and controller.py",
        description="Generalize, learn trees, chain back from the goal and emit the reflexion network.",
    )
    p.add_argument("spec")
    p.add_argument("--logs", nargs="+", help="transition logs; none: collect with the spec's simulator first")
    p.add_argument("--transitions", type=int, default=3000, help="when collecting: how many (default 3000)")
    p.add_argument("--seed", type=int, default=1, help="when collecting: random seed (default 1)")
    p.add_argument(
        "--allow-partial", action="store_true", help="write the network even without a complete chain"
    )
    p.add_argument("--skip-bad-lines", action="store_true", help="skip (and count) malformed log lines")
    p.add_argument("-o", "--output", required=True, help="output directory")
    p.set_defaults(func=cmd_compile)

    p = sub.add_parser(
        "learn",
        help="the loop of the paper's Fig. 9 in the simulator: move, learn, compile, repeat",
        description=(
            "The paper's Fig. 9 in the simulator: random movements, then movements chosen by the "
            "knowledge (untried actions first in each layer's situation, some at random), re-learning "
            "from all data after every round and checking every knowledge-chosen movement; when too many "
            "contradict the knowledge, the data are discarded and learning starts again "
            "(docs/learning.md). Writes the log, knowledge.json, report.md, controller.py and diagrams; "
            "with --curve, the success of each re-learned controller."
        ),
    )
    p.add_argument("spec")
    _add_learning_options(p, 3000)
    _add_fault_option(p)
    p.add_argument(
        "--fault-at", type=int, default=0, help="with --fault: after this many transitions (default 0)"
    )
    p.add_argument(
        "--allow-partial", action="store_true", help="write the network even without a complete chain"
    )
    p.add_argument("-o", "--output", required=True, help="output directory")
    p.set_defaults(func=cmd_learn)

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
    _add_fault_option(p)
    from reflexc.runs.curve_command import add_curve_arguments

    add_curve_arguments(p)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser(
        "demo",
        help="learn (collect -> compile, repeated) then evaluate, end to end",
        description="`reflexc learn`, then `reflexc evaluate` of the emitted controller.py against a random one.",
    )
    p.add_argument("spec")
    _add_learning_options(p, 3000, curve=20)
    p.add_argument("--problems", type=int, default=40, help="fresh problems to evaluate on (default 40)")
    p.add_argument("-o", "--output", default="build/demo", help="output directory (default build/demo)")
    p.set_defaults(func=cmd_demo)

    from reflexc.emit.commands import add_commands as add_review_commands
    from reflexc.emit.emit_command import add_commands as add_emit_commands
    from reflexc.plan.commands import add_commands as add_plan_commands
    from reflexc.runs.commands import add_commands as add_run_commands

    add_emit_commands(sub)
    add_plan_commands(sub)
    add_review_commands(sub)
    add_run_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except ReflexcError as exc:
        console.print("[red]error:[/red] ", end="")
        console.print(exc.render(), highlight=False, markup=False)
        return 1


if __name__ == "__main__":
    sys.exit(main())
