"""docs/results.md is what docs/results.py makes of docs/data/*.json, and every data file is on a page."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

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
