"""review.html in a real browser: headless Chromium steps through recorded episodes, and at
every step the layer the page highlights is the one the emitted controller's explain() names.

The page's own script does the stepping: `#walk=E` runs the step viewer over every step of
episode E and writes what the diagram then highlights (read back from its classes) into
<pre id="rv-walk">, which `chromium --dump-dom` prints. No driver library, no network.
`make test` installs Debian's chromium when it is missing and it runs as root; otherwise this
test is skipped and says why.
"""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

from reflexc.cli.main import main as reflexc_main
from reflexc.runs.evaluate import load_controller

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
if CHROMIUM is None and Path("/usr/bin/chromium").exists():
    CHROMIUM = "/usr/bin/chromium"

pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="Chromium is not installed (apt-get install chromium; `make test` does it when run as root)",
)

FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


def dump_dom(page: Path, fragment: str, profile: Path) -> str:
    assert CHROMIUM is not None
    done = subprocess.run(
        [
            CHROMIUM,
            *FLAGS,
            f"--user-data-dir={profile}",
            "--dump-dom",
            f"{page.resolve().as_uri()}#{fragment}",
        ],
        capture_output=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr.decode("utf-8", "replace")[-2000:]
    return done.stdout.decode("utf-8")


def page_data(page: Path) -> dict[str, Any]:
    text = page.read_text(encoding="utf-8")
    found = re.search(r'<script type="application/json" id="rv-data">(.*?)</script>', text, re.S)
    assert found is not None
    data: dict[str, Any] = json.loads(found.group(1))
    return data


def walked(dom: str) -> list[dict[str, Any]]:
    found = re.search(r'<pre id="rv-walk"[^>]*>(.*?)</pre>', dom, re.S)
    assert found is not None, "the page wrote no walk"
    steps: list[dict[str, Any]] = json.loads(html.unescape(found.group(1)))
    return steps


@pytest.fixture(scope="module", params=["courier", "rover"])
def reviewed(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    robot = str(request.param)
    if robot == "rover":
        pytest.importorskip("pymunk", reason="the rover needs reflexc[sim]")
        pytest.importorskip("matplotlib", reason="the rover's picture needs reflexc[plots]")
    tmp = tmp_path_factory.mktemp(f"review-{robot}")
    spec = str(ROOT / "specs" / f"{robot}.rfx")
    log, out = tmp / "log.jsonl", tmp / "build"
    assert reflexc_main(["collect", spec, "--transitions", "1000", "--seed", "1", "-o", str(log)]) == 0
    assert reflexc_main(["compile", spec, "--logs", str(log), "-o", str(out)]) == 0
    args = ["review", str(out), "--spec", spec, "--logs", str(log), "--problems", "2", "--seed", "3"]
    assert reflexc_main(args) == 0
    return out


def test_the_highlighted_layer_is_what_explain_says_at_every_step(reviewed: Path, tmp_path: Path) -> None:
    page = reviewed / "review.html"
    data = page_data(page)
    controller = load_controller(reviewed / "controller.py")
    assert data["episodes"], "no episode was recorded"
    checked = layered = 0
    for e, episode in enumerate(data["episodes"]):
        steps = walked(dump_dom(page, f"walk={e}", tmp_path / f"profile{e}"))
        assert [s["step"] for s in steps] == list(range(len(episode["steps"])))
        for recorded, shown in zip(episode["steps"], steps):
            told = controller.explain(recorded["readings"])
            where = f"episode {e} step {shown['step']}"
            assert shown["active"] == told["layer"], where
            assert shown["suppressed"] == sorted(told["suppressed"]), where
            if told.get("node") is not None:
                # The tree path ends at the leaf explain() names, and starts at the root.
                assert f"n:{told['node']}" in shown["path"], where
                assert len(shown["path"]) == sum(1 for p in told["path"] if not p.startswith("leaf ")) + 1
            else:
                assert shown["path"] == [], where
            checked += 1
            layered += told["layer"] is not None
    assert checked >= 10 and layered >= checked // 2


def test_a_fragment_opens_one_step(reviewed: Path, tmp_path: Path) -> None:
    page = reviewed / "review.html"
    data = page_data(page)
    episode = data["episodes"][-1]
    k = len(episode["steps"]) // 2
    dom = dump_dom(page, f"episode={len(data['episodes']) - 1}&step={k}", tmp_path / "profile")
    current = re.search(r'<div id="rv-current" data-layer="([^"]*)" data-step="(\d+)"', dom)
    assert current is not None
    told = load_controller(reviewed / "controller.py").explain(episode["steps"][k]["readings"])
    assert html.unescape(current.group(1)) == (told["layer"] or "")
    assert int(current.group(2)) == k


def test_the_page_loads_nothing_from_outside(reviewed: Path) -> None:
    text = (reviewed / "review.html").read_text(encoding="utf-8")
    assert not re.search(r"<(script|img|link|iframe)[^>]+(src|href)=", text)
    assert "default-src 'none'" in text  # and the browser is told to refuse anything else


def test_the_state_explorer_names_the_layer_explain_does(reviewed: Path, tmp_path: Path) -> None:
    page = reviewed / "review.html"
    data = page_data(page)
    controller = load_controller(reviewed / "controller.py")
    steps = [s for e in data["episodes"] for s in e["steps"]]
    picked = [steps[0], steps[len(steps) // 2], steps[-2]]
    for k, step in enumerate(picked):
        values = ",".join(str(step["state"][name]) for name in data["sensors"])
        dom = dump_dom(page, f"state={values}", tmp_path / f"profile{k}")
        found = re.search(r'<div id="rv-explore-result" data-layer="([^"]*)" data-state="([^"]*)"', dom)
        assert found is not None, values
        assert found.group(2) == values
        assert html.unescape(found.group(1)) == (controller.explain(step["readings"])["layer"] or "")
