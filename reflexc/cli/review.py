"""The review commands: `inspect`, `explain`, `render`, `diff` and `review` of a compiled directory.

The first four read only the directory's knowledge.json, so they work without the spec or the
logs; `review` also runs the controller on the spec's robot when given the spec.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from rich.console import Group, RenderableType
from rich.table import Table
from rich.text import Text
from rich.tree import Tree as RichTree

from reflexc.cli.console import console, out, progress_bar, warning
from reflexc.cli.options import add_robot_options
from reflexc.cli.progress import stage
from reflexc.emit.diff import review_diff, review_json, review_lines
from reflexc.emit.dot import (
    layer_problems,
    network_dot,
    plan_dot,
    priority_dot,
    trace_dot,
    tree_dot,
    tree_file_stems,
)
from reflexc.emit.review import Diagrams, EpisodeStep, ReviewEpisode, ReviewPage, review_html
from reflexc.errors import Position, ReflexcError
from reflexc.files import read_knowledge, write_text_atomic
from reflexc.ir import Layer, Leaf, Network, Node, tree_size
from reflexc.pipeline import render, svg_text, write_diagrams
from reflexc.plan.explain import Explanation, explain_state, explanation_dict, parse_readings, parse_state

# ---- inspect ---------------------------------------------------------------------------


def _leaves(node: Node) -> int:
    if isinstance(node, Leaf):
        return 1
    return sum(_leaves(child) for _, child in node.branches) + _leaves(node.default)


def _by(layer: Layer) -> str:
    if layer.action is not None:
        return layer.action
    if layer.tree is None:
        return "no action"
    nodes, leaves = tree_size(layer.tree.root), _leaves(layer.tree.root)
    return f"tree ({nodes} node{'s' * (nodes != 1)}, {leaves} lea{'ves' if leaves != 1 else 'f'})"


def network_table(network: Network) -> Table:
    table = Table(title=f"reflexion network ({len(network.layers)} layers, goal {network.goal})")
    for column in ("#", "layer", "IF", "subgoal", "by"):
        table.add_column(column, overflow="fold")
    for layer in network.layers:
        # Text, not markup: sensor and layer names may hold "[...]".
        table.add_row(
            str(layer.index),
            Text(layer.name),
            Text(str(layer.condition)),
            Text(str(layer.subgoal)),
            Text(_by(layer)),
        )
    return table


def _node_label(node: Node) -> str:
    if isinstance(node, Leaf):
        if node.action is None:
            return f"no action needed ({node.successes}/{node.samples}) #{node.node_id}"
        return f"-> {node.action} ({node.successes}/{node.samples} succeeded) #{node.node_id}"
    return f"split on {node.sensor} ({node.samples} rows) #{node.node_id}"


def _add_children(parent: RichTree, node: Node) -> None:
    if isinstance(node, Leaf):
        return
    for value, child in node.branches:
        _add_children(parent.add(Text(f"{node.sensor}={value}: {_node_label(child)}")), child)
    default = node.default
    _add_children(parent.add(Text(f"{node.sensor}=other (default): {_node_label(default)}")), default)


def tree_view(layer: Layer) -> RichTree | None:
    """The layer's decision tree as a rich Tree, or None for a fixed-action layer."""
    if layer.tree is None:
        return None
    tree = layer.tree
    head = (
        f"layer {layer.index}: {layer.name} (tree for {tree.pattern}, {tree.training_rows} rows, "
        f"training accuracy {tree.training_accuracy:.0%})"
    )
    view = RichTree(Text(head))
    root = view.add(Text(_node_label(tree.root)))
    _add_children(root, tree.root)
    return view


def chain_summary(chain: dict[str, Any]) -> Text:
    steps = chain.get("steps", [])
    text = Text(f"chain: {'complete' if chain.get('complete') else 'INCOMPLETE'}, {len(steps)} steps\n")
    for i, step in enumerate(steps):
        text.append(
            f"  {i}. {step.get('subgoal')} by {step.get('operator')} "
            f"(needed by {step.get('needed_by') or 'the goal'})\n"
        )
    for missing in chain.get("missing", []):
        text.append(
            f"  missing: no operator achieves {missing.get('subgoal')} "
            f"(needed by {missing.get('needed_by') or 'the goal'})\n"
        )
    problems = chain.get("problems", [])
    text.append(f"chain problems: {len(problems) or 'none'}\n")
    for problem in problems:
        text.append(f"  - {problem}\n")
    return text


