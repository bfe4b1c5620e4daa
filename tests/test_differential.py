"""The emitted controller.py against the in-memory Executor, and against docs/reference/interfaces.md section 2.

Two learned networks are compiled once per module: the rover (by `reflexc.runs.learn.learn`,
1500 transitions, seed 2) and the three-band thermostat of examples/thermostat/three-bands.rfx,
from transition records of hand-written band-level dynamics rather than its robot (as
tests/toy.py does for its toy). Each
emitted module must give the Executor's action and active layer, and its explanation, on
100,000 seeded random readings that hit every quantization boundary and every discrete value,
and reject the bad readings among them, naming the sensor, as the Executor rejects them.
"""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import importlib.util
import json
import math
import os
import random
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

import reflexc
from reflexc.emit import emit_python
from reflexc.ir import Network, Record, SensorIR, quantize_readings
from reflexc.pipeline import compile_records
from reflexc.plan.executor import Executor
from reflexc.plan.network import Knowledge
from reflexc.runs.learn import learn
from reflexc.spec import load_spec, parse_spec
from reflexc.spec.model import Spec

ROOT = Path(__file__).resolve().parent.parent
READINGS = 100_000
BAD_SHARE = 0.03  # of the random readings, this share is corrupted in one sensor


# ---------------------------------------------------------------- the networks


@dataclasses.dataclass(frozen=True)
class Compiled:
    spec: Spec
    knowledge: Knowledge
    source: str
    module: ModuleType
    raw_readings: tuple[dict[str, Any], ...] = ()  # readings the robot logged, in order

    @property
    def network(self) -> Network:
        return self.knowledge.network


def import_source(source: str, directory: Path, name: str) -> ModuleType:
    """The emitted source imported from a file, as a user imports controller.py."""
    path = directory / f"{name}.py"
    path.write_text(source, encoding="utf-8")
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def rover(tmp_path_factory: pytest.TempPathFactory) -> Compiled:
    spec = load_spec(ROOT / "specs" / "rover.rfx")
    raw, knowledge, _ = learn(spec, 1500, seed=2)
    source = emit_python(knowledge.network)
    module = import_source(source, tmp_path_factory.mktemp("rover"), "rover_controller")
    logged = [dict(t.before) for t in raw] + [dict(raw[-1].after)]
    return Compiled(spec, knowledge, source, module, tuple(logged))


BANDS = ("cold", "comfy", "hot")


def thermostat_step(state: tuple[Any, ...], action: str, rng: random.Random) -> tuple[Any, ...]:
    """A room heater: warming raises the temperature a band when the window is shut, cooling
    lowers it; closing the window shuts it; now and then someone opens it again."""
    temperature, window_open, heater, _ = state
    band = BANDS.index(temperature)
    last = 0
    if action == "warm":
        heater, last = min(2, heater + 1), 1
        if window_open == 0 and rng.random() < 0.8:
            band = min(2, band + 1)
    elif action == "cool":
        heater, last = max(0, heater - 1), 2
        if rng.random() < 0.8:
            band = max(0, band - 1)
    elif action == "close_window":
        window_open = 0
    if window_open == 0 and rng.random() < 0.05:  # the event window_opened
        window_open = 1
    return (BANDS[band], window_open, heater, last)


