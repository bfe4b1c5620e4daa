"""Tests of the Python code emitter: run what it emits and hold it to a reference interpreter.

The golden file tests/golden/tiny_controller.py is the emitted source of `emit_fixtures.tiny()`;
after an intended change of the output, regenerate it with

    REFLEXC_REGEN_GOLDEN=1 .venv/bin/pytest tests/test_emit.py -k golden

and review the diff.
"""

from __future__ import annotations

import ast
import glob
import json
import math
import os
import random
import re
import shutil
import subprocess
import sys
import types
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable

import pytest

from reflexc.emit import emit_python
from reflexc.ir import (
    ANY,
    EQ,
    IN,
    NE,
    UNCHANGED,
    Layer,
    Leaf,
    Literal,
    Network,
    Pattern,
    Quantization,
    SensorIR,
    Split,
    Tree,
)
from tests import emit_fixtures as fx

GOLDEN = Path(__file__).parent / "golden" / "tiny_controller.py"
EXPLAIN_KEYS = (
    "goal",
    "layer",
    "layer_index",
    "subgoal",
    "action",
    "path",
    "node",
    "suppressed",
    "declined",
    "state",
)


# ---------------------------------------------------------------- reference interpreter, from the semantics


class RefError(ValueError):
    pass


def ref_quantize(net: Network, readings: dict[str, Any]) -> dict[str, Any]:
    names = [s.name for s in net.sensors]
    for name in names:
        if name not in readings:
            raise RefError(name)
    for key in readings:
        if key not in names:
            raise RefError(key)
    state: dict[str, Any] = {}
    for s in net.sensors:
        raw = readings[s.name]
        if isinstance(raw, bool) or not isinstance(raw, (int, float)) or math.isnan(raw):
            raise RefError(s.name)
        q = s.quantization
        if q is None:
            if math.isinf(raw) or int(raw) != raw or int(raw) not in s.domain:
                raise RefError(s.name)
            state[s.name] = int(raw)
        elif q.kind == "sign":
            x = float(raw)
            state[s.name] = "-" if x < -q.deadband else "+" if x > q.deadband else "0"
        else:
            x = float(raw)
            state[s.name] = next((lab for t, lab in zip(q.thresholds, q.labels) if x < t), q.labels[-1])
    return state


def ref_holds(lit: Literal, value: Any) -> bool:
    if lit.op == EQ:
        return value == lit.values[0]
    if lit.op == NE:
        return value != lit.values[0]
    if lit.op == IN:
        return value in lit.values
    assert lit.op in (ANY, UNCHANGED)
    return True


def ref_walk(node: Split | Leaf, state: dict[str, Any]) -> tuple[str | None, list[str], str]:
    path = []
    while isinstance(node, Split):
        value = state[node.sensor]
        for branch, child in node.branches:
            if branch == value:
                path.append(f"{node.sensor}={value}")
                node = child
                break
        else:
            path.append(f"{node.sensor}={value} (default)")
            node = node.default
    return node.action, path, node.node_id


def ref_explain(net: Network, readings: dict[str, Any]) -> dict[str, Any]:
    state = ref_quantize(net, readings)
    out: dict[str, Any] = {k: None for k in EXPLAIN_KEYS}
    out.update(goal=False, path=[], suppressed=[], declined=[], state=state)
    if all(ref_holds(lit, state[lit.sensor]) for lit in net.goal.literals):
        out["goal"] = True
        return out
    active = None
    for i, layer in enumerate(net.layers):
        condition = all(ref_holds(lit, state[lit.sensor]) for lit in layer.condition.literals)
        if not condition or ref_holds(layer.subgoal, state[layer.subgoal.sensor]):
            continue
        if active is not None:  # matched after the active layer: suppressed, its tree not consulted
            out["suppressed"].append(layer.name)
            continue
        action: str | None
        path: list[str]
        node: str | None
        if layer.action is not None:
            action, path, node = layer.action, [], None
        else:
            assert layer.tree is not None
            action, path, node = ref_walk(layer.tree.root, state)
            path = [*path, f"leaf {node}"]
        if action is None:
            out["declined"].append(layer.name)
        else:
            active = layer
            out.update(layer=layer.name, layer_index=i, subgoal=str(layer.subgoal), action=action, path=path)
            out["node"] = node
    if active is None:
        out["action"] = net.fallback
    return out


# ---------------------------------------------------------------- helpers


def load(source: str, name: str = "controller") -> types.ModuleType:
    module = types.ModuleType(name)
    exec(compile(source, f"<{name}>", "exec"), module.__dict__)
    return module


