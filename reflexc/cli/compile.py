"""The commands that make a controller from data: `collect`, `compile` and `emit`."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from rich.table import Table
from rich.text import Text

from reflexc.cli.console import console, note, out, progress_bar, warning
from reflexc.cli.options import add_robot_options
from reflexc.emit.python import emit_python
from reflexc.errors import ReflexcError
from reflexc.files import read_knowledge, write_text_atomic
from reflexc.pipeline import Stage, compile_logs, write_outputs
from reflexc.plan.network import Knowledge
from reflexc.plan.verify import Verification
from reflexc.spec import load_spec
from reflexc.spec.model import Spec

# ---- collect ---------------------------------------------------------------------------


def collect_to(
    spec: Spec,
    path: Path,
    transitions: int,
    seed: int,
    jobs: int = 1,
    robot: str | None = None,
    executor: str = "local",
    address: str | None = None,
) -> None:
    """Collect `transitions` random movements into the log at `path`, with a progress bar; with
    executor "ray", the `jobs` shares run as Ray tasks (at `address`), the same log."""
    from reflexc.robots.executors import make_executor, pool_closed
    from reflexc.robots.parallel import write_log

    pool = None if executor == "local" else make_executor(executor, jobs, address)
    if pool is None and address is not None:
        raise ReflexcError("--address applies to --executor ray")

    start = time.perf_counter()
    with progress_bar() as progress:
        task = progress.add_task("collecting", total=transitions, info="")

        def on_progress(done: int, total: int) -> None:
            rate = done / max(time.perf_counter() - start, 1e-9)
            progress.update(task, completed=done, info=f"{rate:.0f} transitions/s")

        # Ctrl-C or SIGTERM leaves no file (reflexc.cli.main says so and exits 130/143).
        if pool is None:
            stats = write_log(spec, path, transitions, seed, jobs, on_progress, robot)
        else:
            with pool_closed(pool):
                stats = write_log(spec, path, transitions, seed, jobs, on_progress, robot, pool)
    elapsed = time.perf_counter() - start
    console.print(
        f"wrote {path}: {stats.transitions} transitions over {stats.problems} problems "
        f"({stats.solved} solved at random) in {elapsed:.1f} s"
    )
    table = Table(title="transitions that changed each goal sensor, by value reached")
    table.add_column("goal sensor")
    table.add_column("values reached")
    for s in spec.sensors:
        if s.goal:
            per = stats.goal_values.get(s.name, {})
            table.add_row(s.name, ", ".join(f"{v}: {n}" for v, n in sorted(per.items())) or "none")
    console.print(table)


def cmd_collect(args: argparse.Namespace) -> int:
    spec = load_spec(args.spec)
    collect_to(
        spec,
        Path(args.output),
        args.transitions,
        args.seed,
        args.jobs,
        args.robot,
        args.executor,
        args.address,
    )
    return 0


# ---- compile ---------------------------------------------------------------------------


def write_compiled(
    spec: Spec, knowledge: Knowledge, out_dir: Path, verification: Verification | None = None
) -> None:
    """Write a compiled directory and print its network (and its verification)."""
    write_outputs(spec, knowledge, out_dir, warn=note, verification=verification)
    table = Table(title=f"reflexion network of {spec.name} ({knowledge.transitions} transitions)")
    for col in ("#", "layer", "IF", "by"):
        table.add_column(col)
    for layer in knowledge.network.layers:
        table.add_row(str(layer.index), layer.name, str(layer.condition), layer.action or "tree")
    console.print(table)
    console.print(
        f"wrote {out_dir}/knowledge.json, report.md, controller.py, domain.pddl and diagrams (network, priority, plan, trees/)"
    )
    if verification is not None:
        print_verification(verification)


SHOWN_TRAPS = 3  # the model's cycles printed on the console; report.md lists all


def print_verification(verification: Verification) -> None:
    style = "yellow" if verification.problems else "green"
    console.print(Text("verify: " + verification.summary(), style=style))
    for trap in verification.traps:
        console.print(Text("  " + trap.text()))
    if verification.model is not None:
        console.print(Text("  " + verification.model.summary()))
        shown = verification.model.traps[:SHOWN_TRAPS]
        for trap in shown:
            console.print(Text("  under the model, " + trap.text()))
        if len(verification.model.traps) > len(shown):
            console.print(
                Text(
                    f"  ... and {len(verification.model.traps) - len(shown)} more such cycles (report.md lists them)"
                )
            )
    for clash in verification.conflicts:
        console.print(Text(f"  chain conflict: {clash}"))


def check_verified(verification: Verification | None, strict: bool) -> None:
    """With --strict, any problem verify found is an error (the files are written already)."""
    if strict and verification is not None and verification.problems:
        raise ReflexcError(
            "verify found problems (above, and in report.md); without --strict they are warnings"
        )


def check_chain(knowledge: Knowledge, allow_partial: bool) -> None:
    """An error for an incomplete chain unless `allow_partial`, then a warning."""
    if knowledge.complete:
        return
    missing = ", ".join(f"{lit} (needed by {by or 'the goal'})" for lit, by in knowledge.chain.missing)
    msg = f"no complete chain to the goal: no learned or known transition achieves {missing}"
    if not allow_partial:
        raise ReflexcError(msg + "; collect more data, or pass --allow-partial to write it anyway")
    warning(msg)


def timings_table(stages: tuple[Stage, ...]) -> Table:
    table = Table(title="compile stages")
    for column in ("stage", "seconds", "made"):
        table.add_column(column, justify="right" if column != "stage" else "left")
    for stage in stages:
        table.add_row(stage.name, f"{stage.seconds:.3f}", f"{stage.count} {stage.what}")
    table.add_row("all", f"{sum(s.seconds for s in stages):.3f}", "")
    return table


def cmd_compile(args: argparse.Namespace) -> int:
    spec = load_spec(args.spec)
    out_dir = Path(args.output)
    logs = list(args.logs or [])
    if not logs:
        if spec.simulator is None and args.robot is None:
            raise ReflexcError(
                f"{args.spec}: no --logs given and the spec binds no robot to collect them "
                "(`simulator NAME {}` in the spec, or --robot)"
            )
        path = out_dir / "transitions.jsonl"
        collect_to(spec, path, args.transitions, args.seed, robot=args.robot)
        logs = [str(path)]
    with console.status("learning from the logs"):
        compiled = compile_logs(spec, logs, args.skip_bad_lines)
    assert compiled.read is not None
    if compiled.read.skipped:
        console.print(f"skipped {len(compiled.read.skipped)} bad lines:", style="yellow")
        for reason in compiled.read.skipped[:10]:
            console.print(f"  {reason}", highlight=False, markup=False)
    write_compiled(spec, compiled.knowledge, out_dir, compiled.verification)
    if args.timings:
        console.print(timings_table(compiled.stages))
    check_chain(compiled.knowledge, args.allow_partial)
    check_verified(compiled.verification, args.strict)
    return 0


def cmd_verify(args: argparse.Namespace) -> int:
    from reflexc.logs.jsonl import load_records
    from reflexc.plan.backward import conflicts
    from reflexc.plan.verify import verify

    spec = load_spec(args.spec)
    directory = Path(args.dir)
    doc, network = read_knowledge(directory)
    logs = list(args.logs or [directory / "transitions.jsonl"])
    records, _ = load_records(logs, spec)
    chain = doc.get("chain") if isinstance(doc, dict) else None
    problems = chain.get("problems", []) if isinstance(chain, dict) else []
    clashes = conflicts(problems) if network.metadata.get("planner", "chain") == "chain" else ()
    verification = verify(network, records, spec, clashes)
    print_verification(verification)
    check_verified(verification, args.strict)
    return 0


# ---- emit ------------------------------------------------------------------------------

_AGAIN = "run `reflexc compile SPEC -o DIR` to write it"


def emit_controller(directory: str | Path, output: str | Path | None = None) -> Path:
    """Write OUTPUT/controller.py (OUTPUT defaults to DIRECTORY) from DIRECTORY/knowledge.json, atomically.

    The text is emit_python() of the stored network: byte for byte what `reflexc compile` wrote.
    """
    network = read_knowledge(directory)[1]
    try:
        source = emit_python(network)
    except ValueError as exc:
        raise ReflexcError(
            f"{Path(directory) / 'knowledge.json'}: its network cannot be written as code ({exc}); "
            f"{_AGAIN} again"
        ) from None
    out_dir = Path(directory if output is None else output)
    if out_dir.exists() and not out_dir.is_dir():
        raise ReflexcError(f"{out_dir}: not a directory; give -o a directory to write controller.py in")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        target = out_dir / "controller.py"
        write_text_atomic(target, source)
    except OSError as exc:
        raise ReflexcError(f"{out_dir}: cannot write controller.py there ({exc.strerror or exc})") from None
    return target


def cmd_emit(args: argparse.Namespace) -> int:
    target = emit_controller(args.directory, args.output)
    out.print(f"wrote {target}", highlight=False, markup=False, soft_wrap=True)
    return 0


def add_commands(sub: Any) -> None:
    """Register `collect`, `compile` and `emit` on the `reflexc` subparsers object."""
    p = sub.add_parser(
        "collect",
        help="make random movements with the spec's robot and write a transition log",
        description="Pick actions uniformly at random (the paper's Step 1) and log each transition as JSON Lines.",
    )
    p.add_argument("spec")
    p.add_argument("--transitions", type=int, default=3000, help="how many transitions to log (default 3000)")
    p.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1; output depends on it)")
    p.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help="where the --jobs shares run: local processes (default) or Ray tasks; the same log",
    )
    p.add_argument("--address", help="with --executor ray: the cluster to join (default a local Ray)")
    p.add_argument("-o", "--output", required=True, help="log file to write (.jsonl or .jsonl.gz)")
    add_robot_options(p, fault=False)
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
    p.add_argument(
        "--strict",
        action="store_true",
        help="exit 1 when verify finds a cycle, a dead end or an unused layer",
    )
    p.add_argument(
        "--timings",
        action="store_true",
        help="print each stage's time and count (read, generalize, chain, trees, network)",
    )
    p.add_argument("-o", "--output", required=True, help="output directory")
    add_robot_options(p, fault=False)
    p.set_defaults(func=cmd_compile)

    p = sub.add_parser(
        "verify",
        help="check a compiled network against the outcomes in the data: reach, cycles, dead ends",
        description=(
            "Run the network of DIR/knowledge.json on every state the logs visited and follow the "
            "outcomes seen there: the share of states from which it reaches the goal, every cycle "
            "with no way out (its layers and actions), states where it has no action, layers never "
            "active. compile and learn run it too. Exit 1 with --strict when it finds a problem."
        ),
    )
    p.add_argument("spec", help="the .rfx spec the directory was compiled from")
    p.add_argument("dir", metavar="DIR", help="a directory written by `reflexc compile` or `learn`")
    p.add_argument("--logs", nargs="+", help="transition logs (default: DIR/transitions.jsonl)")
    p.add_argument("--strict", action="store_true", help="exit 1 when it finds a problem")
    p.set_defaults(func=cmd_verify)

    p = sub.add_parser(
        "emit",
        help="write controller.py again from a compiled directory's knowledge.json",
        description=(
            "Read DIR/knowledge.json and write controller.py from it, byte for byte what "
            "`reflexc compile` wrote, without the spec or the logs."
        ),
    )
    p.add_argument("directory", metavar="DIR", help="a directory written by `reflexc compile`")
    p.add_argument("-o", "--output", metavar="OUT", help="directory to write controller.py in (default: DIR)")
    p.set_defaults(func=cmd_emit)