def inspect_renderables(network: Network, chain: dict[str, Any]) -> list[RenderableType]:
    """What `reflexc inspect` prints: the layer table, one tree per tree layer, the chain."""
    items: list[RenderableType] = [network_table(network)]
    if network.fallback is not None:
        items.append(Text(f"fallback when no layer is active: {network.fallback}"))
    for layer in network.layers:
        view = tree_view(layer)
        if view is not None:
            items.append(view)
    items.append(chain_summary(chain))
    return items


def cmd_inspect(args: argparse.Namespace) -> int:
    doc, network = read_knowledge(args.dir, need_chain=True)
    chain = doc["chain"]
    out.print(Group(*inspect_renderables(network, chain)))
    return 0


# ---- explain ---------------------------------------------------------------------------


def explanation_renderables(e: Explanation) -> list[RenderableType]:
    d = e.decision
    lines = [f"state: {', '.join(f'{k}={v}' for k, v in e.state)}"]
    if d.goal_reached:
        lines.append("the goal holds: no action")
    elif d.layer is None:
        lines.append("no layer is active")
        lines.append(
            f"action: {d.action} (the fallback)"
            if d.action is not None
            else "action: none (no fallback given)"
        )
    else:
        index = next(v.index for v in e.verdicts if v.name == d.layer)
        lines.append(f"fires: layer {index}, {d.layer}")
        lines.append(f"subgoal: {d.subgoal}")
        lines.append(f"action: {d.action}")
        lines.append(f"path: {' -> '.join(d.path)}" if d.path else "path: none (a fixed action, no tree)")
    if not d.goal_reached:
        lines.append(f"suppressed: {', '.join(d.suppressed) or 'none'}")
    items: list[RenderableType] = [Text("\n".join(lines))]
    table = Table(title="every layer, in priority order")
    for column in ("#", "layer", "verdict", "why"):
        table.add_column(column, overflow="fold")
    for v in e.verdicts:
        table.add_row(str(v.index), Text(v.name), Text(v.status), Text(v.reason))
    items.append(table)
    return items


def cmd_explain(args: argparse.Namespace) -> int:
    _, network = read_knowledge(args.dir)
    state_text = getattr(args, "state", None)
    readings_text = getattr(args, "readings", None)
    if (state_text is None) == (readings_text is None):
        raise ReflexcError("give exactly one of --state k=v,... (quantized) or --readings k=x,... (raw)")
    if state_text is not None:
        state = parse_state(network, str(state_text))
    else:
        state = parse_readings(network, str(readings_text))
    explanation = explain_state(network, state)
    if getattr(args, "json", False):
        out.print(
            json.dumps(explanation_dict(explanation), indent=1), markup=False, highlight=False, soft_wrap=True
        )
    else:
        out.print(Group(*explanation_renderables(explanation)))
    return 0


# ---- render and diff ------------------------------------------------------------------


def read_trace(path: str | Path, network: Network) -> tuple[list[str | None], list[bool]]:
    """The active layer of each step of a JSON Lines trace, and whether the goal held then.

    Each line is an object with "layer" (a layer name, or null when none was active), as
    Controller(trace=...) passes them; "goal": true marks a step at the goal. Blank lines
    are skipped. An error names the file and line.
    """
    names = {layer.name for layer in network.layers}
    layers: list[str | None] = []
    at_goal: list[bool] = []
    try:
        handle = open(path, encoding="utf-8")
    except OSError as exc:
        raise ReflexcError(f"{path}: cannot read the trace ({exc.strerror or exc})") from None
    with handle:
        for number, line in enumerate(handle, start=1):
            where = Position(str(path), number, 1)
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError as exc:
                raise ReflexcError(
                    f"not a JSON object ({exc.msg}); each line must be one step's record",
                    Position(str(path), number, exc.colno),
                    line,
                ) from None
            if not isinstance(record, dict) or "layer" not in record:
                raise ReflexcError('a step record needs a "layer" key (a layer name or null)', where, line)
            layer = record["layer"]
            if layer is not None and not isinstance(layer, str):
                raise ReflexcError(f'"layer" must be a layer name or null, not {layer!r}', where, line)
            if layer is not None and layer not in names:
                raise ReflexcError(
                    f"layer {layer!r} is not in this knowledge.json; was the trace made by another controller?",
                    where,
                    line,
                )
            layers.append(layer)
            at_goal.append(record.get("goal") is True)
    return layers, at_goal


