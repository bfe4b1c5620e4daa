"""The controller runtime (reflexc/runtime/): code that imports nothing, pasted verbatim into
every controller.py, and behaving as its docstrings say on small hand-made inputs."""

from __future__ import annotations

import ast
import builtins
import itertools
import json
import re
import subprocess
import symtable
import sys
from pathlib import Path
from typing import Callable

import pytest

from reflexc.emit import emit_python
from reflexc.emit.python import RUNTIME, runtime_source
from reflexc.ir import Leaf, Network, Split, Tree
from reflexc.learn.trees import decide_tree, tree_tables
from reflexc.runtime.cycles import _CycleGuard
from reflexc.runtime.outcomes import _contradicted, _Relearning
from reflexc.runtime.readings import (
    ReadingError,
    SensorNameError,
    _bad_readings,
    _check,
    _float,
    _outside,
)
from reflexc.runtime.trees import _path, _walk
from tests import emit_fixtures as fx

RUNTIME_DIR = Path(__file__).parent.parent / "reflexc" / "runtime"
FILES = sorted(RUNTIME_DIR.glob("*.py"))


def test_the_emitter_pastes_every_runtime_module() -> None:
    assert sorted(f"{name}.py" for name in RUNTIME) == sorted(
        p.name for p in FILES if p.name != "__init__.py"
    )


