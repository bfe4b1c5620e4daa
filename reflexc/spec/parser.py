"""Syntax of `.rfx` specs: reading the file, the lark parse, and syntax errors phrased for humans."""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path
from typing import Any

import lark
from lark import Lark, Token, Transformer, v_args
from lark.lexer import PatternStr

from reflexc.errors import Position, SpecError
from reflexc.ir import ANY, EQ, IN, NE, UNCHANGED
from reflexc.spec.checks import (
    Declaration,
    RawAction,
    RawGiven,
    RawGoal,
    RawLiteral,
    RawPart,
    RawPattern,
    RawQuant,
    RawRobot,
    RawSensor,
    RawSetting,
    RawSettings,
    Word,
    build_spec,
)
from reflexc.spec.model import Spec

# A spec is a page or two of text; anything this large is a mistake (a log passed as a spec?),
# and refusing it up front keeps the parser's time and memory bounded.
MAX_SPEC_BYTES = 1_000_000

# Terminals as a reader would name them. Anonymous keyword terminals are phrased from
# their text (`'sensor'`), so only the named ones need an entry.
_PHRASES = {
    "NAME": "a name",
    "NUMBER": "a number",
    "STRING": 'a "string"',
    "INDEX": "a sensor index like #5",
    "PLUS": "'+'",
    "MINUS": "'-'",
    "GOAL_FLAG": "'goal'",
    "PRE": "'pre'",
    "POST": "'post'",
    "TRUE": "true",
    "FALSE": "false",
    "$END": "the end of the file",
}

# Sets of terminals that mean one thing to a reader; when all of a group are expected,
# the message names the group instead of listing its members.
_GROUPS: tuple[tuple[frozenset[str], str], ...] = (
    (
        frozenset({"ROBOT", "SENSOR", "GOAL_FLAG", "ACTION", "EVENT", "GIVEN", "LEARNING", "SIMULATOR"}),
        "a declaration (robot, sensor, goal sensor, action, event, goal, given, learning, simulator)",
    ),
    (frozenset({"BOOL", "DISCRETE", "CONTINUOUS"}), "a sensor kind (bool, discrete, continuous)"),
    (frozenset({"SIGN", "BINS"}), "a quantization (`sign deadband X` or `bins { ... }`)"),
    (frozenset({"PRE", "POST"}), "`pre { ... }` or `post { ... }`"),
    (frozenset({"NUMBER", "PLUS", "MINUS", "NAME"}), "a value (a number, +, - or a name)"),
    (
        frozenset({"NUMBER", "STRING", "TRUE", "FALSE"}),
        'a setting value (a number, a "string", true or false)',
    ),
)


@functools.lru_cache(maxsize=1)
def _lark() -> Lark:
    grammar = resources.files("reflexc.grammars").joinpath("reflex.lark").read_text(encoding="utf-8")
    return Lark(grammar, parser="lalr", lexer="contextual", propagate_positions=True, maybe_placeholders=True)


@functools.lru_cache(maxsize=1)
def _terminal_text() -> dict[str, str]:
    out = {}
    for term in _lark().terminals:
        if isinstance(term.pattern, PatternStr):
            out[term.name] = f"'{term.pattern.value}'"
    return out


def load_spec(path: str | Path) -> Spec:
    """Read, parse and check a `.rfx` file; every problem is a SpecError."""
    filename = str(path)
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_SPEC_BYTES + 1)
    except OSError as e:
        raise SpecError(f"cannot read spec {filename}: {e.strerror or e}") from None
    _check_size(data, filename)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise _decode_error(data, e.start, filename) from None
    return parse_spec(text, filename)


def parse_spec(text: str, filename: str = "<spec>") -> Spec:
    """Parse and check spec text; every problem is a SpecError with a position."""
    data = text.encode("utf-8", "surrogatepass")
    _check_size(data, filename)
    lines = text.split("\n")  # lark counts lines by \n alone
    # A byte-order mark is an editor's artefact, not part of the spec; blank it so columns stay put.
    body = " " + text[1:] if text.startswith("\ufeff") else text
    try:
        tree = _lark().parse(body)
    except lark.exceptions.UnexpectedInput as e:
        raise _syntax_error(e, body, filename, lines) from None
    declarations = _ToDeclarations(filename).transform(tree)
    return build_spec(declarations, text, filename, _end(text, filename))


def _check_size(data: bytes, filename: str) -> None:
    if len(data) > MAX_SPEC_BYTES:
        line = data.count(b"\n", 0, MAX_SPEC_BYTES) + 1
        column = MAX_SPEC_BYTES - (data.rfind(b"\n", 0, MAX_SPEC_BYTES) + 1) + 1
        raise SpecError(
            f"the spec is larger than {MAX_SPEC_BYTES:,} bytes and was not parsed; "
            "a spec is a short text (is this a log or a binary file?)",
            Position(filename, line, column),
        )


