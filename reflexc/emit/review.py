"""review.html: one self-contained page to review a compiled controller before it goes into a robot.

The builder is pure: it takes the network, its knowledge.json document, the diagrams already
rendered to SVG, report.md and recorded episodes, and returns the page as text; the command
line renders, runs and writes. The page loads nothing (no network, no external script): the
diagrams are inlined, the data is one JSON block, and a short script steps through episodes.

Its script also answers to the URL fragment, so that a browser can be driven without a driver
library: `#episode=E&step=K` shows step K of episode E, and `#walk=E` steps through every step
of episode E with the same code the buttons use and writes what each step highlighted (read
back from the diagram's classes) into `<pre id="rv-walk">` (tests/test_review_browser.py).
"""

from __future__ import annotations

import html
import itertools
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from reflexc.emit.dot import node_name
from reflexc.ir import Leaf, Network, Node, Value
from reflexc.plan.explain import explain_state


@dataclass(frozen=True)
class EpisodeStep:
    """One control step of a recorded episode: the raw readings, the controller's trace record
    for them (explain() plus "transition", "predicted", "contradicted"), and the action issued
    (act() may issue its limit-cycle escape instead of the decided action)."""

    readings: Mapping[str, float]
    trace: Mapping[str, Any]
    issued: str | None


@dataclass(frozen=True)
class ReviewEpisode:
    title: str  # e.g. "problem 3: solved in 41 commands"
    solved: bool
    steps: tuple[EpisodeStep, ...]
    picture: str | None = None  # the robot's own picture of the episode, as SVG text


@dataclass(frozen=True)
class Diagrams:
    """The diagrams as SVG text (None: Graphviz was not available), with their DOT text."""

    network: str | None
    network_dot: str
    priority: str | None = None
    plan: str | None = None
    trees: tuple[tuple[int, str | None, str], ...] = ()  # (layer position, SVG, DOT)


@dataclass(frozen=True)
class ReviewPage:
    network: Network
    document: Mapping[str, Any]  # knowledge.json
    diagrams: Diagrams
    report: str | None = None  # report.md
    episodes: tuple[ReviewEpisode, ...] = ()
    changes: Sequence[str] = ()  # what changed since an earlier version (reflexc.emit.diff.review_lines)
    since: str | None = None  # that version's name
    notes: Sequence[str] = field(default_factory=tuple)  # e.g. why there are no episodes


def _e(value: object) -> str:
    return html.escape(str(value), quote=True)


def _svg(text: str | None, dot_text: str, css: str) -> str:
    """An SVG of Graphviz inlined (its XML prolog and doctype dropped), or the DOT text."""
    if text is None:
        return f'<p class="rv-note">Graphviz was not available; the DOT text:</p><pre class="{css}">{_e(dot_text)}</pre>'
    start = text.find("<svg")
    return f'<div class="{css}">{text[start:] if start >= 0 else ""}</div>'


# ---- report.md as HTML: headings, lists, tables and paragraphs, all text escaped -----------------

_CODE = re.compile(r"`([^`]*)`")
_BOLD = re.compile(r"\*\*([^*]+)\*\*")


def _inline(text: str) -> str:
    escaped = _e(text)
    escaped = _CODE.sub(r"<code>\1</code>", escaped)
    return _BOLD.sub(r"<b>\1</b>", escaped)


def _cells(line: str) -> list[str]:
    return [cell.strip() for cell in line.strip().strip("|").split("|")]