def random_reading(rng: random.Random, s: SensorIR) -> float:
    q = s.quantization
    if q is None:
        value = rng.choice(s.domain)
        assert isinstance(value, int)
        return float(value) if rng.random() < 0.2 else value
    if q.kind == "sign":
        d = q.deadband
        points = [-d, d, 0.0, -0.0, math.nextafter(d, math.inf), math.nextafter(-d, -math.inf), 0]
    else:
        points = [*q.thresholds, *(math.nextafter(t, -math.inf) for t in q.thresholds)]
        points += [int(t) for t in q.thresholds]
    if rng.random() < 0.5:
        return rng.choice(points)
    return rng.uniform(-3.0, 3.0) * (1 + max((abs(p) for p in points), default=1.0))


def random_readings(net: Network, n: int, seed: int = 1) -> list[dict[str, Any]]:
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        readings = {s.name: random_reading(rng, s) for s in net.sensors}
        if net.sensors[0].name == "b0":  # the deep chain: mostly ones, so that walks go deep
            readings.update({s.name: int(rng.random() < 0.97) for s in net.sensors})
        out.append(readings)
    return out


def assert_same(net: Network, got_action: Any, got_info: dict[str, Any], readings: dict[str, Any]) -> None:
    want = ref_explain(net, readings)
    assert got_action == want["action"], readings
    assert {k: got_info[k] for k in EXPLAIN_KEYS} == want, readings


def python39() -> str | None:
    """A CPython 3.9 interpreter to run emitted modules with, if this machine has one."""
    home = os.path.expanduser("~/.pyenv/versions/3.9*/bin/python3.9")
    candidates = [*sorted(glob.glob(home)), shutil.which("python3.9")]
    return next((c for c in candidates if c and "shims" not in c), None)


# ---------------------------------------------------------------- running what is emitted


@pytest.mark.parametrize("name", sorted(fx.NETWORKS))
def test_exec_matches_reference(name: str) -> None:
    net = fx.NETWORKS[name]()
    module = load(emit_python(net))
    for readings in random_readings(net, 3000):
        action = module.decide(readings)
        assert_same(net, action, module.explain(readings), readings)


SUBPROCESS_SCRIPT = r"""
import json, sys
before = set(sys.modules)
sys.path.insert(0, sys.argv[1])
import controller
imported = sorted(set(sys.modules) - before - {"controller"})
out = []
for readings in json.load(sys.stdin):
    out.append([controller.decide(readings), controller.explain(readings)])
json.dump({"imported": imported, "answers": out, "version": list(sys.version_info[:2])}, sys.stdout)
"""

INTERPRETERS = [pytest.param(sys.executable, id="this-python")]
INTERPRETERS.append(
    pytest.param(
        python39(), id="python3.9", marks=pytest.mark.skipif(python39() is None, reason="no python3.9")
    )
)


@pytest.mark.parametrize("interpreter", INTERPRETERS)
@pytest.mark.parametrize("name", ["rover", "odd", "deep", "deep50"])
def test_clean_subprocess_matches_reference(name: str, interpreter: str, tmp_path: Path) -> None:
    net = fx.NETWORKS[name]()
    module_dir, empty = tmp_path / "module", tmp_path / "empty"
    module_dir.mkdir()
    empty.mkdir()
    (module_dir / "controller.py").write_text(emit_python(net), encoding="ascii")
    cases = random_readings(net, 1000, seed=7)
    done = subprocess.run(
        [interpreter, "-I", "-c", SUBPROCESS_SCRIPT, str(module_dir)],
        input=json.dumps(cases),
        capture_output=True,
        text=True,
        cwd=empty,
        env={"PATH": os.environ.get("PATH", "")},
        check=True,
        timeout=60,
    )
    result = json.loads(done.stdout)
    assert result["imported"] == []  # the controller imports nothing at all
    for readings, (action, info) in zip(cases, result["answers"]):
        assert_same(net, action, info, readings)
    assert os.listdir(empty) == []


def test_nested_depth_limit() -> None:
    at_limit = emit_python(fx.deep(50))
    # Every controller carries _walk(); only a tree over the limit calls it, on its table.
    assert "_walk(_LAYER_0_TABLE" not in at_limit and "if v_b49 == 1:" in at_limit
    over = emit_python(fx.deep(51))
    assert "_walk(_LAYER_0_TABLE" in over and "if v_b0 ==" not in over
    # Deep trees neither break the emitter (no recursion) nor the module.
    net = fx.deep(2500)
    module = load(emit_python(net))
    ones = {s.name: 1 for s in net.sensors}
    assert module.decide(dict(ones, done=0)) == "stop"
    assert module.explain(dict(ones, done=0))["path"][-1] == "leaf end"
    assert module.decide(dict(ones, done=0, b1200=0)) == "right"


