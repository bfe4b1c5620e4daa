"""The command line's console output: the two consoles and the progress bar every long command shows.

Only reflexc.cli prints; everything below it returns data or raises ReflexcError.
"""

from __future__ import annotations

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

console = Console(stderr=True)  # progress, notes, warnings and errors
out = Console()  # what a command answers: tables, JSON


def progress_bar(on: Console | None = None) -> Progress:
    """Description, bar, done/total, a free `info` field and the time elapsed; hidden when the
    output is not a terminal."""
    target = console if on is None else on
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        console=target,
        transient=False,
        disable=not target.is_terminal,
    )


def note(message: str) -> None:
    """A note on stderr, e.g. that Graphviz is missing."""
    console.print(f"[yellow]note:[/yellow] {message}", highlight=False)
