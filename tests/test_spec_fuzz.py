"""Mutated specs end in a Spec or a positioned SpecError, never in any other exception."""

from __future__ import annotations

import re
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reflexc.errors import SpecError
from reflexc.spec import parse_spec
from reflexc.spec.model import Spec

ROVER_TEXT = (Path(__file__).resolve().parent.parent / "specs" / "rover.rfx").read_text(encoding="utf-8")
# rover.rfx's strings hold no "# ", so dropping comments this simply is safe.
UNCOMMENTED = re.sub(r"#(?=\s)[^\n]*", "", ROVER_TEXT)
TOKENS = re.findall(r'"[^"\n]*"|#\d+|-?\d+(?:\.\d+)?|\w+|\*\*|!=|\.\.|\S', UNCOMMENTED)
# Pieces that are likely to stay nearly valid, so mutations reach the checks and not just the lexer.
PIECES = sorted(set(TOKENS)) + [
    "**",
    "*",
    "\n",
    " ",
    '"',
    "\\",
    "#",
    "{",
    "}",
    "-1",
    "0.5",
    "1e9",
    "\x00",
    "é",
]


def _outcome_is_clean(text: str) -> None:
    try:
        result = parse_spec(text, "fuzz.rfx")
    except SpecError as e:
        assert e.position is not None, e.message
        assert e.position.file == "fuzz.rfx" and e.position.line >= 1 and e.position.column >= 1
        assert e.message
        e.render()
    else:
        assert isinstance(result, Spec)


@st.composite
def char_mutations(draw: st.DrawFn) -> str:
    text = ROVER_TEXT
    for _ in range(draw(st.integers(1, 4))):
        at = draw(st.integers(0, len(text)))
        kind = draw(st.sampled_from(["delete", "insert", "replace"]))
        span = draw(st.integers(1, 12))
        piece = draw(st.sampled_from(PIECES) | st.text(max_size=3))
        if kind == "delete":
            text = text[:at] + text[at + span :]
        elif kind == "insert":
            text = text[:at] + piece + text[at:]
        else:
            text = text[:at] + piece + text[at + span :]
    return text


@st.composite
def token_mutations(draw: st.DrawFn) -> str:
    tokens = list(TOKENS)
    for _ in range(draw(st.integers(1, 3))):
        at = draw(st.integers(0, len(tokens) - 1))
        kind = draw(st.sampled_from(["delete", "insert", "replace", "duplicate"]))
        piece = draw(st.sampled_from(PIECES))
        if kind == "delete":
            del tokens[at]
        elif kind == "insert":
            tokens.insert(at, piece)
        elif kind == "replace":
            tokens[at] = piece
        else:
            tokens.insert(at, tokens[at])
    return " ".join(tokens)


def test_tokens_rejoined_still_parse() -> None:
    # The token mutations start from a valid spec, so what they break is what they changed.
    assert parse_spec(" ".join(TOKENS), "fuzz.rfx").sensor_names == parse_spec(ROVER_TEXT).sensor_names


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(char_mutations())
def test_character_mutations(text: str) -> None:
    _outcome_is_clean(text)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(token_mutations())
def test_token_mutations(text: str) -> None:
    _outcome_is_clean(text)