def cmd_render(args: argparse.Namespace) -> int:
    doc, network = read_knowledge(args.dir, need_chain=True)
    directory = Path(args.dir)
    dot = getattr(args, "dot", "dot")
    warned: list[str] = []

    def warn(message: str) -> None:
        warned.append(message)
        warning(message)

    written = write_diagrams((network, doc), directory, warn, dot=dot)
    if args.trace is not None:
        layers, at_goal = read_trace(args.trace, network)
        svg = directory / "trace.svg"
        ok = render(trace_dot(network, layers, at_goal), svg, dot)
        written.append(svg.with_suffix(".dot"))
        if ok:
            written.append(svg)
        elif not warned:
            warn(
                f"Graphviz `{dot}` not found: wrote trace.dot only; install Graphviz (apt-get install graphviz)"
            )
    console.print(f"wrote {len(written)} files under {directory}", highlight=False)
    return 0


def _verified(spec: Any, directory: str, network: Network, logs: list[str] | None) -> Any:
    """verify() of a directory's network over `logs`, or DIR/transitions.jsonl; None without logs."""
    from reflexc.logs.jsonl import load_records
    from reflexc.plan.verify import verify

    paths = (
        [Path(p) for p in logs]
        if logs
        else [p for p in [Path(directory) / "transitions.jsonl"] if p.exists()]
    )
    if not paths:
        return None
    records, _ = load_records(paths, spec)
    return verify(network, records)


def _diff(args: argparse.Namespace) -> int:
    from reflexc.spec import load_spec

    doc_a, a = read_knowledge(args.dir_a, need_chain=True)
    doc_b, b = read_knowledge(args.dir_b, need_chain=True)
    verified: tuple[Any, Any] = (None, None)
    if getattr(args, "spec", None) is not None:
        spec = load_spec(args.spec)
        logs = getattr(args, "logs", None)
        verified = (_verified(spec, args.dir_a, a, logs), _verified(spec, args.dir_b, b, logs))
    review = review_diff(doc_a, a, doc_b, b, verified)
    if getattr(args, "json", False):
        out.print(json.dumps(review_json(review), indent=1), markup=False, highlight=False, soft_wrap=True)
        return 1 if review.differs else 0
    if not review.differs:
        out.print(f"{args.dir_a} and {args.dir_b}: no differences", highlight=False, markup=False)
        for line in review_lines(review):
            out.print(Text("  " + line), highlight=False)
        return 0
    out.print(
        f"{len(review.changes)} changes from {args.dir_a} to {args.dir_b}:", highlight=False, markup=False
    )
    for line in review_lines(review):
        # Text, not markup: layer and sensor names may hold "[...]".
        if line.startswith(("chain", "verification", "behaviour")):
            style = ""
        elif " added" in line or " new:" in line:
            style = "green"
        elif " removed" in line or " gone:" in line:
            style = "red"
        else:
            style = "yellow"
        out.print(Text("  " + line, style=style), highlight=False)
    return 1


def cmd_diff(args: argparse.Namespace) -> int:
    """Exit 0 when the networks are the same, 1 when they differ, 2 on an error (printed here,
    so that it is not mistaken for "they differ")."""
    try:
        return _diff(args)
    except ReflexcError as exc:
        console.print(Text.assemble(("error:", "red"), " ", exc.render()), highlight=False)
        return 2


# ---- review ----------------------------------------------------------------------------


class _Recorder:
    """An emitted controller driven as a robot runs it (Controller.act), keeping each step's
    readings, trace record and issued action."""

    def __init__(self, module: Any):
        self._last: dict[str, Any] = {}
        self.controller = module.Controller(trace=self._keep)
        self.steps: list[EpisodeStep] = []

    def _keep(self, record: dict[str, Any]) -> None:
        self._last = record

    def reset(self) -> None:
        self.controller.reset()
        self.steps = []

    def __call__(self, readings: Any) -> str | None:
        issued: str | None = self.controller.act(readings)
        self.steps.append(EpisodeStep(dict(readings), dict(self._last), issued))
        return issued


