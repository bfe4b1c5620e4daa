"""The review commands `reflexc render` and `reflexc diff`, registered on the CLI's subparsers.

Both read only a compiled directory's knowledge.json, so they work without the spec or logs.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.text import Text

from reflexc.emit.diff import diff_networks
from reflexc.emit.dot import render, trace_dot, write_diagrams
from reflexc.errors import Position, ReflexcError
from reflexc.ir import Network
from reflexc.plan.store import read_knowledge

console = Console(stderr=True)
out = Console()


def load_knowledge(directory: str | Path) -> tuple[dict[str, Any], Network]:
    """knowledge.json of a compiled directory, as the document and its network (with a chain)."""
    return read_knowledge(directory, need_chain=True)


def read_trace(path: str | Path, network: Network) -> tuple[list[str | None], list[bool]]:
    """The active layer of each step of a JSON Lines trace, and whether the goal held then.

    Each line is an object with "layer" (a layer name, or null when none was active), as
    Controller(trace=...) passes them; "goal": true marks a step at the goal. Blank lines
    are skipped. An error names the file and line.
    """
    names = {layer.name for layer in network.layers}
    layers: list[str | None] = []
    at_goal: list[bool] = []
    try:
        handle = open(path, encoding="utf-8")
    except OSError as exc:
        raise ReflexcError(f"{path}: cannot read the trace ({exc.strerror or exc})") from None
    with handle:
        for number, line in enumerate(handle, start=1):
            where = Position(str(path), number, 1)
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError as exc:
                raise ReflexcError(
                    f"not a JSON object ({exc.msg}); each line must be one step's record",
                    Position(str(path), number, exc.colno),
                    line,
                ) from None
            if not isinstance(record, dict) or "layer" not in record:
                raise ReflexcError('a step record needs a "layer" key (a layer name or null)', where, line)
            layer = record["layer"]
            if layer is not None and not isinstance(layer, str):
                raise ReflexcError(f'"layer" must be a layer name or null, not {layer!r}', where, line)
            if layer is not None and layer not in names:
                raise ReflexcError(
                    f"layer {layer!r} is not in this knowledge.json; was the trace made by another controller?",
                    where,
                    line,
                )
            layers.append(layer)
            at_goal.append(record.get("goal") is True)
    return layers, at_goal


def cmd_render(args: argparse.Namespace) -> int:
    doc, network = load_knowledge(args.dir)
    directory = Path(args.dir)
    dot = getattr(args, "dot", "dot")
    warned: list[str] = []

    def warn(message: str) -> None:
        warned.append(message)
        console.print(f"[yellow]warning:[/yellow] {message}", highlight=False, markup=True)

    written = write_diagrams((network, doc), directory, warn, dot=dot)
    if args.trace is not None:
        layers, at_goal = read_trace(args.trace, network)
        svg = directory / "trace.svg"
        ok = render(trace_dot(network, layers, at_goal), svg, dot)
        written.append(svg.with_suffix(".dot"))
        if ok:
            written.append(svg)
        elif not warned:
            warn(
                f"Graphviz `{dot}` not found: wrote trace.dot only; install Graphviz (apt-get install graphviz)"
            )
    console.print(f"wrote {len(written)} files under {directory}", highlight=False)
    return 0


def cmd_diff(args: argparse.Namespace) -> int:
    _, a = load_knowledge(args.dir_a)
    _, b = load_knowledge(args.dir_b)
    changes = diff_networks(a, b)
    if not changes:
        out.print(f"{args.dir_a} and {args.dir_b}: no differences", highlight=False, markup=False)
        return 0
    out.print(f"{len(changes)} changes from {args.dir_a} to {args.dir_b}:", highlight=False, markup=False)
    for change in changes:
        # Text, not markup: layer and sensor names may hold "[...]".
        style = "green" if " added" in change else "red" if " removed" in change else "yellow"
        out.print(Text("  " + change, style=style), highlight=False)
    return 1


def add_commands(sub: Any) -> None:
    """Register `render` and `diff` on the subparsers object of reflexc.cli.build_parser()."""
    p = sub.add_parser(
        "render",
        help="draw the network, plan and trees of a compiled directory as Graphviz .dot and .svg",
        description=(
            "Write network, plan and trees/<layer> diagrams (.dot, and .svg when Graphviz's dot is "
            "installed) from DIR/knowledge.json. See docs/diagrams.md."
        ),
    )
    p.add_argument("dir", metavar="DIR", help="a directory written by `reflexc compile`")
    p.add_argument(
        "--trace",
        metavar="FILE.jsonl",
        help='a JSON Lines trace, one {"layer": name or null} per step: also draw DIR/trace.dot/.svg',
    )
    p.set_defaults(func=cmd_render, dot="dot")

    p = sub.add_parser(
        "diff",
        help="list what changed between two compiled controllers (exit 0: same, 1: different)",
        description=(
            "Compare DIR_A/knowledge.json with DIR_B/knowledge.json: layers added, removed or moved, "
            "condition and action changes, tree changes by node path, goal and fallback. "
            "Exit status 0 when the networks are the same, 1 when they differ (or on an error, "
            "which is printed as `error: ...`)."
        ),
    )
    p.add_argument("dir_a", metavar="DIR_A", help="the old compiled directory")
    p.add_argument("dir_b", metavar="DIR_B", help="the new compiled directory")
    p.set_defaults(func=cmd_diff)
