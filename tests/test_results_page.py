"""docs/results.md is what docs/results.py makes of docs/data/*.json, and every data file is on a page."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
REGENERATE = "run `make results` (or `.venv/bin/python docs/results.py`) and commit docs/results.md"


def test_the_committed_page_is_what_the_generator_writes(tmp_path: Path) -> None:
    out = tmp_path / "results.md"
    subprocess.run(
        [sys.executable, str(DOCS / "results.py"), "-o", str(out)],
        check=True,
        capture_output=True,
        cwd=tmp_path,
    )
    assert out.read_bytes() == (DOCS / "results.md").read_bytes(), f"docs/results.md is stale: {REGENERATE}"
    # The page is written through a temp file beside it, which must not be left behind.
    assert [p.name for p in tmp_path.iterdir()] == ["results.md"]


def test_every_data_file_is_linked_from_the_results_page_or_decisions() -> None:
    linked: set[str] = set()
    for page in ("results.md", "decisions.md"):
        text = (DOCS / page).read_text(encoding="utf-8")
        linked |= set(re.findall(r"\]\(data/([^)#\s]+)\)", text))
    unused = sorted(p.name for p in (DOCS / "data").iterdir() if p.name not in linked)
    assert not unused, f"data files no page links to: {', '.join(unused)}"


def _results_module() -> ModuleType:
    import importlib.util

    spec = importlib.util.spec_from_file_location("results_page", DOCS / "results.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _cell(solved: int, cycles: int = 0) -> dict[str, int]:
    return {"solved": solved, "problems": 200, "model_cycles": cycles, "movements": 30}


def test_the_targets_table_marks_each_miss_and_counts_what_is_met() -> None:
    results = _results_module()
    row = {
        "seed": 7,
        "scripted": _cell(200),
        # 3000 misses (97.5% against 99%), though 1000 would have met it; 10000 is 5.5 points below 1000.
        "compile": {"1000": _cell(200), "3000": _cell(195), "10000": _cell(189)},
        "learn": {"600": _cell(198), "1000": _cell(170, cycles=2)},
    }
    page = results.Page()
    results.robot_targets(page, {"robot": {"rows": [row]}})
    line = next(text for text in page.lines if text.startswith("| robot | 7 |"))
    assert "**97.5% at 3000**" in line  # the largest collection within 3,000, not the best one
    assert "| 99% at 600 |" in line  # 198 of 200 is exactly the scripted 100% minus a point
    assert "**5.5 points (1000 to 10000)**" in line  # the largest fall, not the last step
    assert line.endswith("| **2** |")  # the cycles of every network of the row
    summary = " ".join(page.lines[page.lines.index(line) + 1 :])
    assert "Met on 0 of 1 (robot, seed) pairs compiled" in summary and "1 with `learn`" in summary
    # Measured for every network of the row: how many of the cycles the data never made.
    for kind in ("compile", "learn"):
        for cell in row[kind].values():
            cell["model_cycles_never_made"] = cell.get("model_cycles", 0) // 2
    page = results.Page()
    results.robot_targets(page, {"robot": {"rows": [row]}})
    line = next(text for text in page.lines if text.startswith("| robot | 7 |"))
    assert line.endswith("| **2 (1 never made)** |")