def _decode_error(data: bytes, start: int, filename: str) -> SpecError:
    line_start = data.rfind(b"\n", 0, start) + 1
    line_end = data.find(b"\n", start)
    line_bytes = data[line_start : line_end if line_end >= 0 else len(data)]
    column = len(data[line_start:start].decode("utf-8", "replace")) + 1
    return SpecError(
        f"byte 0x{data[start]:02x} is not UTF-8 text; save the spec as UTF-8",
        Position(filename, data.count(b"\n", 0, start) + 1, column),
        line_bytes.decode("utf-8", "replace"),
    )


def _end(text: str, filename: str) -> Position:
    """Just past the last non-blank character: where something missing at the end belongs."""
    stripped = text.rstrip()
    line = stripped.count("\n") + 1
    column = len(stripped) - (stripped.rfind("\n") + 1) + 1
    return Position(filename, line, column)


def _source(lines: list[str], line: int) -> str | None:
    return lines[line - 1] if 0 < line <= len(lines) else None


def _phrase_expected(expected: set[str]) -> str:
    names = set(expected)
    items = []
    for group, phrase in _GROUPS:
        if group <= names:
            items.append(phrase)
            names -= group
    texts = _terminal_text()
    items += sorted(_PHRASES.get(n) or texts.get(n) or n.lower() for n in names)
    if len(items) == 1:
        return items[0]
    return ", ".join(items[:-1]) + " or " + items[-1]


def _found(token: Token) -> str:
    if token.type == "$END":
        return "the end of the file"
    if token.type == "STRING":
        return "a string"
    return f"'{token}'"


def _syntax_error(
    e: lark.exceptions.UnexpectedInput, text: str, filename: str, lines: list[str]
) -> SpecError:
    if isinstance(e, lark.exceptions.UnexpectedToken):
        expected = set(e.accepts or e.expected)
        if e.token.type == "$END":
            pos = _end(text, filename)
        else:
            pos = Position(filename, e.token.line or 1, e.token.column or 1)
        message = f"expected {_phrase_expected(expected)}, but found {_found(e.token)}"
        if e.token.type == "$END" and "RBRACE" in expected:
            message += " (a `{` is never closed)"
        return SpecError(message, pos, _source(lines, pos.line))
    if isinstance(e, lark.exceptions.UnexpectedCharacters):
        pos = Position(filename, e.line, e.column)
        char = text[e.pos_in_stream] if e.pos_in_stream is not None else ""
        if char == '"':
            message = 'unterminated string: add the closing " before the end of the line'
        elif char == "#":
            message = (
                "'#' must be followed by a space to start a comment, or by digits to give a sensor's index "
                "(`sensor #5 name: ...`)"
            )
        else:
            allowed = set(e.allowed or ())
            message = f"unexpected character {char!r}"
            if allowed:
                message += f"; expected {_phrase_expected(allowed)}"
        return SpecError(message, pos, _source(lines, pos.line))
    pos = _end(text, filename)
    return SpecError("unexpected end of the file", pos, _source(lines, pos.line))


def _word(token: Token, filename: str) -> Word:
    return Word(str(token), Position(filename, token.line or 1, token.column or 1))


