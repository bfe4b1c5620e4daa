"""`pip install reflexc` alone compiles logs and emits controllers; a missing extra is one line.

Each test runs the command line in a fresh interpreter where the extras' packages cannot be
imported (their sys.modules entries are None, which is how Python marks a module as absent).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from reflexc.robots.collect import collect
from reflexc.robots.parallel import write_log
from reflexc.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent
SPEC = str(ROOT / "specs" / "rover.rfx")
HIDDEN = ("pymunk", "numpy", "matplotlib", "gymnasium")


def without_extras(*args: str) -> subprocess.CompletedProcess[str]:
    code = (
        "import sys\n"
        f"for name in {HIDDEN!r}:\n"
        "    sys.modules[name] = None\n"
        "from reflexc.cli import main\n"
        f"sys.exit(main({list(args)!r}))\n"
    )
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)


@pytest.fixture(scope="module")
def log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("extras") / "rover.jsonl"
    write_log(load_spec(SPEC), path, 400, 2)
    assert sum(1 for _ in collect(load_spec(SPEC), 5, 2)) == 5  # the full install has the rover
    return path


def test_compile_and_emit_need_no_extra(log: Path, tmp_path: Path) -> None:
    out = tmp_path / "build"
    done = without_extras("compile", SPEC, "--logs", str(log), "-o", str(out), "--allow-partial", "--timings")
    assert done.returncode == 0, done.stderr
    assert (out / "controller.py").is_file() and (out / "knowledge.json").is_file()
    assert "generalize" in done.stderr  # the --timings table
    done = without_extras("emit", str(out), "-o", str(tmp_path / "again"))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "again" / "controller.py").read_bytes() == (out / "controller.py").read_bytes()
    for command in (["check", SPEC], ["inspect", str(out)], ["--help"], ["learn", "--help"]):
        done = without_extras(*command)
        assert done.returncode == 0, (command, done.stderr)


@pytest.mark.parametrize(
    ("command", "extra"),
    [
        (["collect", SPEC, "--transitions", "10", "-o", "never.jsonl"], "sim"),
        (["learn", SPEC, "--transitions", "10", "-o", "never"], "sim"),
        (["evaluate", SPEC, "--controller", "never"], "sim"),
    ],
)
def test_a_missing_extra_is_one_line_naming_it(command: list[str], extra: str) -> None:
    done = without_extras(*command)
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    assert f"pip install 'reflexc[{extra}]'" in done.stderr
    assert done.stderr.strip().startswith("error:")
    assert not (ROOT / "never.jsonl").exists() and not (ROOT / "never").exists()