def markdown_html(text: str) -> str:
    """The subset of Markdown report.md uses, as HTML."""
    out: list[str] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        heading = re.match(r"^(#{1,4}) (.*)$", line)
        if heading:
            level = len(heading.group(1)) + 1  # the page's own title is h1
            out.append(f"<h{level}>{_inline(heading.group(2))}</h{level}>")
        elif line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                if not re.fullmatch(r"\|[\s|:-]*\|?", lines[i].strip()):
                    rows.append(_cells(lines[i]))
                i += 1
            out.append('<table class="rv-table">')
            for k, row in enumerate(rows):
                tag = "th" if k == 0 else "td"
                out.append("<tr>" + "".join(f"<{tag}>{_inline(c)}</{tag}>" for c in row) + "</tr>")
            out.append("</table>")
            continue
        elif re.match(r"^\s*(- |\d+\. )", line):
            ordered = bool(re.match(r"^\d+\. ", line))
            tag = "ol" if ordered else "ul"
            out.append(f"<{tag}>")
            while i < len(lines) and re.match(r"^\s*(- |\d+\. )", lines[i]):
                item = re.sub(r"^\s*(- |\d+\. )", "", lines[i])
                nested = lines[i].startswith(" ")
                out.append(f"<li{' class=rv-sub' if nested else ''}>{_inline(item)}</li>")
                i += 1
            out.append(f"</{tag}>")
            continue
        elif line.strip():
            out.append(f"<p>{_inline(line)}</p>")
        i += 1
    return "\n".join(out)


# ---- the data the script reads ---------------------------------------------------------------


def _ancestors(root: Node) -> dict[str, list[str]]:
    """Leaf node id -> the diagram names of the nodes from the root to it (tree_dot's names)."""
    out: dict[str, list[str]] = {}
    stack: list[tuple[Node, list[str]]] = [(root, [])]
    while stack:
        node, above = stack.pop()
        here = [*above, node_name(node.node_id)]
        if isinstance(node, Leaf):
            out.setdefault(node.node_id, here)
            continue
        stack.append((node.default, here))
        stack.extend((child, here) for _, child in node.branches)
    return out


def _state(network: Network, named: Mapping[str, Any]) -> tuple[Value, ...] | None:
    try:
        return tuple(named[s.name] for s in network.sensors)
    except (KeyError, TypeError):
        return None


def _step_data(network: Network, step: EpisodeStep) -> dict[str, Any]:
    t = step.trace
    named = t.get("state")
    state = _state(network, named) if isinstance(named, Mapping) else None
    verdicts = []
    if state is not None:
        verdicts = [
            {"index": v.index, "status": v.status, "reason": v.reason}
            for v in explain_state(network, state).verdicts
        ]
    transition = t.get("transition")
    return {
        "readings": dict(step.readings),
        "state": dict(named) if isinstance(named, Mapping) else {},
        "goal": bool(t.get("goal")),
        "layer": t.get("layer"),
        "layer_index": t.get("layer_index"),
        "subgoal": t.get("subgoal"),
        "decided": t.get("action"),
        "issued": step.issued,
        "source": t.get("source"),
        "path": list(t.get("path") or []),
        "node": t.get("node"),
        "suppressed": list(t.get("suppressed") or []),
        "declined": list(t.get("declined") or []),
        "transition": transition if isinstance(transition, Mapping) else None,
        "contradicted": list(t.get("contradicted") or []),
        "verdicts": verdicts,
    }


# The state explorer answers for every combination of sensor values, up to this many.
EXPLORE_STATES = 20_000
_STATUS = {
    "active": "a",
    "suppressed": "s",
    "stepped aside": "d",
    "not matched": "n",
    "subgoal holds": "h",
    "not scanned": "g",
}


def _explore(net: Network) -> dict[str, Any] | None:
    """Every combination of sensor values with what the network does there: the active layer's
    position (-1: none), the action, the leaf's node id, and one status letter per layer."""
    if math.prod(len(s.domain) for s in net.sensors) > EXPLORE_STATES:
        return None
    states: dict[str, list[Any]] = {}
    for combo in itertools.product(*(s.domain for s in net.sensors)):
        e = explain_state(net, tuple(combo))
        d = e.decision
        active = next((i for i, v in enumerate(e.verdicts) if v.status == "active"), -1)
        leaf = next((p[len("leaf ") :] for p in d.path if p.startswith("leaf ")), None)
        codes = "".join(_STATUS.get(v.status, "?") for v in e.verdicts)
        states["|".join(map(str, combo))] = [active, d.action, leaf, codes, d.goal_reached]
    return {"values": [[str(v) for v in s.domain] for s in net.sensors], "states": states}


