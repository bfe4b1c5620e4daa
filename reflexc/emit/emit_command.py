"""The command `reflexc emit`: a compiled directory's controller.py written again from its knowledge.json."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from reflexc.emit.python import emit_python
from reflexc.errors import ReflexcError
from reflexc.ir import Network
from reflexc.logs.jsonl import write_text_atomic
from reflexc.plan.store import read_knowledge

_AGAIN = "run `reflexc compile SPEC -o DIR` to write it"


def read_network(directory: str | Path) -> Network:
    """The network in DIRECTORY/knowledge.json; ReflexcError saying what to do when there is none."""
    return read_knowledge(directory)[1]


def emit_controller(directory: str | Path, output: str | Path | None = None) -> Path:
    """Write OUTPUT/controller.py (OUTPUT defaults to DIRECTORY) from DIRECTORY/knowledge.json, atomically.

    The text is emit_python() of the stored network: byte for byte what `reflexc compile` wrote.
    """
    network = read_network(directory)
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
    print(f"wrote {target}")
    return 0


def add_commands(sub: Any) -> None:
    """Register `reflexc emit` on the `reflexc` subparsers object."""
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