# ---------------------------------------------------------------- the shape of the emitted source


@pytest.mark.parametrize("name", sorted(fx.NETWORKS))
def test_deterministic(name: str) -> None:
    assert emit_python(fx.NETWORKS[name]()) == emit_python(fx.NETWORKS[name]())


def test_metadata_order_does_not_matter() -> None:
    net = fx.rover()
    shuffled = dict(reversed(list(net.metadata.items())))
    shuffled["predictions"] = dict(reversed(list(net.metadata["predictions"].items())))  # type: ignore[attr-defined]
    assert emit_python(Network(net.sensors, net.actions, net.goal, net.layers, net.fallback, shuffled)) == (
        emit_python(net)
    )


FORBIDDEN_CALLS = {
    "eval",
    "exec",
    "compile",
    "__import__",
    "open",
    "getattr",
    "setattr",
    "globals",
    "vars",
    "input",
}


@pytest.mark.parametrize("name", sorted(fx.NETWORKS))
def test_source_imports_and_calls_nothing_risky(name: str) -> None:
    source = emit_python(fx.NETWORKS[name]())
    assert source.isascii()
    tree = ast.parse(source, feature_version=(3, 9))
    functions = {node.name: node for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)}
    for node in ast.walk(tree):
        assert not isinstance(node, (ast.Import, ast.ImportFrom, ast.Global, ast.Nonlocal, ast.Lambda))
        assert not isinstance(node, ast.AnnAssign) and not getattr(node, "returns", None)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            assert node.func.id not in FORBIDDEN_CALLS
    for fname, fdef in functions.items():  # no recursion
        calls = {
            n.func.id for n in ast.walk(fdef) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
        }
        assert fname not in calls
    assert ast.get_docstring(tree)
    assert (
        source.splitlines()[0].startswith("# Generated by reflexc")
        and "DO NOT EDIT" in source.splitlines()[0]
    )


def test_banner_and_constants() -> None:
    net = fx.rover()
    source = emit_python(net)
    module = load(source)
    assert "# spec: 'rover'" in source and "# transitions learned from: 4321" in source
    assert module.SENSORS == tuple(s.name for s in net.sensors)
    assert module.ACTIONS == net.actions
    expected = {k: v for k, v in net.metadata.items() if k != "predictions"}
    assert module.METADATA == {**expected, "layer_count": 6}
    assert module.PREDICTIONS == net.metadata["predictions"]
    assert module.RESTART_FRACTION == 0.25
    assert module.LAYERS == tuple(layer.name for layer in net.layers)
    # every branch can be found from its layer and node id
    assert "return ('back', 3)  # layer 1 'approach', node 1.1.2 (samples 2, successes 1)" in source
    assert "# layer 4 'find', node 4.3: tests tactile" in source


def test_golden_file() -> None:
    source = emit_python(fx.tiny())
    if os.environ.get("REFLEXC_REGEN_GOLDEN"):
        GOLDEN.parent.mkdir(exist_ok=True)
        GOLDEN.write_text(source, encoding="ascii")
    assert source == GOLDEN.read_text(encoding="ascii"), "emitted source changed; see this module's docstring"


def test_decide_is_pure() -> None:
    net = fx.rover()
    module = load(emit_python(net))
    snapshot = {k: repr(v) for k, v in vars(module).items() if k != "__builtins__"}
    for readings in random_readings(net, 300):
        module.decide(readings)
        module.explain(readings)
    assert {k: repr(v) for k, v in vars(module).items() if k != "__builtins__"} == snapshot


# ---------------------------------------------------------------- readings the controller cannot use


def rover_readings() -> dict[str, Any]:
    return {"delivered": 0, "carried": 1, "seen": 1, "tactile": 0, "angle": 0.1, "dist": 3.0, "prev_move": 1}