def page_data(page: ReviewPage) -> dict[str, Any]:
    """What the page's script reads: the layers, each tree's paths, the episodes step by step."""
    net = page.network
    return {
        "sensors": [s.name for s in net.sensors],
        "layers": [
            {
                "index": i,
                "name": layer.name,
                "subgoal": str(layer.subgoal),
                "condition": str(layer.condition),
                "tree": i if layer.tree is not None else None,
                "paths": _ancestors(layer.tree.root) if layer.tree is not None else {},
            }
            for i, layer in enumerate(net.layers)
        ],
        "explore": _explore(net),
        "episodes": [
            {
                "title": ep.title,
                "solved": ep.solved,
                "steps": [_step_data(net, s) for s in ep.steps],
            }
            for ep in page.episodes
        ],
    }


def _json_block(data: object) -> str:
    # "</" would end the script element early; "<!--" could start a comment state.
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return text.replace("</", "<\\/").replace("<!--", "<\\!--")


# ---- the page -----------------------------------------------------------------------------------


def _summary(page: ReviewPage) -> str:
    doc, net = page.document, page.network
    chain = doc.get("chain", {}) if isinstance(doc.get("chain"), Mapping) else {}
    rows = [
        ("spec", doc.get("spec", net.metadata.get("spec", ""))),
        ("spec sha256", doc.get("spec_sha256", net.metadata.get("spec_sha256", ""))),
        ("transitions learned from", doc.get("transitions", net.metadata.get("transitions", ""))),
        ("goal", net.goal),
        ("layers", len(net.layers)),
        ("fallback", net.fallback if net.fallback is not None else "none"),
        ("chain to the goal", "complete" if chain.get("complete") else "INCOMPLETE"),
    ]
    body = "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in rows)
    return f'<table class="rv-table rv-summary">{body}</table>'


def _layers_table(net: Network) -> str:
    rows = ["<tr><th>#</th><th>layer</th><th>IF</th><th>subgoal</th><th>by</th></tr>"]
    for i, layer in enumerate(net.layers):
        by = layer.action if layer.action is not None else "tree" if layer.tree is not None else "no action"
        rows.append(
            f'<tr data-layer="{i}"><td>{i}</td><td>{_e(layer.name)}</td><td>{_e(layer.condition)}</td>'
            f"<td>{_e(layer.subgoal)}</td><td>{_e(by)}</td></tr>"
        )
    return '<table class="rv-table" id="rv-layers">' + "".join(rows) + "</table>"


def _trees(page: ReviewPage) -> str:
    parts = []
    for position, svg, dot_text in page.diagrams.trees:
        layer = page.network.layers[position]
        parts.append(
            f'<section class="rv-tree" data-tree="{position}"><h3>layer {position}: {_e(layer.name)}</h3>'
            f"{_svg(svg, dot_text, 'rv-diagram')}</section>"
        )
    return "\n".join(parts) or "<p>No layer has a tree.</p>"


def _episodes(page: ReviewPage) -> str:
    if not page.episodes:
        return '<p class="rv-note">No episodes were recorded.</p>'
    options = "".join(
        f'<option value="{k}">{_e(ep.title)}{"" if ep.solved else " (FAILED)"}</option>'
        for k, ep in enumerate(page.episodes)
    )
    pictures = "".join(
        f'<div class="rv-picture" data-episode="{k}" hidden>{ep.picture[ep.picture.find("<svg") :]}</div>'
        for k, ep in enumerate(page.episodes)
        if ep.picture is not None and "<svg" in ep.picture
    )
    return f"""
<div class="rv-controls">
  <label>episode <select id="rv-episode">{options}</select></label>
  <button id="rv-first" type="button">|&lt;</button>
  <button id="rv-prev" type="button">&lt; step</button>
  <input id="rv-slider" type="range" min="0" max="0" value="0">
  <button id="rv-next" type="button">step &gt;</button>
  <button id="rv-last" type="button">&gt;|</button>
  <span id="rv-position"></span>
</div>
<div class="rv-stepview">
  <div class="rv-left">
    <div id="rv-current" data-layer="" data-step="" data-episode=""></div>
    <table class="rv-table" id="rv-verdicts"></table>
    <table class="rv-table" id="rv-readings"></table>
  </div>
  <div class="rv-right">
    <div id="rv-net-host"></div>
    <div id="rv-tree-host"></div>
    {pictures}
  </div>
</div>"""


