"""Hostile spec values: every learning parameter outside its LIMITS, control characters in
strings and overlong names are refused by the checker at their position."""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reflexc.errors import SpecError
from reflexc.spec import parse_spec
from reflexc.spec.checks import MAX_NAME
from reflexc.spec.model import LIMITS, PARAMETERS, Limits
from tests.test_spec_fuzz import _outcome_is_clean, char_mutations, token_mutations

HEAD = 'robot bot "a test robot"\nsensor door: bool\naction push\naction pull\ngoal { door = 1 }\n'


def _text(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    return repr(value)


def outside(default: object, limits: Limits) -> list[object]:
    """Values of the parameter's type that its limits refuse."""
    if limits.choices:
        return ["bogus", ""]
    if limits.action:
        return ["jump"]
    if isinstance(default, bool):
        return []
    kind = int if isinstance(default, int) else float
    out: list[object] = []
    if limits.low is not None:
        out.append(kind(limits.low) if limits.above else kind(limits.low - 1))
        out.append(kind(-5))
    if limits.high is not None:
        out.append(kind(limits.high + 1))
    return [v for v in out if not limits.allows(v)]  # type: ignore[arg-type]


CASES = [(name, value) for name, limits in LIMITS.items() for value in outside(PARAMETERS[name][0], limits)]


def test_every_parameter_has_limits_its_default_keeps() -> None:
    assert set(LIMITS) == set(PARAMETERS)
    for name, (default, _) in PARAMETERS.items():
        assert LIMITS[name].allows(default), name
        if not isinstance(default, bool):
            assert outside(default, LIMITS[name]), f"{name} takes any value of its type"


@pytest.mark.parametrize(("name", "value"), CASES)
def test_a_value_outside_its_limits_is_refused_at_its_position(name: str, value: object) -> None:
    text = HEAD + f"learning {{\n  {name} = {_text(value)}\n}}\n"
    with pytest.raises(SpecError) as info:
        parse_spec(text, "p.rfx")
    assert info.value.position is not None
    assert (info.value.position.line, info.value.position.column) == (7, len(name) + 6)
    assert name in info.value.message


@pytest.mark.parametrize(
    ("setting", "fragment"),
    [
        ("precondition_share = 7", "must be above 0 and at most 1, not 7"),
        ("min_support = -5", "must be from 1 to 1000000000, not -5"),
        ('generalizer = "bogus"', 'must be one of "contrast", "dropping", not "bogus"'),
        ("tree_prior_tries = -3", "must be above 0, not -3"),
        ("check_episodes = 0", "must be from 1 to 1000000000, not 0"),
    ],
)
def test_the_nonsense_values_of_the_issue(setting: str, fragment: str) -> None:
    with pytest.raises(SpecError, match=fragment):
        parse_spec(HEAD + f"learning {{ {setting} }}\n", "p.rfx")


@pytest.mark.parametrize("char", ["\x00", "\x1b", "\x07", "\r", "\t", "\x7f", "\x85"])
def test_control_characters_in_strings_are_refused_at_their_column(char: str) -> None:
    text = f'robot bot "a {char}bad" \nsensor door: bool\naction push\ngoal {{ door = 1 }}\n'
    with pytest.raises(SpecError, match="control character") as info:
        parse_spec(text, "c.rfx")
    assert info.value.position is not None
    assert (info.value.position.line, info.value.position.column) == (1, 14)


def test_escapes_still_give_newlines_and_tabs() -> None:
    spec = parse_spec('robot bot "a\\tb\\nc"\nsensor door: bool\naction push\ngoal { door = 1 }\n')
    assert spec.description == "a\tb\nc"


@pytest.mark.parametrize(
    "text",
    [
        HEAD.replace("sensor door", "sensor " + "d" * 230).replace("door = 1", "d" * 230 + " = 1"),
        HEAD.replace("action pull", "action " + "p" * (MAX_NAME + 1)),
        HEAD.replace("robot bot", "robot " + "b" * 300),
        HEAD.replace("sensor door: bool", "sensor door: discrete {0 = " + "n" * 100 + ", 1 = open}"),
    ],
)
def test_long_names_are_refused(text: str) -> None:
    with pytest.raises(SpecError, match=f"at most {MAX_NAME}") as info:
        parse_spec(text, "n.rfx")
    assert info.value.position is not None


def test_a_name_of_the_longest_length_is_taken() -> None:
    name = "s" * MAX_NAME
    spec = parse_spec(HEAD.replace("door", name))
    assert spec.sensor_names == (name,)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text(max_size=12))
def test_any_description_is_taken_whole_or_refused_at_a_position(piece: str) -> None:
    escaped = piece.replace("\\", "\\\\").replace('"', '\\"')
    text = f'robot bot "x{escaped}"\nsensor door: bool\naction push\ngoal {{ door = 1 }}\n'
    try:
        spec = parse_spec(text, "d.rfx")
    except SpecError as exc:
        assert exc.position is not None and exc.position.line >= 1
        assert any(ch in piece for ch in "\n") or any(ord(c) < 32 or 127 <= ord(c) < 160 for c in piece)
    else:
        assert spec.description == "x" + piece


@pytest.mark.slow
@settings(
    max_examples=int(os.environ.get("REFLEXC_FUZZ_EXAMPLES", "3000")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(char_mutations() | token_mutations())
def test_mutated_specs_long(text: str) -> None:
    _outcome_is_clean(text)