@pytest.mark.parametrize(
    ("change", "sensor"),
    [
        ({"dist": None}, "dist"),  # None here means: remove the key
        ({"bogus": 1.0}, "bogus"),
        ({"angle": "0.5"}, "angle"),
        ({"angle": float("nan")}, "angle"),
        ({"angle": True}, "angle"),
        ({"tactile": 5}, "tactile"),
        ({"tactile": 1.5}, "tactile"),
        ({"tactile": float("inf")}, "tactile"),
        ({"tactile": float("nan")}, "tactile"),
        ({"carried": False}, "carried"),
        ({"seen": [1]}, "seen"),
        ({"dist": 10**400}, "dist"),
    ],
)
def test_bad_reading_names_the_sensor(change: dict[str, Any], sensor: str) -> None:
    module = load(emit_python(fx.rover()))
    readings = rover_readings()
    for key, value in change.items():
        if value is None:
            del readings[key]
        else:
            readings[key] = value
    for call in (module.decide, module.explain, module.Controller().step):
        with pytest.raises(module.ReadingError, match=repr(sensor)) as caught:
            call(readings)
        assert isinstance(caught.value, ValueError)
    if sensor != "dist" or "dist" not in readings:  # the reference's float() overflows on 10**400
        with pytest.raises(RefError):
            ref_quantize(fx.rover(), readings)


def test_missing_and_unknown_sensors_are_key_errors_too() -> None:
    # Like reflexc.ir.quantize_readings, which raises KeyError for them, but with a plain message.
    module = load(emit_python(fx.rover()))
    readings = rover_readings()
    del readings["seen"]
    with pytest.raises(KeyError) as caught:
        module.decide(readings)
    assert str(caught.value) == "missing reading for sensor 'seen'"
    with pytest.raises(module.SensorNameError, match="unknown sensor 'aaa'"):
        module.decide(dict(rover_readings(), zzz=1, aaa=2))
    with pytest.raises(module.ReadingError) as value_error:
        module.decide(dict(rover_readings(), tactile=7))
    assert not isinstance(value_error.value, KeyError)
    assert str(value_error.value) == "sensor 'tactile': reading 7 is not one of [0, 1, 2]"


def test_a_mapping_that_invents_readings_still_misses_them() -> None:
    # A defaultdict's [] would invent a 0 for any sensor: read by presence, so a missing sensor
    # is always the error, and the readings are left as they were.
    import collections

    module = load(emit_python(fx.rover()))
    for call in (module.decide, module.explain, module.Controller().step):
        empty: collections.defaultdict[str, int] = collections.defaultdict(int)
        with pytest.raises(module.SensorNameError, match="^missing reading for sensor 'delivered'$"):
            call(empty)
        assert len(empty) == 0
        partial = collections.defaultdict(int, rover_readings())
        del partial["seen"]
        with pytest.raises(module.SensorNameError, match="^missing reading for sensor 'seen'$"):
            call(partial)
        assert "seen" not in partial
        swapped = collections.defaultdict(int, rover_readings(), bogus=1)
        del swapped["seen"]  # as many keys as sensors, one of them wrong
        with pytest.raises(module.SensorNameError, match="^missing reading for sensor 'seen'$"):
            call(swapped)
    full = collections.defaultdict(int, rover_readings())
    assert module.decide(full) == module.decide(rover_readings())


def test_not_a_mapping() -> None:
    module = load(emit_python(fx.rover()))
    for readings in ([1, 2, 3], None, "delivered"):
        with pytest.raises(module.ReadingError, match="mapping"):
            module.decide(readings)


def test_reading_types_accepted() -> None:
    module = load(emit_python(fx.rover()))
    readings = dict(rover_readings(), tactile=0.0, angle=0, dist=3)
    assert module.decide(readings) == module.decide(rover_readings())
    assert module.explain(dict(readings, angle=float("inf")))["state"]["angle"] == "+"


# ---------------------------------------------------------------- Controller


def test_step_equals_decide_along_a_run() -> None:
    net = fx.rover()
    module = load(emit_python(net))
    traced: list[dict[str, Any]] = []
    controller = module.Controller(trace=traced.append)
    cases = random_readings(net, 2000, seed=3)
    for readings in cases:
        assert controller.step(readings) == module.decide(readings)
    assert len(traced) == len(cases)
    for info, readings in zip(traced, cases):
        assert info["action"] == module.decide(readings)
        assert {"transition", "predicted", "contradicted", *EXPLAIN_KEYS} <= set(info)
    assert controller.checks > 0
    assert 0 <= controller.discrepancies <= controller.checks