@v_args(meta=True)
class _ToDeclarations(Transformer):  # type: ignore[type-arg]
    """Parse tree to the checker's declarations; nothing lark-typed survives it."""

    def __init__(self, filename: str):
        super().__init__()
        self.filename = filename

    def w(self, token: Token | None) -> Word | None:
        return None if token is None else _word(token, self.filename)

    def ww(self, token: Token) -> Word:
        return _word(token, self.filename)

    def at(self, meta: Any) -> Position:
        return Position(self.filename, getattr(meta, "line", 1), getattr(meta, "column", 1))

    def start(self, meta: Any, children: list[Declaration]) -> list[Declaration]:
        return children

    def robot(self, meta: Any, c: list[Any]) -> RawRobot:
        return RawRobot(self.at(meta), self.ww(c[0]), self.w(c[1]))

    def sensor(self, meta: Any, c: list[Any]) -> RawSensor:
        goal, index, name, kind, unit, quant = c[:6]
        flags, description = c[6:-1], c[-1]
        kind_word, bounds, items = kind
        return RawSensor(
            self.at(meta),
            goal is not None,
            self.w(index),
            self.ww(name),
            kind_word,
            bounds,
            items,
            unit,
            quant,
            tuple(flags),
            self.w(description),
        )

    def bool_kind(self, meta: Any, c: list[Any]) -> tuple[Word, None, tuple[()]]:
        return Word("bool", self.at(meta)), None, ()

    def range_kind(self, meta: Any, c: list[Any]) -> tuple[Word, tuple[Word, Word], tuple[()]]:
        return Word("range", self.at(meta)), (self.ww(c[0]), self.ww(c[1])), ()

    def enum_kind(self, meta: Any, c: list[Any]) -> tuple[Word, None, tuple[tuple[Word, Word], ...]]:
        return Word("enum", self.at(meta)), None, tuple(item for item in c if item is not None)

    def enum_item(self, meta: Any, c: list[Any]) -> tuple[Word, Word]:
        return self.ww(c[0]), self.ww(c[1])

    def continuous_kind(self, meta: Any, c: list[Any]) -> tuple[Word, None, tuple[()]]:
        return Word("continuous", self.at(meta)), None, ()

    def unit(self, meta: Any, c: list[Any]) -> Word:
        return self.ww(c[0])

    def sign_quant(self, meta: Any, c: list[Any]) -> RawQuant:
        return RawQuant(Word("sign", self.at(meta)), deadband=self.ww(c[0]))

    def bins_quant(self, meta: Any, c: list[Any]) -> RawQuant:
        return RawQuant(Word("bins", self.at(meta)), bins=tuple(b for b in c if b is not None))

    def bin(self, meta: Any, c: list[Any]) -> tuple[Word, Word | None]:
        return c[0], self.w(c[1])

    def bin_label(self, meta: Any, c: list[Any]) -> Word:
        return self.ww(c[0])

    def sensor_flag(self, meta: Any, c: list[Any]) -> Word:
        return Word("history", self.at(meta))

    def action(self, meta: Any, c: list[Any]) -> RawAction:
        return self._action(meta, c, event=False)

    def event(self, meta: Any, c: list[Any]) -> RawAction:
        return self._action(meta, c, event=True)

    def _action(self, meta: Any, c: list[Any], event: bool) -> RawAction:
        name, description, body = c
        parts, body_pos = body if body is not None else (None, None)
        return RawAction(self.at(meta), event, self.ww(name), self.w(description), parts, body_pos)

    def transition(self, meta: Any, c: list[Any]) -> tuple[tuple[RawPart, ...], Position]:
        return tuple(c), self.at(meta)

    def transition_part(self, meta: Any, c: list[Any]) -> RawPart:
        which, pattern = c
        return RawPart(self.ww(which), pattern if pattern is not None else RawPattern((), self.at(meta)))

    def pattern(self, meta: Any, c: list[Any]) -> RawPattern:
        return RawPattern(tuple(lit for lit in c if lit is not None), self.at(meta))

    def eq(self, meta: Any, c: list[Any]) -> RawLiteral:
        return RawLiteral(self.ww(c[0]), EQ, (c[1],))

    def ne(self, meta: Any, c: list[Any]) -> RawLiteral:
        return RawLiteral(self.ww(c[0]), NE, (c[1],))

    def member(self, meta: Any, c: list[Any]) -> RawLiteral:
        return RawLiteral(self.ww(c[0]), IN, tuple(v for v in c[1:] if v is not None))

    def any(self, meta: Any, c: list[Any]) -> RawLiteral:
        return RawLiteral(self.ww(c[0]), ANY, ())

    def unchanged(self, meta: Any, c: list[Any]) -> RawLiteral:
        return RawLiteral(self.ww(c[0]), UNCHANGED, ())

    def value(self, meta: Any, c: list[Any]) -> Word:
        return self.ww(c[0])

    def goal(self, meta: Any, c: list[Any]) -> RawGoal:
        pos = self.at(meta)
        return RawGoal(pos, c[0] if c[0] is not None else RawPattern((), pos))

    def given_selector(self, meta: Any, c: list[Any]) -> RawGiven:
        targets = tuple(self.ww(t) for t in c[1:] if t is not None)
        return RawGiven(self.at(meta), "selector", selector=self.ww(c[0]), targets=targets)

    def given_invariant(self, meta: Any, c: list[Any]) -> RawGiven:
        pos = self.at(meta)
        condition = c[1] if c[1] is not None else RawPattern((), pos)
        return RawGiven(pos, "invariant", effect=c[0], condition=condition)

    def given_achieves(self, meta: Any, c: list[Any]) -> RawGiven:
        pos = self.at(meta)
        condition = c[2] if c[2] is not None else RawPattern((), pos)
        return RawGiven(pos, "achieves", action=self.ww(c[0]), effect=c[1], condition=condition)

    def learning(self, meta: Any, c: list[Any]) -> RawSettings:
        return RawSettings(self.at(meta), None, tuple(c))

    def simulator(self, meta: Any, c: list[Any]) -> RawSettings:
        return RawSettings(self.at(meta), self.ww(c[0]), tuple(c[1:]))

    def setting(self, meta: Any, c: list[Any]) -> RawSetting:
        return RawSetting(self.ww(c[0]), c[1])

    def setting_value(self, meta: Any, c: list[Any]) -> Word:
        return self.ww(c[0])