def _changes(page: ReviewPage) -> str:
    if page.since is None:
        return '<p class="rv-note">No earlier version was given (<code>reflexc review DIR --since OLD_DIR</code>).</p>'
    items = "".join(f"<li>{_e(c)}</li>" for c in page.changes)
    return f"<p>Compared with {_e(page.since)}:</p><ul class='rv-changes'>{items}</ul>"


def review_html(page: ReviewPage) -> str:
    """The review page as one HTML document, deterministic for the same inputs."""
    net, d = page.network, page.diagrams
    name = page.document.get("spec", net.metadata.get("spec", "controller"))
    notes = "".join(f'<p class="rv-note">{_e(n)}</p>' for n in page.notes)
    report = markdown_html(page.report) if page.report else '<p class="rv-note">No report.md found.</p>'
    plan = _svg(d.plan, "", "rv-diagram") if d.plan is not None else ""
    priority = _svg(d.priority, "", "rv-diagram") if d.priority is not None else ""
    return f"""<!DOCTYPE html>
<!-- reflexc review page. Generated by `reflexc review DIR`; do not edit. -->
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; style-src 'unsafe-inline'; script-src 'unsafe-inline'; img-src data:">
<title>reflexc review: {_e(name)}</title>
<style>{_CSS}</style>
</head>
<body>
<h1>Review of the controller for {_e(name)}</h1>
{notes}
<nav><a href="#network">network</a> · <a href="#episodes">episodes</a> · <a href="#changes">changes</a>
 · <a href="#trees">trees</a> · <a href="#report">report</a></nav>
<section id="summary">{_summary(page)}</section>
<section id="network"><h2>The reflexion network (Fig. 13)</h2>
<div id="rv-net-source">{_svg(d.network, d.network_dot, "rv-diagram rv-net")}</div>
<h3>Which layer acts in a state</h3>
<p>Pick a value per sensor (quantized, as the controller reads them): the network diagram above
marks the active layer green, the suppressed ones red, those that step aside orange.</p>
<div id="rv-explore"></div>
<div id="rv-explore-result" data-layer=""></div>
{_layers_table(net)}
<details><summary>priority view and subgoal chain</summary>{priority}{plan}</details>
</section>
<section id="episodes"><h2>Episodes, one step at a time</h2>
<p>The active layer is outlined green, the suppressed ones red, those that stepped aside orange;
in the tree the path taken is green. Keys: left and right arrows step.</p>
{_episodes(page)}
</section>
<section id="changes"><h2>What changed</h2>{_changes(page)}</section>
<section id="trees"><h2>Decision trees</h2>{_trees(page)}</section>
<section id="report"><h2>The report</h2>{report}</section>
<pre id="rv-walk" hidden></pre>
<script type="application/json" id="rv-data">{_json_block(page_data(page))}</script>
<script>{_SCRIPT}</script>
</body>
</html>
"""


_CSS = """
body { font-family: Helvetica, Arial, sans-serif; margin: 1.5em; color: #222; }
h1 { font-size: 1.5em; } h2 { border-bottom: 1px solid #ccc; margin-top: 1.6em; }
.rv-table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
.rv-table th, .rv-table td { border: 1px solid #ccc; padding: 2px 6px; text-align: left; vertical-align: top; }
.rv-note { color: #805b00; }
.rv-diagram svg { max-width: 100%; height: auto; }
.rv-controls { position: sticky; top: 0; background: #fff; padding: 0.4em 0; z-index: 2; }
.rv-stepview { display: flex; gap: 1em; align-items: flex-start; }
.rv-left { flex: 0 0 34em; } .rv-right { flex: 1 1 auto; min-width: 0; }
.rv-right svg { max-width: 100%; height: auto; }
#rv-current { font-size: 0.95em; padding: 0.4em; background: #f4f8f4; border: 1px solid #cdc; }
tr.rv-active { background: #d9f2dc; } tr.rv-suppressed { background: #fbe0e0; }
tr.rv-declined { background: #fdebd3; }
g.rv-active > polygon, g.rv-active > ellipse, g.rv-active > path { stroke: #2f855a; stroke-width: 5px; }
g.rv-suppressed > polygon { stroke: #c53030; stroke-width: 4px; stroke-dasharray: 6 3; }
g.rv-declined > polygon { stroke: #dd6b20; stroke-width: 4px; }
g.rv-path > polygon, g.rv-path > ellipse { stroke: #2f855a; stroke-width: 4px; fill: #d9f2dc; }
g.edge.rv-path > path { stroke: #2f855a; stroke-width: 3px; }
li.rv-sub { margin-left: 1.5em; list-style: circle; }
.rv-changes li { font-family: monospace; }
"""