def test_step_on_held_readings_counts_as_with_a_trace() -> None:
    # step() answers a state held from the last step at once, without a trace; with one it does
    # the whole step each time. Both must count the same checks and answer the same, through
    # held readings, act()'s escapes and reset().
    net = fx.rover()
    module = load(emit_python(replace(net, metadata={**net.metadata, "cycle_escape": "left"})))
    rng = random.Random(5)
    few = random_readings(net, 6, seed=4)  # few states, so that they repeat and cycles form
    cases = [rng.choice(few) for _ in range(3000)]
    plain, traced = module.Controller(), module.Controller(trace=lambda info: None)
    for k, readings in enumerate(cases):
        for _ in range(rng.choice((1, 1, 2, 5))):
            how = rng.random()
            if how < 0.02:
                plain.reset()
                traced.reset()
            elif how < 0.5:
                assert plain.act(readings) == traced.act(readings)
            else:
                assert plain.step(readings) == traced.step(readings) == module.decide(readings)
            assert (plain.checks, plain.discrepancies, plain.cycles) == (
                traced.checks,
                traced.discrepancies,
                traced.cycles,
            ), k
    assert plain.checks > 50 and plain.cycles > 0
    # After reset() the same state starts a movement, which the next state ends and checks.
    aiming = dict(rover_readings(), dist=1.0, angle=1.0)
    controller = module.Controller()
    assert controller.step(aiming) == "left"
    controller.reset()
    assert controller.step(aiming) == "left"
    controller.step(dict(aiming, angle=-1.0))
    assert (controller.checks, controller.discrepancies) == (1, 1)
    # After an escape, the same state starts the decided movement again, as with a trace.
    ahead = dict(aiming, angle=0.0)
    for controller in (module.Controller(), module.Controller(trace=lambda info: None)):
        assert [controller.act(ahead) for _ in range(4)] == ["forward"] * 3 + ["left"]
        assert controller.step(ahead) == "forward"
        controller.step(dict(ahead, dist=0.2))
        assert (controller.checks, controller.discrepancies) == (1, 0)


def test_knowledge_checks() -> None:
    module = load(emit_python(fx.rover()))
    traced: list[Any] = []
    controller = module.Controller(trace=traced.append)
    aiming = dict(rover_readings(), dist=1.0)  # carried, not facing the ball: layer 'aim'
    assert controller.step(dict(aiming, angle=1.0)) == "left"
    # A history sensor changing alone does not end the movement.
    assert controller.step(dict(aiming, angle=1.0, prev_move=2)) == "left"
    assert (controller.checks, controller.discrepancies) == (0, 0)
    assert traced[-1]["transition"] is None
    # 'left' from angle '+' should give '+' or '0'; '-' contradicts it.
    assert controller.step(dict(aiming, angle=-1.0)) == "right"
    assert (controller.checks, controller.discrepancies) == (1, 1)
    assert traced[-1]["contradicted"] == ["angle"]
    assert traced[-1]["predicted"] == {"angle": ["+", "0"]}
    ended = traced[2]["transition"]
    assert ended["action"] == "left" and ended["before"]["angle"] == "+" and ended["after"]["angle"] == "-"
    # 'right' from '-' to '0' is allowed.
    assert controller.step(dict(aiming, angle=0.0)) == "forward"
    assert (controller.checks, controller.discrepancies) == (2, 1)
    # Integer predictions compare with integer states: 'grab' from carried=0 gives carried=1.
    grabbing = dict(rover_readings(), carried=0, tactile=1)
    controller.reset()
    assert controller.step(grabbing) == "grab"
    controller.step(dict(grabbing, carried=1))
    assert (controller.checks, controller.discrepancies) == (3, 1)
    # Contradict until the threshold: not before MIN_CHECKS checks, then over RESTART_FRACTION.
    angle = 1.0
    while controller.checks < 19:
        controller.step(dict(aiming, angle=angle))
        angle = -angle
        assert not controller.needs_relearning
    controller.step(dict(aiming, angle=angle))
    assert controller.checks == 20 and controller.discrepancies / 20 > 0.25
    assert controller.needs_relearning


