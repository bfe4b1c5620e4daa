"""docs/tutorial.md works as written: every reflexc command in it runs, on the corridor robot
of examples/corridor/ (a robot module of the user's own, loaded from the spec's folder), and
the controller it writes loads by its path under `python -I`."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TUTORIAL = ROOT / "docs" / "tutorial.md"


def _commands() -> list[list[str]]:
    text = TUTORIAL.read_text(encoding="utf-8")
    blocks = re.findall(r"```sh\n(.*?)```", text, flags=re.S)
    return [shlex.split(line) for block in blocks for line in block.splitlines() if line.startswith(".venv/")]


def test_the_tutorial_runs_as_written(tmp_path: Path) -> None:
    commands = _commands()
    assert [c[1] for c in commands] == ["check", "collect", "compile", "learn", "evaluate"]
    for words in commands:
        args = [w.replace("build/", f"{tmp_path}/") for w in words[1:]]
        done = subprocess.run(
            [sys.executable, "-m", "reflexc.cli", *args],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=300,
        )
        assert done.returncode == 0, (words, done.stderr[-2000:])
        assert "Traceback" not in done.stderr
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "reflexc.cli",
            "explain",
            str(tmp_path / "corridor"),
            "--json",
            "--readings",
            "position=6.9,door_open=0,last=0",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert '"action": "push"' in out.stdout  # at the closed door, the door layer pushes


def test_the_controller_loads_by_its_path_under_isolated_python(tmp_path: Path) -> None:
    build = tmp_path / "corridor"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "reflexc.cli",
            "learn",
            "examples/corridor/corridor.rfx",
            "--transitions",
            "600",
            "-o",
            str(build),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    code = (
        "import importlib.util, sys\n"
        f"spec = importlib.util.spec_from_file_location('controller', {str(build / 'controller.py')!r})\n"
        "controller = importlib.util.module_from_spec(spec)\n"
        "spec.loader.exec_module(controller)\n"
        "print(controller.decide({'position': 9.8, 'door_open': 1, 'last': 1}))\n"
        "print(controller.decide({'position': 1.0, 'door_open': 1, 'last': 0}))\n"
    )
    run = subprocess.run([sys.executable, "-I", "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["None", "forward"]
