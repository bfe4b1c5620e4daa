"""The pipeline runs one way: every module's imports, read with `ast`, against the layering rules.

Stages, lowest first: errors, ir -> spec -> logs -> learn -> plan -> emit -> files -> pipeline ->
robots -> runs -> cli. A module imports only from its own stage and the stages before it, imports
inside functions included. Besides: learn and plan never import the simulator, emit never
imports learn, spec imports only the IR and the errors, and runtime imports nothing at all (its
files are pasted into controller.py). Also: every package under reflexc/ is one pyproject.toml
ships, and only the command line prints.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - CI runs 3.11
    tomllib = pytest.importorskip("tomli")

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "reflexc"

RANK = {
    "errors": 0,
    "ir": 0,
    "runtime": 0,
    "grammars": 0,
    "spec": 1,
    "logs": 2,
    "learn": 3,
    "plan": 4,
    "emit": 5,
    "files": 6,
    "pipeline": 7,
    "robots": 8,
    "runs": 9,
    "cli": 10,
}
# What each stage must never import, whatever its rank allows.
NEVER = {
    "learn": {"robots"},
    "plan": {"robots"},
    "emit": {"learn"},
    "spec": {stage for stage in RANK if stage not in ("spec", "ir", "errors")},
}


def _stage(module: str) -> str:
    """The stage of a module name under reflexc ("reflexc.plan.backward" -> "plan")."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _modules() -> list[tuple[str, Path]]:
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found.append((".".join(parts), path))
    return found


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) for every import of the file, at any depth; relative ones resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}:{node.lineno}: reflexc uses absolute imports"
            names.append((node.lineno, node.module or ""))
    return names


MODULES = _modules()


def test_every_module_has_a_stage() -> None:
    for module, path in MODULES:
        if module == "reflexc":
            continue
        assert _stage(module) in RANK, f"{path}: no stage for {module}; add it to RANK"


@pytest.mark.parametrize(("module", "path"), MODULES, ids=[m for m, _ in MODULES])
def test_imports_run_down_the_pipeline(module: str, path: Path) -> None:
    if module == "reflexc":
        return
    stage = _stage(module)
    for line, imported in _imports(path):
        if stage == "runtime":
            raise AssertionError(f"{path}:{line}: runtime code imports nothing, not even {imported}")
        if imported == "reflexc" or not imported.startswith("reflexc."):
            continue
        target = _stage(imported)
        where = f"{path}:{line}: {stage} imports {imported}"
        assert target in RANK, f"{where}, which has no stage"
        assert target not in NEVER.get(stage, set()), f"{where}: {stage} never imports {target}"
        assert target == stage or RANK[target] <= RANK[stage], f"{where}, a later stage"


def test_the_rules_catch_an_upward_import(tmp_path: Path) -> None:
    # The test itself must be able to fail: an import of the cli from plan is found.
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from reflexc.cli import main\n", encoding="utf-8")
    assert _imports(bad) == [(2, "reflexc.cli")]
    assert RANK[_stage("reflexc.cli")] > RANK[_stage("reflexc.plan.backward")]


def test_pyproject_ships_every_package() -> None:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    listed = set(config["tool"]["setuptools"]["packages"])
    on_disk = {m for m, p in MODULES if p.name == "__init__.py"} | {"reflexc.grammars"}
    assert listed == on_disk
    assert (ROOT / "grammars" / "reflex.lark").is_file()


def test_only_the_command_line_prints() -> None:
    for module, path in MODULES:
        if _stage(module) == "cli":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                assert node.func.id != "print", f"{path}:{node.lineno}: print() outside reflexc.cli"
        for line, imported in _imports(path):
            assert not imported.startswith("rich"), f"{path}:{line}: console output outside reflexc.cli"


def test_only_the_rover_imports_its_physics_engine() -> None:
    for module, path in MODULES:
        if module.startswith("reflexc.robots.rover"):
            continue
        for line, imported in _imports(path):
            assert imported.split(".")[0] != "pymunk", f"{path}:{line}: pymunk outside reflexc/robots/rover"
