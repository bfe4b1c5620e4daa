"""The error types every reflexc stage raises; a user sees their message, never a traceback."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Position:
    """Where in a source file something is: 1-based line and column."""

    file: str
    line: int
    column: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


class ReflexcError(Exception):
    """Root of every error reflexc reports to its user."""

    def __init__(self, message: str, position: Position | None = None, source_line: str | None = None):
        super().__init__(message)
        self.message = message
        self.position = position
        self.source_line = source_line

    def render(self) -> str:
        """The message as an editor-jumpable report: `file:line:col: message`, source line and caret."""
        if self.position is None:
            return self.message
        text = f"{self.position}: {self.message}"
        if self.source_line is not None:
            caret = " " * max(self.position.column - 1, 0) + "^"
            text += f"\n    {self.source_line.rstrip()}\n    {caret}"
        return text

    def __str__(self) -> str:
        return self.render()


class SpecError(ReflexcError):
    """A `.rfx` spec that does not parse or does not make sense."""


class LogError(ReflexcError):
    """A transition log that does not match its spec or is malformed."""


class SimulatorError(ReflexcError):
    """A simulator binding that cannot be honoured (e.g. a sensor it cannot provide)."""


class PlanError(ReflexcError):
    """Knowledge that does not yield a complete chain of subgoals to the goal."""


class ControllerError(ReflexcError):
    """Readings given to a controller that it cannot use (missing, unknown or non-numeric)."""


class MissingExtra(ReflexcError):
    """A part of reflexc whose optional dependencies are not installed."""


def need_extra(extra: str, what: str, *modules: str) -> None:
    """Raise MissingExtra, naming the extra to install, when one of `modules` cannot be imported.

    `pip install reflexc` alone compiles logs and emits controllers; the bundled rover
    (extra `sim`), the plots (`plots`) and the Gymnasium wrapper (`gym`) each need more.
    """
    from importlib.util import find_spec

    missing = [m for m in modules if find_spec(m) is None]
    if missing:
        raise MissingExtra(
            f"{what} needs {', '.join(missing)} (not installed here); "
            f"install the extra with: pip install 'reflexc[{extra}]'"
        )


# The exception a SIGINT or SIGTERM raised, once the command line's handler has raised it.
# Code run from C, such as a physics engine's callback, may swallow an exception raised while
# it runs (pymunk's callbacks print it and go on), so the long loops of collection, learning
# and evaluation call stop_if_signalled() once per movement and raise it again.
SIGNALLED: list[type[BaseException]] = []


def stop_if_signalled() -> None:
    """Raise the exception of a signal the command line received, if any (once per call)."""
    if SIGNALLED:
        raise SIGNALLED[0]()
