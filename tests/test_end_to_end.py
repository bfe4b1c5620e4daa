"""The whole path on the bundled rover, small: collect -> compile -> evaluate, as a user runs it."""

from __future__ import annotations

import json
import random
import subprocess
import sys
from pathlib import Path

import pytest

from reflexc.plan.executor import Executor
from reflexc.plan.store import load_network
from reflexc.runs.evaluate import load_controller

ROOT = Path(__file__).resolve().parent.parent
SPEC = str(ROOT / "specs" / "rover.rfx")


def reflexc(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "reflexc.cli", *args], capture_output=True, text=True, cwd=ROOT, timeout=300
    )


@pytest.fixture(scope="module")
def compiled(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rover")
    log = out / "rover.jsonl"
    done = reflexc("collect", SPEC, "--transitions", "600", "--seed", "3", "-o", str(log))
    assert done.returncode == 0, done.stderr
    done = reflexc("compile", SPEC, "--logs", str(log), "-o", str(out / "build"), "--allow-partial")
    assert done.returncode == 0, done.stderr
    return out


def test_collect_is_deterministic_and_valid(compiled: Path, tmp_path: Path) -> None:
    again = tmp_path / "again.jsonl"
    done = reflexc("collect", SPEC, "--transitions", "600", "--seed", "3", "-o", str(again))
    assert done.returncode == 0, done.stderr
    assert again.read_bytes() == (compiled / "rover.jsonl").read_bytes()
    lines = again.read_text().splitlines()
    assert json.loads(lines[0])["reflexc_log"] == 1
    assert len(lines) == 601


def test_compile_writes_knowledge_report_and_controller(compiled: Path) -> None:
    build = compiled / "build"
    for name in ("knowledge.json", "report.md", "controller.py"):
        assert (build / name).stat().st_size > 0
    assert "## Subgoal chain" in (build / "report.md").read_text()


def test_controller_answers_only_declared_actions_in_a_clean_process(compiled: Path, tmp_path: Path) -> None:
    # Copy the module alone into an empty folder and drive it with every logged state.
    (tmp_path / "controller.py").write_bytes((compiled / "build" / "controller.py").read_bytes())
    script = (
        "import json, sys\n"
        "sys.path.insert(0, '.')\n"  # -I leaves the script's folder off the path
        "import controller\n"
        "seen = set()\n"
        "for line in open(sys.argv[1]).read().splitlines()[1:]:\n"
        "    t = json.loads(line)\n"
        "    for key in ('before', 'after'):\n"
        "        seen.add(controller.decide(t[key]))\n"
        "print(json.dumps(sorted(a for a in seen if a is not None)))\n"
        "print(json.dumps(list(controller.ACTIONS)))\n"
    )
    (tmp_path / "drive.py").write_text(script)
    done = subprocess.run(
        [sys.executable, "-I", "drive.py", str(compiled / "rover.jsonl")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    answered, declared = (json.loads(part) for part in done.stdout.splitlines())
    assert answered and set(answered) <= set(declared)


def test_emitted_module_matches_the_in_memory_executor(compiled: Path) -> None:
    build = compiled / "build"
    network = load_network((build / "knowledge.json").read_text())
    executor = Executor(network)
    module = load_controller(build)
    rng = random.Random(7)
    for _ in range(3000):
        readings: dict[str, float] = {}
        for s in network.sensors:
            if s.quantization is None:
                readings[s.name] = rng.choice(s.domain)  # type: ignore[assignment]
            else:
                readings[s.name] = rng.uniform(-0.4, 0.4)
        ours = executor.decide_state(executor.quantize(readings))
        theirs = module.explain(readings)
        assert (theirs["action"], theirs["layer"]) == (ours.action, ours.layer), readings


def test_evaluate_prints_figures_for_learned_and_random(compiled: Path) -> None:
    done = reflexc(
        "evaluate", SPEC, "--controller", str(compiled / "build"), "--problems", "3", "--seed", "5", "--json"
    )
    assert done.returncode == 0, done.stderr
    rows = json.loads(done.stdout)
    assert [r["controller"] for r in rows] == [
        "learned (controller.py)",
        "uniformly random",
        "scripted (true state)",
    ]
    for r in rows:
        assert r["problems"] == 3 and 0 <= r["solved"] <= 3
        assert set(r) >= {"success_rate", "mean_commands", "mean_movements"}


def test_bad_spec_gives_a_positioned_error_and_no_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.rfx"
    bad.write_text('robot r "x"\nsensor a: bool\nsensor a: bool\n')
    done = reflexc("check", str(bad))
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    assert f"{bad}:3:" in done.stderr


def test_emitted_module_and_executor_give_the_same_outcomes_problem_by_problem(compiled: Path) -> None:
    from reflexc.plan.executor import CycleGuard
    from reflexc.runs.evaluate import ModulePolicy, evaluate
    from reflexc.spec import load_spec

    spec = load_spec(SPEC)
    build = compiled / "build"
    network = load_network((build / "knowledge.json").read_text())
    policies = {"module": ModulePolicy(load_controller(build)), "executor": CycleGuard(Executor(network))}
    module, executor = evaluate(spec, policies, problems=3, seed=11)
    assert module.episodes == executor.episodes


def test_learn_draws_the_loop_curve_of_every_relearned_controller(tmp_path: Path) -> None:
    out = tmp_path / "loop"
    done = reflexc(
        "learn", SPEC, "--transitions", "700", "--random-first", "400", "--round-size", "150",
        "--seed", "2", "--curve", "2", "--curve-every", "100", "--allow-partial", "-o", str(out),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    curve = json.loads((out / "loop_curve.json").read_text())
    points = curve["points"]
    # one point per compilation: after the 400 random ones, then after each round of 150
    assert [p["spent"] for p in points] == [400, 550, 700]
    for p in points:
        assert p["kept"] == p["spent"] and not p["faulty"]
        assert p["learned"]["problems"] == 2 and 0 <= p["learned"]["solved"] <= 2
    assert (out / "loop_curve.png").read_bytes()[:4] == b"\x89PNG"
    assert "the controller after each re-learning" in done.stdout + done.stderr


@pytest.mark.parametrize(
    ("option", "message"),
    [
        (["--transitions", "0"], "--transitions 0: give at least one movement"),
        (["--round-size", "0"], "--round-size 0: give at least one movement per round"),
        (["--curve", "-2"], "--curve -2: give 0 (no curve)"),
        (["--explore", "1.5"], "--explore 1.5: give a share between 0 and 1"),
    ],
)
def test_learn_refuses_numbers_out_of_range_before_any_work(
    tmp_path: Path, option: list[str], message: str
) -> None:
    out = tmp_path / "never"
    done = reflexc("learn", SPEC, *option, "-o", str(out))
    assert done.returncode != 0
    assert message in done.stderr and "Traceback" not in done.stderr
    assert not out.exists()
