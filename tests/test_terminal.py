"""What reaches the terminal is the user's text as written: no rich markup, no emoji codes,
control characters escaped."""

from __future__ import annotations

from pathlib import Path

import pytest

from reflexc.cli.console import visible
from reflexc.cli.main import main

SPEC = """robot bot "[/bold] and [bold red]x"
sensor door: bool "opens :100: times [/bold]"
action push
goal { door = 1 }
"""


def test_check_prints_spec_strings_as_written(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "markup.rfx"
    path.write_text(SPEC)
    assert main(["check", str(path)]) == 0
    printed = capsys.readouterr().out
    assert "[/bold] and [bold red]x" in printed.replace("\n", " ") or "[/bold]" in printed
    assert ":100:" in printed and "\N{HUNDRED POINTS SYMBOL}" not in printed


def test_an_error_position_prints_as_text(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "emoji_line100.rfx"
    path.write_text(SPEC.replace("goal { door = 1 }", "\n" * 96 + "goal { door = 7 }"))
    assert main(["check", str(path)]) == 1
    err = capsys.readouterr().err
    assert f"{path}:100:15:" in err
    assert "\N{HUNDRED POINTS SYMBOL}" not in err and "Traceback" not in err


def test_control_characters_print_escaped() -> None:
    assert visible("a\x1b[31mb\x00c\nd\te\x9b") == "a\\x1b[31mb\\x00c\nd\te\\x9b"