# ---------------------------------------------------------------- what a runtime file may hold


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_a_runtime_file_imports_nothing(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    assert text.isascii()  # so is controller.py, but for sensor names
    tree = ast.parse(text, feature_version=(3, 9))  # as controller.py is
    assert ast.get_docstring(tree)
    # Definitions only: nothing runs when controller.py loads, and no constant clashes with its own.
    assert all(isinstance(node, (ast.FunctionDef, ast.ClassDef)) for node in tree.body[1:])
    assert not [node for node in ast.walk(tree) if isinstance(node, (ast.Import, ast.ImportFrom))]
    # Nor behind a builtin: the emitted module must not reach for anything at run time either.
    calls = {
        node.func.id
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
    }
    assert not calls & {"__import__", "eval", "exec", "compile", "open", "globals"}


def _free_globals(table: symtable.SymbolTable) -> set[str]:
    names = set()
    for child in table.get_children():
        names |= {s.get_name() for s in child.get_symbols() if s.is_global() and s.is_referenced()}
        names |= _free_globals(child)
    return names


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_a_runtime_function_reads_no_constant_of_the_controller(path: Path) -> None:
    """What a function needs comes as a parameter: the only globals it reads are builtins and the
    file's own definitions, so the file runs the same in reflexc as in controller.py."""
    source = path.read_text(encoding="utf-8")
    table = symtable.symtable(source, str(path), "exec")
    own = {s.get_name() for s in table.get_symbols() if s.is_assigned() or s.is_namespace()}
    assert _free_globals(table) - own - set(dir(builtins)) == set()


def test_each_runtime_file_loads_alone_in_a_clean_interpreter(tmp_path: Path) -> None:
    # -I -S: no PYTHON* variables, no site-packages (so no reflexc); from an empty folder, by path.
    script = (
        "import importlib.util, json, sys\n"
        "out = {}\n"
        "for path in sys.argv[1:]:\n"
        "    before = set(sys.modules)\n"
        "    spec = importlib.util.spec_from_file_location('alone', path)\n"
        "    module = importlib.util.module_from_spec(spec)\n"
        "    spec.loader.exec_module(module)\n"
        "    out[path] = sorted(set(sys.modules) - before)\n"
        "print(json.dumps(out))\n"
    )
    done = subprocess.run(
        [sys.executable, "-I", "-S", "-B", "-c", script, *map(str, FILES)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=True,
        timeout=60,
    )
    assert json.loads(done.stdout) == {str(p): [] for p in FILES}


# ---------------------------------------------------------------- pasted verbatim


@pytest.mark.parametrize("network", [fx.tiny, fx.rover, fx.deep], ids=lambda f: f.__name__)
def test_the_emitted_module_carries_each_runtime_file_verbatim(network: Callable[[], Network]) -> None:
    source = emit_python(network())
    for name in RUNTIME:
        text = (RUNTIME_DIR / f"{name}.py").read_text(encoding="utf-8")
        pasted = runtime_source(name)
        # All of the file but its docstring, as it is, between its markers.
        assert text.endswith(pasted) and pasted.strip()
        left = ast.parse(text[: -len(pasted)]).body
        assert len(left) == 1 and ast.get_docstring(ast.Module(left, [])) is not None
        begin = f"# >>> reflexc/runtime/{name}.py, as reflexc runs it too: edit it there\n"
        assert f"{begin}{pasted}# <<< reflexc/runtime/{name}.py\n" in source


# ---------------------------------------------------------------- readings.py


@pytest.mark.parametrize("raw", [True, "1", None, float("nan"), [1], 1j])
def test_check_refuses_what_is_not_a_number(raw: object) -> None:
    with pytest.raises(
        ReadingError, match="^" + re.escape(f"sensor 'dist': reading {raw!r} is not a number") + "$"
    ):
        _check("dist", raw)


@pytest.mark.parametrize("raw", [0, -3, 2.5, float("inf"), 10**400])
def test_check_takes_ints_and_floats(raw: object) -> None:
    assert _check("dist", raw) is None


def test_float_converts_and_names_the_sensor_of_a_number_too_large() -> None:
    assert _float("dist", 3) == 3.0 and type(_float("dist", 3)) is float
    with pytest.raises(ReadingError, match=r"^sensor 'dist': reading 1000+ is out of range$"):
        _float("dist", 10**400)
    with pytest.raises(ReadingError, match="is not a number"):
        _float("dist", False)


def test_outside_lists_the_domain() -> None:
    error = _outside("gear", 7, {0: 0, 1: 1, 3: 3})
    assert (
        isinstance(error, ReadingError) and str(error) == "sensor 'gear': reading 7 is not one of [0, 1, 3]"
    )


def test_bad_readings_names_what_is_wrong() -> None:
    sensors = ("a", "b")
    known = frozenset(sensors)
    error = _bad_readings([1, 2], sensors, known)
    assert type(error) is ReadingError
    assert str(error) == "readings must be a mapping from sensor name to number, not list"
    missing = _bad_readings({"b": 1, "z": 2}, sensors, known)  # the first sensor missing, in order
    assert type(missing) is SensorNameError and str(missing) == "missing reading for sensor 'a'"
    assert isinstance(missing, KeyError) and isinstance(missing, ValueError)
    unknown = _bad_readings({"a": 1, "b": 2, "zz": 3, 4: 5}, sensors, known)  # the least by text
    assert str(unknown) == "unknown sensor 4"
    assert (
        str(_bad_readings({"a": 1, "b": 2}, sensors, known))
        == "readings must be a mapping from sensor name to number"
    )


# ---------------------------------------------------------------- trees.py

# split on position 1: 'x' -> split on position 0 (1 -> leaf 'go', default leaf None), default leaf 'turn'
WALK = (
    (1, {"x": 1}, 4),
    (0, {1: 2}, 3),
    (None, "go"),
    (None, None),
    (None, "turn"),
)
NODES = (
    ("1", -1, None),
    ("1.1", 0, (1, False)),
    ("1.1.1", 1, (0, False)),
    ("1.1.0", 1, (0, True)),
    ("1.0", 0, (1, True)),
)


def test_walk_follows_branches_and_defaults() -> None:
    assert _walk(WALK, (1, "x")) == ("go", 2)
    assert _walk(WALK, (0, "x")) == (None, 3)
    assert _walk(WALK, (1, "y")) == ("turn", 4)
    assert _walk(((None, "stop"),), ()) == ("stop", 0)  # a tree that is one leaf


def test_path_retraces_the_tests_to_a_leaf() -> None:
    names = ("n", "s")
    assert _path(NODES, 2, names, (1, "x")) == ["s=x", "n=1", "leaf 1.1.1"]
    assert _path(NODES, 3, names, (0, "x")) == ["s=x", "n=0 (default)", "leaf 1.1.0"]
    assert _path(NODES, 4, names, (1, "y")) == ["s=y (default)", "leaf 1.0"]
    assert _path(NODES, 0, names, (1, "y")) == ["leaf 1"]


def test_tree_tables_are_the_runtime_tables_of_an_ir_tree() -> None:
    root = Split(
        "1",
        "s",
        (
            ("x", Split("1.1", "n", ((1, Leaf("1.1.1", "go")),), Leaf("1.1.0", None))),
            ("x", Leaf("dead", "no")),
        ),
        Leaf("1.0", "turn"),
    )
    walk, nodes = tree_tables(root, {"n": 0, "s": 1})
    assert walk == WALK  # the repeated branch 'x' is never reached, so it has no row
    assert nodes == NODES


def test_decide_tree_walks_as_the_controller_does() -> None:
    def reference(node: Split | Leaf, state: dict[str, object]) -> str | None:
        while isinstance(node, Split):
            node = next(
                (child for value, child in node.branches if value == state[node.sensor]), node.default
            )
        return node.action

    net = fx.rover()
    features = [(i, s.name) for i, s in enumerate(net.sensors)]
    domains = [s.domain for s in net.sensors]
    trees = [layer.tree for layer in net.layers if layer.tree is not None]
    assert trees
    for state in itertools.product(*domains):
        named = {s.name: v for s, v in zip(net.sensors, state)}
        for tree in trees:
            assert decide_tree(tree, state, features) == reference(tree.root, named)
    assert decide_tree(Tree("p", Leaf("1", "only")), (), []) == "only"


# ---------------------------------------------------------------- outcomes.py

# 'left': sensor 0 always allowed anything; sensor 2 from '+' may go to '+' or '0', from '0' only to '0';
# sensor 3 from 1 may go only to 1. 'grab': no sensor always holds; sensor 1 from 0 must become 1.
CHECKS = {
    "left": (1, ((2, {"+": ("+", "0"), "0": ("0",)}), (3, {1: (1,)}))),
    "grab": (0, ((1, {0: (1,)}),)),
}


def test_contradicted_says_which_sensors_went_otherwise() -> None:
    assert _contradicted(CHECKS, "left", (0, 0, "+", 1), (1, 0, "0", 1)) == 0
    assert _contradicted(CHECKS, "left", (0, 0, "+", 1), (1, 0, "-", 1)) == 1 << 2
    assert _contradicted(CHECKS, "left", (0, 0, "+", 1), (1, 0, "-", 0)) == 1 << 2 | 1 << 3
    # Sensor 0 always holds: the movement is checked even where no other entry applies.
    assert _contradicted(CHECKS, "left", (0, 0, "-", 0), (0, 0, "+", 1)) == 0
    assert _contradicted(CHECKS, "grab", (0, 0, "0", 0), (0, 0, "0", 0)) == 1 << 1
    assert _contradicted(CHECKS, "grab", (0, 1, "0", 0), (0, 0, "0", 0)) is None  # no entry for 1 before
    assert _contradicted(CHECKS, "right", (0, 0, "+", 1), (1, 0, "-", 0)) is None  # nothing about 'right'


def test_relearning_after_min_checks_over_the_restart_fraction() -> None:
    rule = _Relearning(20, 0.25, None, 10, 5, 5)
    assert not rule(19, 19, (19, 19), [])  # too few checks, however bad
    assert rule(20, 6, (0, 0), []) and not rule(20, 5, (0, 0), [])  # 30% and 25% of 20
    assert not rule(100, 20, (0, 0), [1.0] * 10)  # without a relearn fraction the episodes do not count


def test_relearning_per_episode_once_enough_episodes_counted() -> None:
    rule = _Relearning(20, 0.25, 0.15, 3, 5, 4)
    assert not rule(100, 20, (0, 0), [0.2, 0.2, 0.2])  # three episodes counted; four are needed
    assert rule(100, 20, (5, 1), [0.2, 0.2, 0.2])  # the episode under way counts once it has 5 checks
    assert not rule(100, 20, (4, 4), [0.2, 0.2, 0.2])  # ... and not before
    assert not rule(100, 20, (0, 0), [0.2, 0.2, 0.0, 0.1, 0.1])  # the mean of the last 3: 6.7%
    assert rule(100, 20, (0, 0), [0.0, 0.0, 0.2, 0.2, 0.2])  # 20%
    assert not rule(19, 0, (0, 0), [1.0] * 10)  # MIN_CHECKS still applies


def test_relearning_end_keeps_the_shares_that_can_still_count() -> None:
    rule = _Relearning(20, 0.25, 0.15, 3, 5, 4)
    shares: list[float] = []
    rule.end((4, 4), shares)
    assert shares == []  # too few checks to count
    for wrong in range(6):
        rule.end((5, wrong), shares)
    assert shares == [0.4, 0.6, 0.8, 1.0]  # max(window 3, needed 4) kept


# ---------------------------------------------------------------- cycles.py


def test_a_repeated_decision_is_a_cycle_of_period_one() -> None:
    guard = _CycleGuard(4, 3, "esc", 2)
    assert [guard.issue("s", "a") for _ in range(5)] == ["a", "a", "a", "esc", "esc"] and guard.cycles == 1
    # The history holds what was decided, not the escape issued: the same decision again is a cycle again.
    assert guard.issue("s", "a") == "a" and guard.cycles == 2


def test_a_cycle_of_period_two_and_the_none_at_the_goal() -> None:
    guard = _CycleGuard(4, 2, "esc", 1)
    loop = [("s", "a"), ("t", "b")]
    assert [guard.issue(*loop[i % 2]) for i in range(5)] == ["a", "b", "a", "b", "esc"]
    assert guard.cycles == 1
    assert guard.issue(None, None) is None  # the goal: the history so far is forgotten
    # Without the None, (s, a) after (s, a) would be a cycle; after it, it takes two more.
    assert guard.issue("s", "a") == "a" and guard.cycles == 1
    assert guard.issue("s", "a") == "a" and guard.cycles == 2


def test_no_cycle_longer_than_the_period_and_none_without_an_escape() -> None:
    guard = _CycleGuard(2, 2, "esc", 1)
    loop = [("s", "a"), ("t", "b"), ("u", "c")]  # period 3 > 2
    assert [guard.issue(*loop[i % 3]) for i in range(12)] == [a for _, a in loop] * 4
    plain = _CycleGuard(4, 2, None, 1)
    assert [plain.issue("s", "a") for _ in range(8)] == ["a"] * 8 and plain.cycles == 0


def test_reset_forgets_the_history_and_the_escape_due_not_the_count() -> None:
    guard = _CycleGuard(4, 2, "esc", 3)
    assert [guard.issue("s", "a") for _ in range(3)] == ["a", "a", "esc"]
    guard.reset()
    assert guard.issue("s", "a") == "a" and guard.cycles == 1
