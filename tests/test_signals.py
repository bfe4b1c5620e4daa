"""SIGTERM and SIGINT (Ctrl-C) on real `reflexc` processes: one line, exit 143/130, no process
left over, no temporary file, and the output of an earlier run byte for byte as it was."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SPEC = str(ROOT / "specs" / "rover.rfx")

pytest.importorskip("pymunk")
pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")


def _group(pgid: int) -> list[int]:
    """The live (not zombie) processes of a process group."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        if int(fields[2]) == pgid and fields[0] != "Z":
            pids.append(int(entry))
    return pids


def _loaded(pid: int, library: str) -> bool:
    try:
        return library in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


def _wait_for(what: str, ready: object, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if ready():  # type: ignore[operator]
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def _start(*args: str, cwd: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, "-m", "reflexc.cli", *args],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a shell gives a job
    )


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _stop(proc: subprocess.Popen[str], how: str) -> tuple[int, str]:
    if how == "SIGTERM":
        proc.send_signal(signal.SIGTERM)  # to the command alone, as `kill PID` or a scheduler does
    else:
        os.killpg(proc.pid, signal.SIGINT)  # to the whole group, as Ctrl-C does
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise AssertionError(f"reflexc did not end within 60 s of {how}") from None
    return proc.returncode, err


def _check_ended(proc: subprocess.Popen[str], code: int, err: str, how: str) -> None:
    assert code == (143 if how == "SIGTERM" else 130), err
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    # Off a terminal, long commands print one line per stage (learning: N of M ...) before it.
    *progress, last = lines
    assert all(line.startswith(("learning:", "collecting:")) for line in progress), err
    assert last.startswith("terminated:" if how == "SIGTERM" else "interrupted:"), err
    # Workers and multiprocessing's resource tracker end with the command, not later.
    _wait_for("the process group to end", lambda: not _group(proc.pid), timeout=15)


@pytest.mark.parametrize(("how", "jobs"), [("SIGTERM", 2), ("SIGINT", 2), ("SIGTERM", 1)])
def test_collect_stops_whole(tmp_path: Path, how: str, jobs: int) -> None:
    log = tmp_path / "log.jsonl"
    earlier = subprocess.run(
        [sys.executable, "-m", "reflexc.cli", "collect", SPEC, "--transitions", "30", "-o", str(log)],
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        capture_output=True,
        text=True,
        check=True,
    )
    assert earlier.returncode == 0
    before = _snapshot(tmp_path)
    proc = _start(
        "collect", SPEC, "--transitions", "5000000", "--jobs", str(jobs), "-o", str(log), cwd=tmp_path
    )
    # With two jobs: the parent, the resource tracker and two workers, the workers simulating.
    _wait_for("collecting", lambda: sum(_loaded(p, "pymunk") for p in _group(proc.pid)) >= jobs)
    time.sleep(0.5)  # into the writing of the new log (jobs 1) or the workers' loops
    code, err = _stop(proc, how)
    _check_ended(proc, code, err, how)
    assert _snapshot(tmp_path) == before  # the earlier log whole, no .part file beside it


@pytest.mark.parametrize("how", ["SIGTERM", "SIGINT"])
def test_learn_stops_whole(tmp_path: Path, how: str) -> None:
    out = tmp_path / "out"
    out.mkdir()
    # An earlier output folder: the files a learn or compile leaves, with contents of their own.
    for name in ("knowledge.json", "controller.py", "report.md", "transitions.jsonl", "network.dot"):
        (out / name).write_text(f"earlier {name}\n")
    before = _snapshot(tmp_path)
    proc = _start("learn", SPEC, "--transitions", "1000000", "-o", str(out), cwd=tmp_path)
    _wait_for("learning to start", lambda: _loaded(proc.pid, "pymunk"))
    time.sleep(1.0)  # into the loop of movements and compiles
    code, err = _stop(proc, how)
    _check_ended(proc, code, err, how)
    assert _snapshot(tmp_path) == before
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["knowledge.json", "controller.py", "report.md", "transitions.jsonl", "network.dot"]
    )


def test_collect_workers_end_when_their_parent_is_killed_outright(tmp_path: Path) -> None:
    # SIGKILL cannot be caught: the workers notice their parent is gone and stop themselves.
    proc = _start("collect", SPEC, "--transitions", "5000000", "--jobs", "2", "-o", "log.jsonl", cwd=tmp_path)
    _wait_for("two collecting workers", lambda: sum(_loaded(p, "pymunk") for p in _group(proc.pid)) >= 2)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)
    _wait_for("the workers to end", lambda: not _group(proc.pid), timeout=30)


def test_a_signal_swallowed_by_a_callback_is_raised_again_at_the_next_movement() -> None:
    # The handler notes the signal in reflexc.errors.SIGNALLED; the collection loop raises it.
    from reflexc.errors import SIGNALLED
    from reflexc.robots.collect import collect
    from reflexc.spec import load_spec

    spec = load_spec(SPEC)
    SIGNALLED.append(KeyboardInterrupt)
    try:
        with pytest.raises(KeyboardInterrupt):
            next(iter(collect(spec, 100, 1)))
    finally:
        SIGNALLED.clear()
    assert len(list(collect(spec, 3, 1))) == 3  # and with none noted, collection runs