def _picture(problem: Any, trajectory: Any, marks: Any, title: str) -> str:
    import tempfile

    from reflexc.runs.render import render_episode

    with tempfile.TemporaryDirectory(prefix="reflexc-review-") as tmp:
        path = Path(tmp) / "episode.svg"
        render_episode(problem, trajectory, marks, path, title=title)
        return path.read_text(encoding="utf-8")


def record_episodes(
    spec: Any, directory: str, problems: int, seed: int, robot: str | None, say: Any
) -> list[ReviewEpisode]:
    """Run DIR/controller.py on `problems` evaluation problems of `seed` (those of `reflexc
    evaluate --seed`), recording every step; with the robot's picture when it draws one."""
    from reflexc.robots.collect import EVAL_STREAM, problem_seed
    from reflexc.robots.registry import check_robot, open_robot
    from reflexc.runs.evaluate import load_controller, run_episode
    from reflexc.runs.render import outcome_text, record_episode

    module = load_controller(directory)
    sensors = tuple(getattr(module, "SENSORS", ()))
    if sensors != tuple(spec.sensor_names):
        raise ReflexcError(
            f"{directory}/controller.py reads sensors {', '.join(sensors)}, but {spec.source_path} declares "
            f"{', '.join(spec.sensor_names)}; review it with the spec it was compiled from"
        )
    draws = bool(getattr(check_robot(spec, robot), "DRAWS_EPISODES", False)) and robot is None
    sim = None if draws else open_robot(spec, robot)
    recorder = _Recorder(module)
    episodes = []
    for i in range(problems):
        problem_id = problem_seed(EVAL_STREAM, seed, i)
        picture = None
        if draws:
            problem, trajectory, marks, episode = record_episode(spec, recorder, problem_id)
            title = f"problem {i}: {outcome_text(episode)}"
            picture = _picture(problem, trajectory, marks, title)
        else:
            episode = run_episode(spec, sim, recorder, problem_id)  # type: ignore[arg-type]
            title = f"problem {i}: {outcome_text(episode)}"
        episodes.append(ReviewEpisode(title, episode.solved, tuple(recorder.steps), picture))
        say(i + 1, problems, title)
    return episodes


def read_trace_episode(path: str | Path, network: Network) -> ReviewEpisode:
    """A trace a robot recorded, as one episode: JSON Lines, one Controller(trace=...) record per
    step (explain()'s dict, plus "readings" when the robot logged them). An error names the
    file and line."""
    names = {layer.name for layer in network.layers}
    steps = []
    try:
        handle = open(path, encoding="utf-8")
    except OSError as exc:
        raise ReflexcError(f"{path}: cannot read the trace ({exc.strerror or exc})") from None
    with handle:
        for number, line in enumerate(handle, start=1):
            if not line.strip():
                continue
            where = Position(str(path), number, 1)
            try:
                record = json.loads(line)
            except json.JSONDecodeError as exc:
                raise ReflexcError(
                    f"not a JSON object ({exc.msg}); each line must be one step's trace record",
                    Position(str(path), number, exc.colno),
                    line,
                ) from None
            if not isinstance(record, dict) or "layer" not in record:
                raise ReflexcError('a step record needs a "layer" key (a layer name or null)', where, line)
            layer = record["layer"]
            if layer is not None and layer not in names:
                raise ReflexcError(
                    f"layer {layer!r} is not in this knowledge.json; was the trace made by another controller?",
                    where,
                    line,
                )
            readings = record.get("readings")
            steps.append(
                EpisodeStep(
                    dict(readings) if isinstance(readings, dict) else {}, record, record.get("action")
                )
            )
    solved = bool(steps and steps[-1].trace.get("goal"))
    return ReviewEpisode(f"trace {path} ({len(steps)} steps)", solved, tuple(steps))


