"""Tests of review.html's builder (reflexc/emit/review.py) and `reflexc review`, without a browser
(tests/test_review_browser.py drives one)."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import pytest

from reflexc.cli.main import main as reflexc_main
from reflexc.emit.dot import network_dot
from reflexc.emit.review import Diagrams, EpisodeStep, ReviewEpisode, ReviewPage, markdown_html, review_html
from reflexc.plan.store import knowledge_to_json
from tests.test_dot import hand_toy


def _page(**changes: object) -> ReviewPage:
    k = hand_toy()
    page = ReviewPage(k.network, json.loads(knowledge_to_json(k)), Diagrams(None, network_dot(k.network)))
    return replace(page, **changes)  # type: ignore[arg-type]


def _data(text: str) -> dict[str, object]:
    found = re.search(r'<script type="application/json" id="rv-data">(.*?)</script>', text, re.S)
    assert found is not None
    data: dict[str, object] = json.loads(found.group(1))
    return data


def test_report_markdown_is_escaped_and_its_tables_kept() -> None:
    text = markdown_html(
        "## Groups\n\n| a | b |\n|---|---|\n| `x<y` | <script>alert(1)</script> |\n- **1. L** IF s\n"
    )
    assert "<h3>Groups</h3>" in text
    assert "<th>a</th><th>b</th>" in text and "<td><code>x&lt;y</code></td>" in text
    assert "<script>" not in text and "&lt;script&gt;" in text
    assert "<li><b>1. L</b> IF s</li>" in text


def test_a_hostile_name_cannot_end_the_data_block() -> None:
    k = hand_toy()
    layers = (replace(k.network.layers[0], name="</script><script>alert(1)//"), *k.network.layers[1:])
    net = replace(k.network, layers=layers)
    step = EpisodeStep({"prev": 0}, {"layer": "</script>", "state": {}}, "MF")
    text = review_html(_page(network=net, episodes=(ReviewEpisode("<b>t</b>", False, (step,)),)))
    assert text.count("</script>") == 2  # the data block's and the script's own
    assert _data(text)["layers"][0]["name"] == "</script><script>alert(1)//"  # type: ignore[index]
    assert "&lt;b&gt;t&lt;/b&gt; (FAILED)" in text


def test_the_page_is_deterministic_and_shows_dot_text_without_graphviz() -> None:
    assert review_html(_page()) == review_html(_page())
    text = review_html(_page())
    assert "Graphviz was not available" in text and "rankdir=LR;" in text
    assert "No episodes were recorded" in text


def test_steps_carry_every_layers_verdict_and_the_tree_paths() -> None:
    k = hand_toy()
    state = {"prev": 0, "bump": 0, "angle": "+", "distance": "+"}
    trace = {"layer": "achieve angle=0", "node": "1.1", "state": state, "path": ["angle=+", "leaf 1.1"]}
    page = _page(episodes=(ReviewEpisode("p", True, (EpisodeStep({}, trace, "TL"),)),))
    data = _data(review_html(page))
    step = data["episodes"][0]["steps"][0]  # type: ignore[index]
    assert [v["status"] for v in step["verdicts"]] == ["not matched", "active", "subgoal holds"]
    assert data["layers"][1]["paths"]["1.1"] == ["n:1", "n:1.1"]  # type: ignore[index]
    assert k.network.layers[1].name == "achieve angle=0"


def test_review_without_a_spec_says_what_is_missing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "build"
    out.mkdir()
    (out / "knowledge.json").write_text(knowledge_to_json(hand_toy()))
    assert reflexc_main(["review", str(out), "-o", str(tmp_path / "page.html")]) == 0
    text = (tmp_path / "page.html").read_text()
    assert "give the spec" in text and "No report.md found" in text
    assert "page.html" in capsys.readouterr().err
    assert reflexc_main(["review", str(tmp_path / "nowhere")]) == 1
    assert "reflexc compile" in capsys.readouterr().err


def test_a_robots_recorded_trace_is_an_episode(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from reflexc.emit.python import emit_python
    from reflexc.runs.evaluate import load_controller

    k = hand_toy()
    out = tmp_path / "build"
    out.mkdir()
    (out / "knowledge.json").write_text(knowledge_to_json(k))
    (out / "controller.py").write_text(emit_python(k.network))
    module = load_controller(out / "controller.py")
    records: list[dict[str, object]] = []
    controller = module.Controller(trace=records.append)
    readings = [
        {"prev": 0, "bump": 1, "angle": 0.5, "distance": 2.0},
        {"prev": 4, "bump": 0, "angle": 0.5, "distance": 2.0},
        {"prev": 1, "bump": 0, "angle": 0.0, "distance": 2.0},
        {"prev": 3, "bump": 0, "angle": 0.0, "distance": 0.0},
    ]
    with open(tmp_path / "trace.jsonl", "w") as log:
        for r in readings:
            controller.step(r)
            log.write(json.dumps({**records[-1], "readings": r}) + "\n")
    assert reflexc_main(["review", str(out), "--trace", str(tmp_path / "trace.jsonl")]) == 0
    data = _data((out / "review.html").read_text())
    steps = data["episodes"][0]["steps"]  # type: ignore[index]
    assert [s["layer"] for s in steps] == [module.explain(r)["layer"] for r in readings]
    assert steps[-1]["goal"] is True and data["episodes"][0]["solved"] is True  # type: ignore[index]
    (tmp_path / "bad.jsonl").write_text('{"layer": null}\n{"layer": "achieve nothing"}\n')
    assert reflexc_main(["review", str(out), "--trace", str(tmp_path / "bad.jsonl")]) == 1
    assert "bad.jsonl:2:1" in "".join(capsys.readouterr().err.split())


def test_the_explorer_lists_every_state_with_each_layers_status() -> None:
    data = _data(review_html(_page()))
    explore = data["explore"]
    assert isinstance(explore, dict) and len(explore["states"]) == 5 * 2 * 3 * 2
    # bump=0, angle=+, distance=+: layer 1 turns left by leaf 1.1; layer 0 does not match, and
    # layer 2's subgoal bump=0 holds.
    assert explore["states"]["0|0|+|+"] == [1, "TL", "1.1", "nah", False]
    assert explore["states"]["0|1|+|0"] == [-1, None, None, "ggg", True]