def thermostat_records(n: int, seed: int) -> list[Record]:
    rng = random.Random(seed)
    records = []
    state: tuple[Any, ...] = ()
    for i in range(n):
        if i % 10 == 0:  # a new episode from a random state
            state = (rng.choice(BANDS), rng.choice((0, 1)), rng.choice((0, 1, 2)), 0)
        action = rng.choice(("warm", "cool", "close_window"))
        after = thermostat_step(state, action, rng)
        records.append(Record(state, action, after, i // 10, i % 10))
        state = after
    return records


@pytest.fixture(scope="module")
def thermostat(tmp_path_factory: pytest.TempPathFactory) -> Compiled:
    spec = load_spec(ROOT / "examples" / "thermostat" / "three-bands.rfx")
    knowledge = compile_records(spec, thermostat_records(1000, seed=1))
    assert knowledge.chain.complete and len(knowledge.network.layers) >= 2
    source = emit_python(knowledge.network)
    module = import_source(source, tmp_path_factory.mktemp("thermostat"), "thermostat_controller")
    return Compiled(spec, knowledge, source, module)


# ---------------------------------------------------------------- random readings


def boundary_points(s: SensorIR) -> list[float]:
    """The readings at which the sensor's quantization changes its answer, and just either side."""
    q = s.quantization
    assert q is not None
    edges = [-q.deadband, q.deadband] if q.kind == "sign" else list(q.thresholds)
    points = [0.0, -0.0]
    for edge in edges:
        points += [edge, math.nextafter(edge, -math.inf), math.nextafter(edge, math.inf)]
    return points


def random_value(rng: random.Random, s: SensorIR) -> Any:
    if s.quantization is None:
        value = rng.choice(s.domain)
        return float(value) if rng.random() < 0.05 else value  # 1.0 is a reading of 1, by the slow path
    points = boundary_points(s)
    roll = rng.random()
    if roll < 0.5:
        return rng.choice(points)
    if roll < 0.55:
        return int(rng.choice(points))  # an int reading of a continuous sensor
    if roll < 0.56:
        return rng.choice((math.inf, -math.inf))
    span = max(abs(p) for p in points) or 1.0
    return rng.uniform(-2 * span, 2 * span)


def corrupt(rng: random.Random, sensors: Sequence[SensorIR], readings: dict[str, Any]) -> str:
    """Spoil one sensor's reading (or add an unknown one); the name the error must carry."""
    s = rng.choice(sensors)
    kind = rng.randrange(7)
    if kind == 0:
        del readings[s.name]
    elif kind == 1:
        readings["no_such_sensor"] = 0.5
        return "no_such_sensor"
    elif kind == 2:
        readings[s.name] = rng.choice((True, False))
    elif kind == 3:
        readings[s.name] = math.nan
    elif kind == 4:
        readings[s.name] = rng.choice((str(readings[s.name]), None, [1]))
    elif s.quantization is None:
        readings[s.name] = rng.choice((max(s.domain) + 1, min(s.domain) - 1, 0.5, 300, -300))  # type: ignore[operator]
    else:
        readings[s.name] = 10**400  # too large for a float
    return s.name


def random_cases(net: Network, n: int, seed: int) -> list[tuple[dict[str, Any], str | None]]:
    """`n` readings, each with the sensor its error must name, or None when it is a good one."""
    rng = random.Random(f"differential:{seed}")
    cases = []
    for _ in range(n):
        readings = {s.name: random_value(rng, s) for s in net.sensors}
        keys = list(readings)
        rng.shuffle(keys)  # the order of the keys must not matter
        readings = {k: readings[k] for k in keys}
        bad = corrupt(rng, net.sensors, readings) if rng.random() < BAD_SHARE else None
        cases.append((readings, bad))
    return cases


def assert_agrees(compiled: Compiled, n: int) -> None:
    net, module = compiled.network, compiled.module
    executor = Executor(net)
    controller = module.Controller()
    seen_points: set[tuple[str, float]] = set()
    seen_values: set[tuple[str, Any]] = set()
    layers_seen: set[str | None] = set()
    for readings, bad in random_cases(net, n, seed=len(net.layers)):
        if bad is not None:
            with pytest.raises((KeyError, ValueError, OverflowError)):  # OverflowError: float(10**400)
                quantize_readings(net.sensors, readings)
            for call in (module.decide, module.explain, controller.step):
                with pytest.raises(module.ReadingError, match=repr(bad)):
                    call(readings)
            continue
        state = quantize_readings(net.sensors, readings)
        want = executor.decide_state(state)
        got = module.explain(readings)
        assert module.decide(readings) == want.action, readings
        assert controller.step(readings) == want.action, readings
        assert (got["action"], got["layer"], got["goal"]) == (want.action, want.layer, want.goal_reached), (
            readings
        )
        assert (got["subgoal"], tuple(got["path"]), tuple(got["suppressed"])) == (
            want.subgoal,
            want.path,
            want.suppressed,
        ), readings
        assert tuple(got["state"].values()) == state, readings
        layers_seen.add(want.layer)
        for s, value in zip(net.sensors, state):
            seen_values.add((s.name, value))
            if s.quantization is not None:
                seen_points.add((s.name, float(readings[s.name])))
    for s in net.sensors:  # every boundary and every value was tried
        if s.quantization is not None:
            assert all((s.name, p) in seen_points for p in boundary_points(s)), s.name
        assert {v for name, v in seen_values if name == s.name} == set(s.domain), s.name
    assert len(layers_seen) >= 2
    assert controller.checks > 0 or not net.metadata.get("predictions")


def test_rover_agrees_with_executor(rover: Compiled) -> None:
    assert_agrees(rover, READINGS)


def test_thermostat_agrees_with_executor(thermostat: Compiled) -> None:
    assert_agrees(thermostat, READINGS)


def test_trace_reports_what_the_counters_count(rover: Compiled) -> None:
    """Controller counts from _CHECKS; its trace words the same checks from PREDICTIONS itself."""
    module = rover.module
    records: list[dict[str, Any]] = []
    controller = module.Controller(trace=records.append)
    plain = module.Controller()
    readings = list(rover.raw_readings)[:3000]
    readings += [r for r, bad in random_cases(rover.network, 3000, seed=99) if bad is None]
    checks = discrepancies = 0
    for r in readings:
        assert controller.step(r) == plain.step(r) == module.decide(r)
        info = records[-1]
        checks += bool(info["predicted"])  # movements checked, and contradicted
        discrepancies += bool(info["contradicted"])
        assert (controller.checks, controller.discrepancies) == (checks, discrepancies)
        assert (plain.checks, plain.discrepancies) == (checks, discrepancies)
        if info["transition"] is None:  # no movement ended: nothing was checked
            assert info["predicted"] == {} and info["contradicted"] == []
    assert checks > 1000 and discrepancies > 0


# ---------------------------------------------------------------- docs/reference/interfaces.md section 2


FORBIDDEN = {"eval", "exec", "compile", "__import__"}


def test_rover_module_conforms(rover: Compiled, tmp_path: Path) -> None:
    source, spec, module = rover.source, rover.spec, rover.module
    tree = ast.parse(source, feature_version=(3, 9))
    for node in ast.walk(tree):
        assert not isinstance(node, (ast.Import, ast.ImportFrom))
        if isinstance(node, ast.Call):
            name = node.func.id if isinstance(node.func, ast.Name) else getattr(node.func, "attr", None)
            assert name not in FORBIDDEN
        assert not (isinstance(node, ast.Name) and node.id in FORBIDDEN)
    assert module.SENSORS == tuple(s.name for s in spec.sensors)
    assert module.ACTIONS == spec.action_names
    text = (ROOT / "specs" / "rover.rfx").read_bytes()
    assert module.METADATA["spec"] == spec.name == "rover"
    assert module.METADATA["spec_sha256"] == hashlib.sha256(text).hexdigest() == spec.source_sha256
    assert module.METADATA["transitions"] == rover.knowledge.transitions == 1500
    assert module.METADATA["reflexc_version"] == reflexc.__version__
    assert emit_python(rover.network) == source  # deterministic: the same bytes again
    info = module.explain(rover.raw_readings[0])
    assert {"layer", "subgoal", "action", "path"} <= set(info)
    assert isinstance(module.Controller().needs_relearning, bool)

    # In a clean interpreter (-I: no site, no PYTHON* variables, no script folder on the path),
    # from an empty folder, it imports nothing and answers as here.
    module_dir, empty = tmp_path / "module", tmp_path / "empty"
    module_dir.mkdir()
    empty.mkdir()
    (module_dir / "controller.py").write_text(source, encoding="utf-8")
    cases = [r for r, bad in random_cases(rover.network, 500, seed=5) if bad is None]
    script = (
        "import json, sys\n"
        "before = set(sys.modules)\n"
        "sys.path.insert(0, sys.argv[1])\n"
        "import controller\n"
        "imported = sorted(set(sys.modules) - before - {'controller'})\n"
        "answers = [[controller.decide(r), controller.explain(r)['layer']] for r in json.load(sys.stdin)]\n"
        "json.dump({'imported': imported, 'answers': answers, 'sensors': controller.SENSORS,\n"
        "           'metadata': controller.METADATA}, sys.stdout)\n"
    )
    done = subprocess.run(
        [sys.executable, "-I", "-c", script, str(module_dir)],
        input=json.dumps(cases),
        capture_output=True,
        text=True,
        cwd=empty,
        env={"PATH": os.environ.get("PATH", "")},
        check=True,
        timeout=60,
    )
    result = json.loads(done.stdout)
    assert result["imported"] == []
    assert tuple(result["sensors"]) == module.SENSORS
    assert result["metadata"] == json.loads(json.dumps(module.METADATA))
    executor = Executor(rover.network)
    for readings, (action, layer) in zip(cases, result["answers"]):
        want = executor.decide_state(quantize_readings(rover.network.sensors, readings))
        assert (action, layer) == (want.action, want.layer)
    assert os.listdir(empty) == []


# ---------------------------------------------------------------- a hostile spec, end to end

# Every description string carries quotes, triple quotes, backslashes, the spec language's
# escapes (\" \\ \n \t) and odd Unicode: a snowman, a robot face, a right-to-left override, a
# line separator. (A robot's name is an identifier by the spec language, so it carries none.)
TRIPLE = "'''"
HOSTILE_SPEC = "\n".join(
    [
        'robot cafe_bot "a \\"quoted\\" robot: \\"\\"\\" and ' + TRIPLE + ", a back\\\\slash, a\\nnewline, "
        'a\\ttab, \u2603 \U0001f916 \u202e \u2028 caf\u00e9"',
        'sensor level: continuous unit "\\"\\"\\"m\\\\" bins { low below -1.5, ok below 2, high }',
        '    "level \\"\\"\\" ' + TRIPLE + ' \\\\x41 \\\\N{BULLET} \\\\n"',
        'goal sensor done: bool "' + TRIPLE + '\\"\\"\\"\\\\ # not a comment"',
        'sensor mode: discrete {0 = idle, 1 = busy} history "mode\\\\n\\"); import os; (\\""',
        'action up "up \\"\\"\\"\\n"',
        'action down "down ' + TRIPLE + "\\\\" + TRIPLE + '"',
        "goal { done = 0 }",
        "learning { min_support = 3 }",
        "",
    ]
)


def hostile_records(n: int, seed: int) -> list[Record]:
    """up and down move the level a band; done is 0 exactly while the level is ok."""
    rng = random.Random(seed)
    bands = ("low", "ok", "high")
    records = []
    state: tuple[Any, ...] = ()
    for i in range(n):
        if i % 8 == 0:
            level = rng.choice(bands)
            state = (level, 0 if level == "ok" else 1, 0)
        action = rng.choice(("up", "down"))
        k = bands.index(state[0])
        k = min(2, k + 1) if action == "up" else max(0, k - 1)
        after = (bands[k], 0 if bands[k] == "ok" else 1, 1 if action == "up" else 0)
        records.append(Record(state, action, after, i // 8, i % 8))
        state = after
    return records


def test_hostile_spec_end_to_end(tmp_path: Path) -> None:
    spec = parse_spec(HOSTILE_SPEC, "hostile.rfx")
    assert '"""' in spec.description and "'''" in spec.description and "\u202e" in spec.description
    assert all(("\\" in s.description or "'''" in s.description) for s in spec.sensors)
    knowledge = compile_records(spec, hostile_records(400, seed=3))
    assert knowledge.chain.complete
    # A knowledge.json from elsewhere may name its spec anything: give it the description.
    network = dataclasses.replace(
        knowledge.network, metadata={**knowledge.network.metadata, "spec": spec.description}
    )
    source = emit_python(network)
    assert source.isascii() and source == emit_python(network)
    tree = ast.parse(source, feature_version=(3, 9))
    assert not any(isinstance(node, (ast.Import, ast.ImportFrom)) for node in ast.walk(tree))
    assert source.splitlines()[0].startswith("# Generated by reflexc")
    module = import_source(source, tmp_path, "hostile_controller")
    assert module.METADATA["spec"] == spec.description
    assert module.ACTIONS == ("up", "down")
    executor = Executor(network)
    for readings, bad in random_cases(network, 5000, seed=11):
        if bad is not None:
            with pytest.raises(module.ReadingError, match=repr(bad)):
                module.decide(readings)
            continue
        want = executor.decide_state(quantize_readings(network.sensors, readings))
        info = module.explain(readings)
        assert module.decide(readings) == want.action == info["action"]
        assert info["layer"] == want.layer and tuple(info["path"]) == want.path
