"""Progress for long commands when the output is not a terminal: one plain line per stage.

On a terminal the progress bar (reflexc.cli.console.progress_bar) shows it; redirected to a
file or a CI log the bar is hidden, and these lines say how far the command got.
"""

from __future__ import annotations

from reflexc.cli.console import console


def stage(message: str) -> None:
    """One line on stderr, only when stderr is not a terminal; printed as plain text."""
    if not console.is_terminal:
        console.print(message, highlight=False, markup=False, soft_wrap=True)
