"""Every broken spec under tests/specs/bad gives its own SpecError, at the right line and column."""

from __future__ import annotations

from pathlib import Path

import pytest

from reflexc.errors import SpecError
from reflexc.spec import MAX_SPEC_BYTES, load_spec, parse_spec

BAD = Path(__file__).resolve().parent / "specs" / "bad"

HEAD = (
    'robot bot "a test robot"\nsensor door: bool\nsensor angle: continuous sign deadband 0.1\naction push\n'
)

# file -> (a fragment of the message, line, column)
EXPECTED: dict[str, tuple[str, int, int]] = {
    "achieves_high.rfx": ("shut is a high-level action", 6, 7),
    "bad_comment.rfx": ("'#' must be followed by a space", 5, 1),
    "bins_unsorted.rfx": ("bin thresholds must increase: 0.5 is not above 1", 5, 58),
    "continuous_int_value.rfx": (
        "'1' is not a class of continuous sensor angle; its classes are -, 0, +",
        5,
        28,
    ),
    "continuous_no_quant.rfx": ("continuous sensor 'heat' needs a quantization", 5, 14),
    "dunder_name.rfx": ("'__init__' is a Python dunder name", 5, 8),
    "duplicate_action.rfx": ("'push' is already the name of the action declared at line 4", 5, 8),
    "duplicate_event.rfx": ("'wind' is already the name of the event declared at line 5", 6, 7),
    "duplicate_index.rfx": ("index #1 is already the index of sensor 'door'", 3, 8),
    "duplicate_sensor.rfx": ("'door' is already the name of the sensor declared at line 2", 5, 8),
    "missing_brace.rfx": ("expected ',' or '}', but found the end of the file", 5, 16),
    "missing_post.rfx": ("high-level action shut has no `post { ... }` block", 5, 30),
    "no_goal.rfx": ("the spec has no goal", 4, 12),
    "non_utf8.rfx": ("byte 0xe9 is not UTF-8 text", 1, 15),
    "parameter_type.rfx": ("tree_max_depth takes a whole number (default 6), not 2.5", 7, 22),
    "python_keyword.rfx": ("'import' is a Python keyword", 5, 8),
    "quant_on_bool.rfx": ("a sign quantization cannot apply to a bool sensor", 5, 18),
    "sensor_twice.rfx": ("sensor door is named twice in this goal", 5, 29),
    "syntax_kind.rfx": ("expected a sensor kind (bool, discrete, continuous), but found 'integer'", 5, 15),
    "unchanged_in_goal.rfx": ("`angle = **` (unchanged) only makes sense in a post pattern", 5, 18),
    "unchanged_in_pre.rfx": ("in the pre pattern use `door = *`", 5, 21),
    "unknown_escape.rfx": ("unknown escape '\\q'", 5, 28),
    "unknown_parameter.rfx": ("unknown learning parameter 'min_suport' (did you mean 'min_support'?)", 7, 5),
    "unknown_sensor.rfx": ("unknown sensor 'dor' in the goal (did you mean 'door'?)", 5, 8),
    "unreachable_goal.rfx": ("no transition can ever reach the goal's `lamp=0`", 8, 18),
    "unterminated_string.rfx": ("unterminated string", 1, 11),
    "value_outside_domain.rfx": ("2 is outside the domain of sensor door; its values are 0, 1", 5, 15),
}