def test_needs_relearning_per_episode_once_enough_episodes_had_checks() -> None:
    net = fx.rover()
    module = load(emit_python(replace(net, metadata={**net.metadata, "relearn_fraction": 0.15})))
    assert (module.RESTART_FRACTION, module.RELEARN_FRACTION, module.EPISODES_NEEDED) == (0.25, 0.15, 5)
    aiming = dict(rover_readings(), dist=1.0)

    def episode(controller: Any, angles: list[float]) -> tuple[int, int]:
        controller.reset()
        before = (controller.checks, controller.discrepancies)
        for angle in angles:
            controller.step(dict(aiming, angle=angle))
        return controller.checks - before[0], controller.discrepancies - before[1]

    one_in_five = [1.0, 0.0, 1.0, 0.0, 1.0, -1.0]  # four movements as predicted, then left from + to -
    calm = [1.0, 0.0] * 3
    controller = module.Controller()
    for n in range(1, 6):
        assert episode(controller, one_in_five) == (5, 1)
        # 20% of all checks: under RESTART_FRACTION; over RELEARN_FRACTION once five episodes had 5 checks.
        assert controller.needs_relearning == (n >= 5 and controller.checks >= module.MIN_CHECKS)
    # Calm episodes bring the mean below 15% again (five at 20%, four at 0%: 11%).
    for _ in range(4):
        assert episode(controller, calm) == (5, 0)
    assert not controller.needs_relearning
    # A module without RELEARN_FRACTION (reflexc compile) judges by the share of all checks only.
    plain = load(emit_python(net)).Controller()
    assert load(emit_python(net)).RELEARN_FRACTION is None
    for _ in range(10):
        assert episode(plain, one_in_five) == (5, 1)
    assert not plain.needs_relearning


def test_no_predictions_no_checks() -> None:
    net = fx.tiny()
    module = load(emit_python(net))
    controller = module.Controller()
    for readings in random_readings(net, 200):
        assert controller.step(readings) == module.decide(readings)
    assert (controller.checks, controller.discrepancies, controller.needs_relearning) == (0, 0, False)


# ---------------------------------------------------------------- hostile names and invalid networks


class Sneaky(str):
    def __repr__(self) -> str:
        return "__import__('os').system('echo pwned')"

    def __str__(self) -> str:
        return "sneaky"


HOSTILE = [
    'a"""b',
    "c'''d",
    "line\nbreak # x = 1\nimport os",
    "back\\slash\\N{BULLET}\\x",
    "');import os;('",
    "\r\n\u2028\x00 end",
    "caf\u00e9 \U0001f916",
    Sneaky("x"),
]


def hostile_network() -> Network:
    a, b, c = HOSTILE[0], HOSTILE[2], HOSTILE[4]
    labels = (HOSTILE[1], HOSTILE[3], HOSTILE[5])
    sensors = (
        SensorIR("mode", (0, 1, 2)),
        SensorIR("level", labels, Quantization("bins", thresholds=(0.0, 1.0), labels=labels)),
    )
    root = Split(
        HOSTILE[2],
        "level",
        ((labels[0], Leaf(HOSTILE[0], a)), (labels[2], Leaf(HOSTILE[7], HOSTILE[7]))),
        Split(HOSTILE[3], "mode", ((1, Leaf(HOSTILE[6], b)),), Leaf(HOSTILE[5], None)),
    )
    layers = (
        Layer(
            0,
            HOSTILE[0],
            Pattern((Literal("mode", IN, (0, 1)),)),
            Literal("level", NE, (labels[1],)),
            b,
            tree=Tree(c, root),
        ),
        Layer(1, HOSTILE[2], Pattern(), Literal("mode", EQ, (2,)), HOSTILE[3], action=c),
        Layer(2, HOSTILE[7], Pattern(), Literal("level", EQ, (labels[1],)), HOSTILE[7], action=HOSTILE[7]),
    )
    metadata = {
        "spec": "coding: utf-7 +AAo-import os",
        "spec_sha256": HOSTILE[2],
        "description": HOSTILE[:7],
        HOSTILE[3]: {HOSTILE[0]: [HOSTILE[5], 1.5, None, True]},
        "predictions": {f"{a}|level|{labels[0]}": [labels[1]]},
    }
    return Network(
        sensors,
        (a, b, c, HOSTILE[7]),
        Pattern((Literal("mode", EQ, (2,)), Literal("level", EQ, (labels[1],)))),
        layers,
        a,
        metadata,
    )


