"""The `reflexc` command line: the parser, and the one place errors become one line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from reflexc import __version__
from reflexc.cli import check as check_commands
from reflexc.cli import compile as compile_commands
from reflexc.cli import evaluate as evaluate_commands
from reflexc.cli import learn as learn_commands
from reflexc.cli import review as review_commands
from reflexc.cli.console import console
from reflexc.errors import ReflexcError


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

    # In the order `reflexc --help` lists them: check, make, learn, measure, review.
    check_commands.add_commands(sub)
    compile_commands.add_commands(sub)
    learn_commands.add_commands(sub)
    evaluate_commands.add_commands(sub)
    review_commands.add_commands(sub)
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
