"""The command line's console output: the two consoles and the progress bar every long command shows.

Only reflexc.cli prints; everything below it returns data or raises ReflexcError. Text reaches
the terminal as text: the consoles read no markup and no emoji codes (a spec's "[/bold]" or an
error position's ":100:" prints as written), and control characters print escaped; styles are
given with `style=` or rich Text.
"""

from __future__ import annotations

import re
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.text import Text

# C0 and C1 control characters but newline and tab, and DEL.
_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def visible(text: str) -> str:
    """`text` with each control character but newline and tab written as an escape, e.g. \\x1b."""
    return _CONTROL.sub(lambda m: repr(m.group())[1:-1], text)


class _PlainConsole(Console):
    """A console that prints every string as plain text, control characters escaped."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(markup=False, emoji=False, **kwargs)

    def render_str(self, text: str, **kwargs: Any) -> Text:
        kwargs["markup"] = False
        kwargs["emoji"] = False
        return super().render_str(visible(text), **kwargs)


console = _PlainConsole(stderr=True)  # progress, notes, warnings and errors
out = _PlainConsole()  # what a command answers: tables, JSON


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
    console.print(Text.assemble(("note:", "yellow"), " ", visible(message)), highlight=False)


def warning(message: str) -> None:
    """A warning on stderr: something the user should look at, the command going on."""
    console.print(Text(visible(f"warning: {message}"), style="yellow"), highlight=False)