def _diagrams(network: Network, doc: dict[str, Any], verification: Any, dot: str) -> Diagrams:
    chain = doc.get("chain", {})
    problems = layer_problems(network, [str(p) for p in chain.get("problems", [])], verification)
    wiring = network_dot(network, problems)
    trees = []
    for layer, _ in tree_file_stems(network):
        assert layer.tree is not None
        text = tree_dot(layer.tree, f"layer {layer.index}: {layer.name}")
        trees.append((network.layers.index(layer), svg_text(text, dot), text))
    return Diagrams(
        svg_text(wiring, dot),
        wiring,
        svg_text(priority_dot(network), dot),
        svg_text(plan_dot(doc), dot),
        tuple(trees),
    )


def cmd_review(args: argparse.Namespace) -> int:
    from reflexc.logs.jsonl import load_records
    from reflexc.plan.verify import verify
    from reflexc.spec import load_spec

    doc, network = read_knowledge(args.dir, need_chain=True)
    directory = Path(args.dir)
    target = Path(args.output) if args.output else directory / "review.html"
    notes: list[str] = []
    verification = None
    episodes: list[ReviewEpisode] = []
    if args.problems < 0:
        raise ReflexcError(f"--problems must be 0 or more, not {args.problems}")
    if args.spec is not None:
        spec = load_spec(args.spec)
        logs = (
            [Path(p) for p in args.logs]
            if args.logs
            else [p for p in [directory / "transitions.jsonl"] if p.exists()]
        )
        if logs:
            records, _ = load_records(logs, spec)
            verification = verify(network, records)
            stage(f"verified over {verification.states} states of {', '.join(map(str, logs))}")
        else:
            notes.append("Not verified: no log was given (--logs) and DIR has no transitions.jsonl.")
        if args.problems:
            with progress_bar() as progress:
                task = progress.add_task("episodes", total=args.problems, info="")

                def say(done: int, total: int, title: str) -> None:
                    progress.update(task, completed=done, info=title)
                    stage(f"episode {done} of {total}: {title}")

                episodes = record_episodes(spec, str(directory), args.problems, args.seed, args.robot, say)
    else:
        notes.append(
            "No episodes and no verification: give the spec (reflexc review DIR --spec SPEC) to run the "
            "controller on evaluation problems and verify it over DIR/transitions.jsonl."
        )
    for trace in args.trace or []:
        episodes.append(read_trace_episode(trace, network))
    changes: list[str] = []
    if args.since is not None:
        old_doc, old = read_knowledge(args.since, need_chain=True)
        before = None
        if args.spec is not None and verification is not None:
            before = _verified(spec, args.since, old, [str(p) for p in logs])
        changes = review_lines(review_diff(old_doc, old, doc, network, (before, verification)))
    diagrams = _diagrams(network, doc, verification, getattr(args, "dot", "dot"))
    if diagrams.network is None:
        notes.append("Graphviz `dot` was not found: the diagrams are given as DOT text.")
    report = directory / "report.md"
    page = ReviewPage(
        network,
        doc,
        diagrams,
        report.read_text(encoding="utf-8") if report.is_file() else None,
        tuple(episodes),
        tuple(changes),
        None if args.since is None else str(args.since),
        tuple(notes),
    )
    write_text_atomic(target, review_html(page))
    solved = sum(e.solved for e in episodes)
    console.print(
        f"wrote {target}: the network, {len(diagrams.trees)} trees, the report"
        + (f", {len(episodes)} episodes ({solved} solved)" if episodes else ""),
        highlight=False,
        markup=False,
    )
    return 0