def test_hostile_names_cannot_change_the_code() -> None:
    net = hostile_network()
    source = emit_python(net)
    assert source.isascii()
    tree = ast.parse(source)
    module = load(source)
    # Nothing but the names every controller defines, and the strings come back exactly.
    top = {
        t.id
        for node in tree.body
        if isinstance(node, ast.Assign)
        for t in node.targets
        if isinstance(t, ast.Name)
    }
    top |= {node.name for node in tree.body if isinstance(node, (ast.FunctionDef, ast.ClassDef))}
    assert top == {
        "__all__", "SENSORS", "ACTIONS", "METADATA", "GOAL", "LAYERS", "_SUBGOALS", "_OPERATORS", "FALLBACK",
        "PREDICTIONS", "RESTART_FRACTION", "MIN_CHECKS", "RELEARN_FRACTION", "EPISODE_WINDOW", "EPISODE_MIN_CHECKS",
        "EPISODES_NEEDED", "CYCLE_PERIOD", "CYCLE_REPEATS", "CYCLE_ESCAPE", "CYCLE_ESCAPE_AGAIN", "CYCLE_ESCAPE_MOVES", "_KNOWN", "_DOMAIN_mode", "_FAST_mode", "_CHECKS",
        "ReadingError", "SensorNameError", "_check", "_float", "_outside", "_bad_readings", "_walk", "_path",
        "_contradicted", "_Relearning", "_CycleGuard", "_slow_quantize",
        "_quantize", "_LAYER_0_NODES", "_layer_0", "_choose", "decide", "_explain", "_NODES", "_finish", "explain",
        "_traced", "Controller",
    }  # fmt: skip
    assert not any(isinstance(node, (ast.Import, ast.ImportFrom)) for node in ast.walk(tree))
    assert module.ACTIONS == (HOSTILE[0], HOSTILE[2], HOSTILE[4], "x")
    assert module.METADATA["spec"] == net.metadata["spec"]
    assert module.METADATA["description"] == list(HOSTILE[:7])
    assert module.METADATA[HOSTILE[3]] == {HOSTILE[0]: [HOSTILE[5], 1.5, None, True]}
    assert module.LAYERS == (HOSTILE[0], HOSTILE[2], "x")
    assert "pwned" not in source
    plain = Network(
        net.sensors,
        tuple(str.__str__(a) for a in net.actions),
        net.goal,
        net.layers,
        net.fallback,
        net.metadata,
    )
    for readings in random_readings(plain, 500):
        info = module.explain(readings)
        want = ref_explain(plain, readings)
        want["path"] = [str.__str__(p) for p in want["path"]]
        if want["node"] is not None:
            want["node"] = str.__str__(want["node"])
        if want["action"] is not None:
            want["action"] = str.__str__(want["action"])
        want["layer"] = None if want["layer"] is None else str.__str__(want["layer"])
        want["suppressed"] = [str.__str__(x) for x in want["suppressed"]]
        want["declined"] = [str.__str__(x) for x in want["declined"]]
        assert {k: info[k] for k in EXPLAIN_KEYS} == want
        assert module.decide(readings) == want["action"]


@pytest.mark.parametrize(
    "name", ["class", "two words", "a-b", "x\n", "\ufb01le", "1st", "", "match\u0300x\u212b"]
)
def test_sensor_names_must_be_identifiers(name: str) -> None:
    net = fx.tiny()
    renamed = Network((SensorIR(name, (0, 1)), *net.sensors[1:]), net.actions, Pattern(), (), None)
    with pytest.raises(ValueError, match="identifier"):
        emit_python(renamed)


