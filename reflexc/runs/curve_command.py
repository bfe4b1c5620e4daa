"""The learning-curve command: options, a progress bar, a table, and the curve's files (JSON, CSV, picture)."""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from rich.console import Console
from rich.table import Table

from reflexc.logs.jsonl import write_text_atomic
from reflexc.progress import progress_bar
from reflexc.runs.curve import (
    MODES,
    Checkpoint,
    CurveSettings,
    curve_csv,
    curve_json,
    curve_settings,
    learning_curve,
    plot_curve,
)
from reflexc.spec.model import Spec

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
        default=1,
        help="processes evaluating checkpoints (default 1; figures do not depend on it)",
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
    words += ["--jobs", str(args.jobs), "--out", str(args.out), "--resume", str(curve_file)]
    return shlex.join(words)


def run_curve(spec: Spec, args: argparse.Namespace, console: Console) -> int:
    """Run the curve with a progress bar; write DIR/curve.{json,csv,png}; print a table (or JSON)."""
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
                jobs=args.jobs,
                on_checkpoint=on_checkpoint,
                resume=args.resume,
            )
    except KeyboardInterrupt:
        if kept:
            console.print(
                f"[yellow]interrupted: {len(kept)} of {wanted} checkpoints kept in {out}/curve.json; "
                f"go on with:[/yellow]\n  {resume_command(getattr(args, 'spec', spec.source_path), args, out / 'curve.json')}"
            )
        elif args.resume:
            console.print(
                f"[yellow]interrupted before a new checkpoint finished: {args.resume} unchanged[/yellow]"
            )
        else:
            console.print(
                "[yellow]interrupted before the first checkpoint finished: nothing written[/yellow]"
            )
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