def add_commands(sub: Any) -> None:
    """Register `inspect`, `explain`, `render`, `diff` and `review` on the `reflexc` subparsers object."""
    p = sub.add_parser(
        "inspect",
        help="print a compiled network: its layers, each layer's tree and the subgoal chain",
        description="Read DIR/knowledge.json and print the layer table, every tree and the chain with its problems.",
    )
    p.add_argument("dir", metavar="DIR", help="a directory written by `reflexc compile`")
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser(
        "explain",
        help="trace one control cycle: which layer fires in a state, by which tree path, and why not the others",
        description=(
            "Run the compiled network of DIR/knowledge.json on one state and print the active layer, "
            "its subgoal, the tree path to the action, the suppressed layers, and why every other layer "
            "did not match (docs/reference/semantics.md)."
        ),
    )
    p.add_argument("dir", metavar="DIR", help="a directory written by `reflexc compile`")
    given = p.add_mutually_exclusive_group(required=True)
    given.add_argument(
        "--state",
        metavar="K=V,...",
        help="the quantized state, every sensor once: ints for discrete/bool sensors, labels (0,+,-) otherwise",
    )
    given.add_argument(
        "--readings",
        metavar="K=X,...",
        help="raw numeric readings, every sensor once; quantized as the network does",
    )
    p.add_argument("--json", action="store_true", help="print the explanation as JSON")
    p.set_defaults(func=cmd_explain)

    p = sub.add_parser(
        "render",
        help="draw the network, plan and trees of a compiled directory as Graphviz .dot and .svg",
        description=(
            "Write network, plan and trees/<layer> diagrams (.dot, and .svg when Graphviz's dot is "
            "installed) from DIR/knowledge.json. See docs/guides/diagrams.md."
        ),
    )
    p.add_argument("dir", metavar="DIR", help="a directory written by `reflexc compile`")
    p.add_argument(
        "--trace",
        metavar="FILE.jsonl",
        help='a JSON Lines trace, one {"layer": name or null} per step: also draw DIR/trace.dot/.svg',
    )
    p.set_defaults(func=cmd_render, dot="dot")

    p = sub.add_parser(
        "diff",
        help="what changed between two compiled controllers (exit 0: same, 1: different, 2: error)",
        description=(
            "Compare DIR_A/knowledge.json (old) with DIR_B/knowledge.json (new): the chain's "
            "completeness and problems before and after; with --spec, the verification of each over "
            "--logs or its own transitions.jsonl; layers added, removed or moved; condition and action "
            "changes; tree changes by node path, a new split with its branches; and per layer how "
            "many quantized states (every combination of sensor values) now get a different action, "
            "with examples. Exit status 0 when they are the same, 1 when they differ, 2 on an error."
        ),
    )
    p.add_argument("dir_a", metavar="DIR_A", help="the old compiled directory")
    p.add_argument("dir_b", metavar="DIR_B", help="the new compiled directory")
    p.add_argument("--spec", metavar="SPEC", help="the spec both were compiled from: verify both")
    p.add_argument("--logs", nargs="+", metavar="LOG", help="verify both over these logs")
    p.add_argument("--json", action="store_true", help="print the review as JSON")
    p.set_defaults(func=cmd_diff)

    p = sub.add_parser(
        "review",
        help="write DIR/review.html: diagrams, report and episodes to step through, in one file",
        description=(
            "Write one self-contained HTML page (no network access, no external scripts) to review "
            "a compiled controller: the network wired as in Fig. 13, its trees, report.md's tables, "
            "and, given the spec, recorded episodes of DIR/controller.py on evaluation problems to step "
            "through one movement at a time, with the active layer, the suppressed ones and the tree "
            "path taken highlighted, and the robot's picture of the episode where it draws one. "
            "See docs/guides/diagrams.md."
        ),
    )
    p.add_argument("dir", metavar="DIR", help="a directory written by `reflexc compile`, `learn` or `demo`")
    p.add_argument("--spec", metavar="SPEC", help="the .rfx spec DIR was compiled from: run and verify it")
    p.add_argument(
        "--problems",
        type=int,
        default=5,
        help="evaluation problems to record, those of `reflexc evaluate --seed S` (default 5)",
    )
    p.add_argument("--seed", type=int, default=1, help="evaluation seed (default 1)")
    p.add_argument(
        "--logs",
        nargs="+",
        metavar="LOG",
        help="verify over these logs (default DIR/transitions.jsonl when it exists)",
    )
    p.add_argument(
        "--trace",
        nargs="+",
        metavar="FILE.jsonl",
        help="traces a robot recorded, one Controller(trace=...) record per line: each one more episode",
    )
    p.add_argument(
        "--since", metavar="OLD_DIR", help="an earlier compiled directory: list what changed since"
    )
    p.add_argument("-o", "--output", metavar="FILE", help="the page to write (default DIR/review.html)")
    add_robot_options(p, fault=False)
    p.set_defaults(func=cmd_review, dot="dot")