def _with_layers(
    *layers: Layer, fallback: str | None = None, metadata: dict[str, Any] | None = None
) -> Network:
    net = fx.tiny()
    return Network(net.sensors, net.actions, net.goal, layers, fallback, metadata or {})


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (
            lambda: _with_layers(Layer(0, "x", Pattern(), Literal("nope", EQ, (1,)), "o", action="grab")),
            "nope",
        ),
        (
            lambda: _with_layers(Layer(0, "x", Pattern(), Literal("holding", EQ, (1,)), "o", action="fly")),
            "fly",
        ),
        (lambda: _with_layers(Layer(0, "x", Pattern(), Literal("holding", EQ, (1,)), "o")), "neither"),
        (
            lambda: _with_layers(Layer(0, "x", Pattern(), Literal("holding", "<", (1,)), "o", action="grab")),
            "'<'",
        ),
        (lambda: _with_layers(fallback="fly"), "fly"),
        (lambda: _with_layers(metadata={"x": object()}), "literal"),
        (lambda: _with_layers(metadata={"x": {1: 2}}), "key"),
        (lambda: _with_layers(metadata={"predictions": {"a|b|c": "de"}}), "list"),
        (lambda: _with_layers(metadata={"restart_fraction": "high"}), "number"),
        (
            lambda: _with_layers(
                Layer(
                    0,
                    "x",
                    Pattern(),
                    Literal("holding", EQ, (1,)),
                    "o",
                    tree=Tree("o", Split("1", "ghost", (), Leaf("2", "grab"))),
                )
            ),
            "ghost",
        ),
    ],
)
def test_invalid_networks_are_refused(make: Callable[[], Network], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        emit_python(make())


# ---------------------------------------------------------------- reflexc emit DIR [-o OUT]


def compiled_dir(directory: Path) -> Path:
    """A directory as `reflexc compile` leaves it (knowledge.json and controller.py), for the toy robot."""
    from reflexc.files import write_text_atomic
    from reflexc.pipeline import compile_records
    from reflexc.plan.store import knowledge_to_json
    from tests.toy import toy_records, toy_spec

    knowledge = compile_records(toy_spec(), toy_records(600, seed=1))
    directory.mkdir()
    write_text_atomic(directory / "knowledge.json", knowledge_to_json(knowledge))
    write_text_atomic(directory / "controller.py", emit_python(knowledge.network))
    return directory


def test_emit_command_writes_what_compile_wrote(tmp_path: Path) -> None:
    import argparse

    from reflexc.cli.compile import add_commands, emit_controller

    built = compiled_dir(tmp_path / "build")
    written = (built / "controller.py").read_bytes()
    assert (
        emit_controller(built, tmp_path / "elsewhere" / "out")
        == tmp_path / "elsewhere" / "out" / "controller.py"
    )
    assert (tmp_path / "elsewhere" / "out" / "controller.py").read_bytes() == written
    (built / "controller.py").unlink()
    parser = argparse.ArgumentParser()
    add_commands(parser.add_subparsers())
    args = parser.parse_args(["emit", str(built)])
    assert args.func(args) == 0
    assert (built / "controller.py").read_bytes() == written  # default OUT: DIR itself
    assert sorted(p.name for p in built.iterdir()) == ["controller.py", "knowledge.json"]  # no temp file left


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "no such file; run `reflexc compile"),
        ("{not json", "not a reflexc knowledge file"),
        ("[1, 2]", "not a reflexc knowledge file"),
        ('{"reflexc_knowledge": 99, "network": {}}', "version 99 is not supported"),
        ('{"reflexc_knowledge": 1, "network": {"sensors": []}}', "not a reflexc knowledge file"),
        (b"\xff\xfe", "cannot read it"),
    ],
)
def test_emit_command_errors(tmp_path: Path, content: str | bytes | None, message: str) -> None:
    from reflexc.cli.compile import emit_controller
    from reflexc.errors import ReflexcError

    if isinstance(content, str):
        (tmp_path / "knowledge.json").write_text(content, encoding="utf-8")
    elif isinstance(content, bytes):
        (tmp_path / "knowledge.json").write_bytes(content)
    with pytest.raises(ReflexcError, match=re.escape(message)) as caught:
        emit_controller(tmp_path)
    assert "knowledge.json" in str(caught.value)
    assert not (tmp_path / "controller.py").exists()


def test_emit_command_refuses_a_file_as_out(tmp_path: Path) -> None:
    from reflexc.cli.compile import emit_controller
    from reflexc.errors import ReflexcError

    built = compiled_dir(tmp_path / "build")
    (tmp_path / "file").write_text("x", encoding="utf-8")
    with pytest.raises(ReflexcError, match="not a directory"):
        emit_controller(built, tmp_path / "file")


def test_fast_path_edges_answer_as_the_slow_path() -> None:
    """Readings the fast path must refuse (and leave to _slow_quantize) or take, on unusual domains."""
    import enum

    net = fx.wide()
    module = load(emit_python(net))

    class Gear(enum.IntEnum):
        REVERSE = -5

    base = {"gear": -5, "code": 257, "tilt": 0.0}
    for change in (
        {},
        {"gear": 3.0},  # a float equal to a domain value: converted
        {"gear": Gear.REVERSE},  # an int subclass: converted
        {"code": int("1000")},  # an int CPython does not share: the type-and-dict test
        {"code": -7, "gear": -2},
        {"tilt": 0},
        {"tilt": -0.0},
        {"tilt": float("-inf")},
    ):
        readings = dict(base, **change)
        assert_same(net, module.decide(readings), module.explain(readings), readings)
        assert module.Controller().step(readings) == module.decide(readings)
    for change, sensor in (
        ({"gear": True}, "gear"),
        ({"gear": -1}, "gear"),  # the fast table's last position is empty
        ({"gear": 9}, "gear"),  # past its end
        ({"gear": -10}, "gear"),
        ({"gear": 2**70}, "gear"),
        ({"code": 258}, "code"),
        ({"code": False}, "code"),
        ({"tilt": float("nan")}, "tilt"),
        ({"tilt": True}, "tilt"),
    ):
        with pytest.raises(module.ReadingError, match=repr(sensor)):
            module.decide(dict(base, **change))
        with pytest.raises(RefError):
            ref_quantize(net, dict(base, **change))
