"""The `reflexc` command line: the parser, and the one place errors become one line."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from types import FrameType

from rich.text import Text

from reflexc import __version__
from reflexc.cli import check as check_commands
from reflexc.cli import compile as compile_commands
from reflexc.cli import evaluate as evaluate_commands
from reflexc.cli import learn as learn_commands
from reflexc.cli import review as review_commands
from reflexc.cli.console import console, visible
from reflexc.errors import SIGNALLED, ReflexcError

# The exit codes of a shell for a process ended by SIGINT and by SIGTERM (128 + the signal).
EXIT_SIGINT = 130
EXIT_SIGTERM = 143


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that every command's clean-up for Ctrl-C runs for it too:
    workers ended, temporary files removed, earlier outputs left whole."""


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
    received: list[int] = []
    try:
        with _stopping_on_signals(received):
            code = int(args.func(args))
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (Terminated)
        terminated = isinstance(exc, Terminated) or signal.SIGTERM in received
        _error_line("terminated" if terminated else "interrupted", "stopped; earlier outputs are unchanged")
        return EXIT_SIGTERM if terminated else EXIT_SIGINT
    except SystemExit as exc:  # a command that said what the interrupt left and exited 130
        if exc.code == EXIT_SIGINT and signal.SIGTERM in received:
            return EXIT_SIGTERM
        raise
    except ReflexcError as exc:
        _error_line("error", exc.render())
        return 1
    except OSError as exc:  # a disk full, a folder not writable: the file and the reason, no traceback
        where = f"{exc.filename}: " if exc.filename else ""
        _error_line("error", f"{where}{exc.strerror or exc}")
        return 1
    if signal.SIGTERM in received:  # a command that handled the interrupt itself
        return EXIT_SIGTERM
    return code


def _error_line(label: str, message: str) -> None:
    console.print(Text.assemble((f"{label}:", "red"), " ", visible(message)), highlight=False, soft_wrap=True)


# Python code that a C library calls back (pymunk's space queries, through cffi): an exception
# raised there is printed and swallowed, and the command would go on. There the signal is only
# noted; collection, learning and evaluation raise it at their next movement (stop_if_signalled).
_C_CALLBACK_CODE = ("/pymunk/", "/cffi/")


def _in_c_callback(frame: FrameType | None) -> bool:
    while frame is not None:
        if any(part in frame.f_code.co_filename for part in _C_CALLBACK_CODE):
            return True
        frame = frame.f_back
    return False


@contextmanager
def _stopping_on_signals(received: list[int]) -> Iterator[None]:
    """SIGINT raises KeyboardInterrupt and SIGTERM Terminated, once: a second signal while the
    command cleans up is noted, not raised, so the clean-up finishes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum: int, frame: FrameType | None) -> None:
        first = not received
        received.append(signum)
        if first:
            raised = Terminated if signum == signal.SIGTERM else KeyboardInterrupt
            SIGNALLED.append(raised)  # the long loops raise it at their next movement
            if not _in_c_callback(frame):
                raise raised()

    before = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in before.items():
            signal.signal(sig, handler)
        SIGNALLED.clear()


if __name__ == "__main__":
    sys.exit(main())