def test_table_covers_every_bad_spec() -> None:
    assert sorted(p.name for p in BAD.glob("*.rfx")) == sorted(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_bad_spec(name: str) -> None:
    fragment, line, column = EXPECTED[name]
    path = BAD / name
    with pytest.raises(SpecError) as info:
        load_spec(path)
    error = info.value
    assert fragment in error.message
    assert error.position is not None
    assert (error.position.file, error.position.line, error.position.column) == (str(path), line, column)
    rendered = error.render().split("\n")
    assert rendered[0] == f"{path}:{line}:{column}: {error.message}"
    assert error.source_line is not None
    assert rendered[2] == "    " + " " * (column - 1) + "^"


@pytest.mark.parametrize(
    ("text", "fragment", "line", "column"),
    [
        ("", "the spec has no robot line", 1, 1),
        ("robot a\nrobot b\n", "a second robot declaration", 2, 1),
        ('robot bot "x"\nsensor door: bool\n', "declares no action", 2, 18),
        ("robot bot\naction push\ngoal { }\n", "declares no sensor", 3, 9),
        (HEAD + "goal { }\n", "the goal is empty", 5, 1),
        (HEAD + "goal { door = 0 }\ngoal { door = 1 }\n", "a second goal", 6, 1),
        (HEAD + "event gust\ngoal { door = 0 }\n", "event gust has no known transition", 5, 7),
        (HEAD + "action a2 { }\ngoal { door = 0 }\n", "has no `pre { ... }` block", 5, 11),
        (HEAD + "action a2 { pre {} pre {} post {} }\ngoal { door = 0 }\n", "a second `pre` block", 5, 20),
        (HEAD + "sensor d: discrete 5..1\ngoal { door = 0 }\n", "the range 5..1 is empty", 5, 20),
        (HEAD + "sensor d: discrete 0..1.5\ngoal { door = 0 }\n", "must be a whole number", 5, 23),
        (HEAD + "sensor d: discrete {0 = a, 0 = b}\ngoal { door = 0 }\n", "value 0 is listed twice", 5, 28),
        (HEAD + "sensor d: continuous sign deadband -1\ngoal { door = 0 }\n", "cannot be negative", 5, 36),
        (HEAD + "sensor d: continuous bins { near, far }\ngoal { door = 0 }\n", "needs `below X`", 5, 29),
        (HEAD + "sensor d: continuous bins { x below 1, x }\ngoal { door = 0 }\n", "used twice", 5, 40),
        (HEAD + "sensor d: continuous bins { 5 below 1, x }\ngoal { door = 0 }\n", "is not allowed", 5, 29),
        (HEAD + "sensor d: bool history history\ngoal { door = 0 }\n", "given twice", 5, 24),
        (HEAD + "goal sensor d: bool history\ngoal { door = 0 }\n", "both a goal sensor and a history", 5, 1),
        (HEAD + "goal { door in {0, 0} }\n", "listed twice", 5, 20),
        (HEAD + "goal { angle = 0.5 }\n", "not a class of continuous sensor angle", 5, 16),
        (HEAD + "goal { door = + }\n", "+ is outside the domain of sensor door", 5, 15),
        (HEAD + "goal { door = 0 }\ngiven selector door selects door\n", "cannot select itself", 6, 29),
        (HEAD + "goal { door = 0 }\ngiven selector doors selects angle\n", "unknown sensor 'doors'", 6, 16),
        (HEAD + "goal { door = 0 }\ngiven invariant door = * when { }\n", "must name values", 6, 17),
        (
            HEAD + "goal { door = 0 }\ngiven pull achieves door = 0 only when { }\n",
            "unknown action 'pull'",
            6,
            7,
        ),
        (HEAD + 'goal { door = 0 }\nlearning { fallback = "pull" }\n', "fallback names no action", 6, 23),
        (HEAD + "goal { door = 0 }\nlearning { min_support = 1 min_support = 2 }\n", "set twice", 6, 28),
        (HEAD + "goal { door = 0 }\nlearning { relearn_on_discrepancy = 1 }\n", "takes true or false", 6, 37),
        (HEAD + "goal { door = 0 }\nlearning { generalizer = dropping }\n", "a setting value", 6, 26),
        (HEAD + "goal { door = 0 }\nlearning { }\nlearning { }\n", "a second learning block", 7, 1),
        (HEAD + "goal { door = 0 }\nsimulator a { }\nsimulator b { }\n", "a second simulator block", 7, 1),
        (HEAD + "goal { door = 0 }\nsensor höhe: bool\n", "not safe to emit as a Python name", 6, 8),
        (HEAD + "goal { door = 0 }\nsensor d: discrete 0..99999\n", "at most 10000", 6, 20),
        (HEAD + "goal { door = 0 }\nsensor d: continuous sign deadband 1e999\n", "finite", 6, 36),
        (HEAD + "goal { door = 0 }\nsensor #" + "9" * 5000 + " d: bool\n", "at most 18 digits", 6, 8),
        (HEAD + "goal { door = 0 }\n@", "unexpected character '@'", 6, 1),
        (HEAD + "goal { door = 0 } sensor x", "expected ':', but found the end of the file", 5, 27),
        (HEAD + "goal { door == 0 }", "expected", 5, 14),
        ('robot bot "x"\r\nsensor door: bool\r\naction "a"\r\n', "expected a name", 3, 8),
    ],
)
def test_inline_errors(text: str, fragment: str, line: int, column: int) -> None:
    with pytest.raises(SpecError) as info:
        parse_spec(text, "t.rfx")
    error = info.value
    assert fragment in error.message, error.message
    assert error.position is not None
    assert (error.position.line, error.position.column) == (line, column), error.render()


def test_deep_nesting_and_long_lines_never_recurse() -> None:
    for text in (
        HEAD + "goal " + "{" * 100_000,
        HEAD + "goal { door in {" + ", ".join(["0"] * 50_000) + "} }",
        HEAD + "goal { door = 0 }\n" + "action a { pre { door = 1 } post { door = 0 } }\n" * 2000,
        "robot " + "x" * 500_000,
    ):
        with pytest.raises(SpecError) as info:
            parse_spec(text, "t.rfx")
        assert info.value.position is not None


def test_too_large_file_is_not_parsed(tmp_path: Path) -> None:
    path = tmp_path / "big.rfx"
    path.write_bytes(b"# padding\n" * (MAX_SPEC_BYTES // 10 + 1))
    with pytest.raises(SpecError) as info:
        load_spec(path)
    assert "larger than 1,000,000 bytes" in info.value.message
    assert info.value.position is not None and info.value.position.line == MAX_SPEC_BYTES // 10 + 1
    with pytest.raises(SpecError, match="larger than"):
        parse_spec("#" * (MAX_SPEC_BYTES + 1))


def test_missing_file_is_a_spec_error(tmp_path: Path) -> None:
    with pytest.raises(SpecError, match="cannot read spec"):
        load_spec(tmp_path / "nope.rfx")


def test_non_utf8_in_a_later_line(tmp_path: Path) -> None:
    path = tmp_path / "latin1.rfx"
    path.write_bytes(b'robot bot\nsensor d\xc3\xa4: bool "\xff"\n')
    with pytest.raises(SpecError) as info:
        load_spec(path)
    assert info.value.position is not None
    assert (info.value.position.line, info.value.position.column) == (2, 18)
    assert "0xff" in info.value.message