# The step viewer. It marks the diagram's nodes by their <title> (Graphviz writes each node's
# DOT name there: "layer3", "s3", "n:1.2"), so no ids need to be added to the DOT text.
_SCRIPT = r"""
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("rv-data").textContent);
  var current = { episode: 0, step: 0 };
  function titled(root) {
    var out = {};
    if (!root) return out;
    root.querySelectorAll("g.node, g.edge").forEach(function (g) {
      var t = g.querySelector("title");
      if (t) out[t.textContent] = g;
    });
    return out;
  }
  function text(tag, value, cls) {
    var el = document.createElement(tag);
    el.textContent = value;
    if (cls) el.className = cls;
    return el;
  }
  var netHost = document.getElementById("rv-net-host");
  var treeHost = document.getElementById("rv-tree-host");
  var source = document.querySelector("#rv-net-source svg");
  var net = null, netNodes = {};
  if (netHost && source) {
    net = source.cloneNode(true);
    netHost.appendChild(net);
    netNodes = titled(net);
  }
  function clear(nodes) {
    Object.keys(nodes).forEach(function (k) {
      nodes[k].classList.remove("rv-active", "rv-suppressed", "rv-declined", "rv-path");
    });
  }
  function indexOf(name) {
    for (var i = 0; i < data.layers.length; i++) if (data.layers[i].name === name) return i;
    return -1;
  }
  function mark(nodes, key, cls) { if (nodes[key]) nodes[key].classList.add(cls); }
  function show(e, k) {
    var ep = data.episodes[e];
    if (!ep || ep.steps.length === 0) return;
    k = Math.max(0, Math.min(ep.steps.length - 1, k));
    current = { episode: e, step: k };
    var st = ep.steps[k];
    clear(netNodes);
    var active = st.layer === null || st.layer === undefined ? -1 : indexOf(st.layer);
    if (active >= 0) {
      mark(netNodes, "layer" + active, "rv-active");
      mark(netNodes, "s" + active, "rv-active");
      mark(netNodes, "layer" + active + "->s" + active, "rv-path");
    }
    st.suppressed.forEach(function (n) { mark(netNodes, "layer" + indexOf(n), "rv-suppressed"); });
    st.declined.forEach(function (n) { mark(netNodes, "layer" + indexOf(n), "rv-declined"); });
    document.querySelectorAll("#rv-layers tr[data-layer]").forEach(function (tr) {
      var i = Number(tr.getAttribute("data-layer"));
      tr.className = i === active ? "rv-active" : st.suppressed.indexOf(data.layers[i].name) >= 0 ? "rv-suppressed" :
        st.declined.indexOf(data.layers[i].name) >= 0 ? "rv-declined" : "";
    });
    // The active layer's tree, with the path to the leaf taken.
    treeHost.textContent = "";
    var pathNames = [];
    if (active >= 0 && data.layers[active].tree !== null) {
      var src = document.querySelector('section.rv-tree[data-tree="' + active + '"] svg');
      if (src) {
        var tree = src.cloneNode(true);
        treeHost.appendChild(text("h3", "tree of layer " + active + ": " + data.layers[active].name));
        treeHost.appendChild(tree);
        var nodes = titled(tree);
        pathNames = data.layers[active].paths[st.node] || [];
        pathNames.forEach(function (n, i) {
          mark(nodes, n, "rv-path");
          if (i > 0) mark(nodes, pathNames[i - 1] + "->" + n, "rv-path");
        });
      }
    }
    var cur = document.getElementById("rv-current");
    cur.setAttribute("data-layer", st.layer === null || st.layer === undefined ? "" : st.layer);
    cur.setAttribute("data-step", String(k));
    cur.setAttribute("data-episode", String(e));
    cur.textContent = "";
    var lines = [];
    lines.push("step " + (k + 1) + " of " + ep.steps.length + " (" + ep.title + ")");
    if (st.goal) lines.push("the goal holds: no action");
    else if (active >= 0) {
      lines.push("active: layer " + active + ", " + st.layer + " (subgoal " + st.subgoal + ")");
      lines.push("action: " + st.decided + (st.issued !== st.decided ? "; issued " + st.issued + " (limit-cycle escape)" : ""));
      lines.push("path: " + (st.path.length ? st.path.join(" -> ") : "none (a fixed action)"));
    } else {
      lines.push("no layer active: " + (st.decided === null ? "no action" : "fallback " + st.decided));
    }
    lines.push("suppressed: " + (st.suppressed.join(", ") || "none"));
    if (st.declined.length) lines.push("stepped aside: " + st.declined.join(", "));
    if (st.transition) {
      lines.push("the movement that ended here: " + st.transition.action);
      if (st.contradicted.length) lines.push("contradicted the knowledge on: " + st.contradicted.join(", "));
    }
    lines.forEach(function (l) { cur.appendChild(text("div", l)); });
    var vt = document.getElementById("rv-verdicts");
    vt.textContent = "";
    var head = document.createElement("tr");
    ["#", "layer", "verdict", "why"].forEach(function (h) { head.appendChild(text("th", h)); });
    vt.appendChild(head);
    st.verdicts.forEach(function (v) {
      var tr = document.createElement("tr");
      tr.className = v.status === "active" ? "rv-active" : v.status === "suppressed" ? "rv-suppressed" :
        v.status === "stepped aside" ? "rv-declined" : "";
      [String(v.index), data.layers[v.index].name, v.status, v.reason].forEach(function (c) { tr.appendChild(text("td", c)); });
      vt.appendChild(tr);
    });
    var rt = document.getElementById("rv-readings");
    rt.textContent = "";
    var rh = document.createElement("tr");
    ["sensor", "reading", "state"].forEach(function (h) { rh.appendChild(text("th", h)); });
    rt.appendChild(rh);
    data.sensors.forEach(function (s) {
      var tr = document.createElement("tr");
      [s, String(st.readings[s]), String(st.state[s])].forEach(function (c) { tr.appendChild(text("td", c)); });
      rt.appendChild(tr);
    });
    var slider = document.getElementById("rv-slider");
    slider.max = String(ep.steps.length - 1);
    slider.value = String(k);
    document.getElementById("rv-episode").value = String(e);
    document.getElementById("rv-position").textContent = (k + 1) + " / " + ep.steps.length;
    document.querySelectorAll(".rv-picture").forEach(function (p) {
      p.hidden = p.getAttribute("data-episode") !== String(e);
    });
    return { step: k, pathNames: pathNames };
  }
  function highlighted() {
    var found = { active: null, suppressed: [], path: [] };
    Object.keys(netNodes).forEach(function (t) {
      var m = /^layer(\d+)$/.exec(t);
      if (!m) return;
      var name = data.layers[Number(m[1])].name;
      if (netNodes[t].classList.contains("rv-active")) found.active = name;
      if (netNodes[t].classList.contains("rv-suppressed")) found.suppressed.push(name);
    });
    var tn = titled(treeHost);
    Object.keys(tn).forEach(function (t) {
      if (tn[t].classList.contains("rv-path") && tn[t].classList.contains("node")) found.path.push(t);
    });
    found.path.sort();
    found.suppressed.sort();
    return found;
  }
  // The state explorer, on the main diagram.
  var mainNodes = titled(source);
  var words = { a: "active", s: "suppressed", d: "stepped aside (its tree: no action needed)",
    n: "condition does not hold", h: "subgoal already holds", g: "not scanned (the goal holds)" };
  var classes = { a: "rv-active", s: "rv-suppressed", d: "rv-declined" };
  function explore(values) {
    var ex = data.explore, box = document.getElementById("rv-explore-result");
    if (!ex) return;
    var r = ex.states[values.join("|")];
    clear(mainNodes);
    box.textContent = "";
    if (!r) { box.setAttribute("data-layer", ""); return; }
    var active = r[0];
    box.setAttribute("data-layer", active >= 0 ? data.layers[active].name : "");
    box.setAttribute("data-state", values.join(","));
    if (r[4]) box.appendChild(text("div", "the goal holds: no action"));
    else if (active >= 0) {
      box.appendChild(text("div", "active: layer " + active + ", " + data.layers[active].name + "; action " + r[1] +
        (r[2] !== null ? " (tree leaf #" + r[2] + ")" : " (its fixed action)")));
      mark(mainNodes, "s" + active, "rv-active");
    } else box.appendChild(text("div", "no layer active: " + (r[1] === null ? "no action" : "fallback " + r[1])));
    var table = document.createElement("table");
    table.className = "rv-table";
    for (var i = 0; i < r[3].length; i++) {
      var tr = document.createElement("tr"), c = r[3].charAt(i);
      tr.className = classes[c] || "";
      [String(i), data.layers[i].name, words[c] || c, "IF " + data.layers[i].condition].forEach(function (v) {
        tr.appendChild(text("td", v));
      });
      table.appendChild(tr);
      if (classes[c]) mark(mainNodes, "layer" + i, classes[c]);
    }
    box.appendChild(table);
  }
  var selects = [];
  if (data.explore) {
    var form = document.getElementById("rv-explore");
    data.sensors.forEach(function (name, i) {
      var label = text("label", name + " ");
      var sel = document.createElement("select");
      sel.setAttribute("data-sensor", name);
      data.explore.values[i].forEach(function (v) { var o = text("option", v); o.value = v; sel.appendChild(o); });
      sel.addEventListener("change", function () { explore(selects.map(function (s) { return s.value; })); });
      label.appendChild(sel);
      form.appendChild(label);
      form.appendChild(document.createTextNode(" "));
      selects.push(sel);
    });
  } else {
    document.getElementById("rv-explore").textContent = "Too many combinations of sensor values to list; step through the episodes below.";
  }
  function setState(values) {
    values.forEach(function (v, i) { if (selects[i]) selects[i].value = v; });
    explore(selects.map(function (s) { return s.value; }));
  }
  function fromFragment() {
    var params = {};
    location.hash.replace(/^#/, "").split("&").forEach(function (kv) {
      var p = kv.split("=");
      if (p[0]) params[decodeURIComponent(p[0])] = decodeURIComponent(p[1] || "");
    });
    if (params.state !== undefined) setState(params.state.split(","));
    else if (data.episodes.length && data.episodes[0].steps.length) {
      var first = data.episodes[0].steps[0].state;
      setState(data.sensors.map(function (s) { return String(first[s]); }));
    } else if (selects.length) setState(selects.map(function (s) { return s.value; }));
    if (params.walk !== undefined) {
      var e = Number(params.walk), ep = data.episodes[e], log = [];
      if (ep) for (var k = 0; k < ep.steps.length; k++) {
        show(e, k);
        var h = highlighted();
        h.step = Number(document.getElementById("rv-current").getAttribute("data-step"));
        log.push(h);
      }
      document.getElementById("rv-walk").textContent = JSON.stringify(log);
      return;
    }
    show(Number(params.episode || 0), Number(params.step || 0));
  }
  if (data.episodes.length) {
    document.getElementById("rv-episode").addEventListener("change", function (ev) { show(Number(ev.target.value), 0); });
    document.getElementById("rv-slider").addEventListener("input", function (ev) { show(current.episode, Number(ev.target.value)); });
    document.getElementById("rv-first").addEventListener("click", function () { show(current.episode, 0); });
    document.getElementById("rv-prev").addEventListener("click", function () { show(current.episode, current.step - 1); });
    document.getElementById("rv-next").addEventListener("click", function () { show(current.episode, current.step + 1); });
    document.getElementById("rv-last").addEventListener("click", function () { show(current.episode, 1e9); });
    document.addEventListener("keydown", function (ev) {
      if (ev.target && ev.target.tagName === "SELECT") return;
      if (ev.key === "ArrowRight") show(current.episode, current.step + 1);
      if (ev.key === "ArrowLeft") show(current.episode, current.step - 1);
    });
  }
  window.addEventListener("hashchange", fromFragment);
  fromFragment();
})();
"""
