"""The compile pipeline: logs -> records -> operators -> chain -> trees -> network -> verify -> files.

The one place that runs compile: `reflexc compile`, every re-learning of `reflexc learn`, the
curves and the benches call it. Each stage is timed and counted, so `reflexc compile --timings`
can say where the time went. Stages take the spec and plain data and return plain data; only
`write_outputs` and the diagram writers below touch files or run Graphviz's `dot`.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Union

from reflexc.emit.dot import (
    INSTALL_HINT,
    layer_problems,
    network_dot,
    plan_dot,
    priority_dot,
    tree_dot,
    tree_file_stems,
)
from reflexc.emit.pddl import domain_pddl
from reflexc.emit.python import emit_python
from reflexc.emit.report import report_markdown
from reflexc.errors import ReflexcError
from reflexc.files import updating_folder, write_bytes_atomic, write_text_atomic
from reflexc.ir import Network, Records, tally_of
from reflexc.learn.generalize import Generalization, generalize
from reflexc.learn.model import OutcomeModel
from reflexc.logs.jsonl import Quantizer, RawTransition, ReadStats, load_records
from reflexc.plan.backward import Chain, backward_chain, conflicts
from reflexc.plan.network import Knowledge, assemble_network, chain_layers
from reflexc.plan.policy import plan_policy
from reflexc.plan.store import knowledge_to_json, network_from_dict
from reflexc.plan.verify import Verification, verify
from reflexc.spec.model import Spec


@dataclass(frozen=True)
class Stage:
    """One stage of a compile: how long it took and how much it made."""

    name: str
    seconds: float
    count: int
    what: str  # what `count` counts


@dataclass(frozen=True)
class Compiled:
    """A compile's knowledge, and what each stage cost."""

    knowledge: Knowledge
    stages: tuple[Stage, ...]
    read: ReadStats | None = None  # the log reader's counts, when the compile read logs
    verification: Verification | None = None  # compile_logs verifies; run_compile does not


class _Clock:
    def __init__(self) -> None:
        self.stages: list[Stage] = []
        self._start = time.perf_counter()

    def lap(self, name: str, count: int, what: str) -> None:
        now = time.perf_counter()
        self.stages.append(Stage(name, now - self._start, count, what))
        self._start = now


def run_compile(
    spec: Spec,
    records: Records,
    operators_from: Records | None = None,
    clock: _Clock | None = None,
    generalization: Generalization | None = None,
    escape: bool = True,
) -> Compiled:
    """Generalize, chain back from the goal, learn one tree per learned layer, build the network.

    With `operators_from`, the operators are generalized from those records alone (movements
    chosen at random), while the chain's ordering tests, the trees and the outcome table use
    all `records`: movements chosen by the knowledge or by try counts visit states far from
    uniformly, and the contrast tests read that as conditions (docs/guides/learning.md).
    `generalization`: what generalizing `operators_from` (or `records`) gives, when the
    caller has it already (the learning loop, whose random movements stop growing).
    The records may be given as their Tally; they are counted into one otherwise, once.
    Without `escape`, the network has no escape tree (the learning loop grows it when a cycle
    asks for it: reflexc.learn.escape.EscapeLater).
    """
    clock = clock or _Clock()
    records = tally_of(records)
    gen = generalization
    if gen is None:
        gen = generalize(spec, records if operators_from is None else operators_from)
    clock.lap("generalize", len(gen.operators), "operators")
    chain = backward_chain(spec, gen.operators, records)
    clock.lap("chain", len(chain.steps), "steps")
    policy = None
    if spec.settings.planner == "policy":
        policy = plan_policy(spec, records)
        layers, notes = policy.layers, policy.notes
        clock.lap("policy", policy.solved, "states solved")
    else:
        layers, notes = chain_layers(spec, records, chain)
        clock.lap("trees", sum(layer.tree is not None for layer in layers), "trees")
    complete = None if policy is None else policy.visited_solved > 0
    network = assemble_network(spec, records, chain, layers, complete, escape)
    clock.lap("network", len(network.layers), "layers")
    knowledge = Knowledge(spec.name, spec.source_sha256, records.records, gen, chain, network, notes, policy)
    return Compiled(knowledge, tuple(clock.stages))


def compile_records(
    spec: Spec,
    records: Records,
    operators_from: Records | None = None,
    generalization: Generalization | None = None,
    escape: bool = True,
) -> Knowledge:
    """run_compile's knowledge alone."""
    return run_compile(spec, records, operators_from, generalization=generalization, escape=escape).knowledge


def compile_raw(
    spec: Spec, raw: Sequence[RawTransition], operators_from: Sequence[RawTransition] | None = None
) -> Knowledge:
    """compile_records of raw transitions, quantized by the spec's sensors."""
    quantize = Quantizer(spec.sensors_ir()).transition
    basis = None if operators_from is None else [quantize(t) for t in operators_from]
    return compile_records(spec, [quantize(t) for t in raw], basis)


def compile_logs(
    spec: Spec, logs: Sequence[str | os.PathLike[str]], skip_bad_lines: bool = False
) -> Compiled:
    """Read and quantize the logs (one stage), then run_compile. No transition at all is an error."""
    clock = _Clock()
    records, read = load_records(logs, spec, skip_bad_lines)
    clock.lap("read", len(records), "transitions")
    if not records:
        raise ReflexcError(f"{', '.join(map(str, logs))}: no transitions to learn from")
    tally = tally_of(records)  # counted once for the compile and the verification
    compiled = run_compile(spec, tally, clock=clock)
    # Verified here, once, not in run_compile: the learning loop compiles every round and
    # verifies only its final knowledge (verify_raw).
    # The policy planner's outcome model was learned from these very records: not learned twice.
    policy = compiled.knowledge.policy
    checked = verify_knowledge(spec, compiled.knowledge, tally, None if policy is None else policy.model)
    clock.lap("verify", checked.states, "states")
    return Compiled(compiled.knowledge, tuple(clock.stages), read, checked)


def verify_knowledge(
    spec: Spec, knowledge: Knowledge, records: Records, model: OutcomeModel | None = None
) -> Verification:
    """verify() of the knowledge's network, over the whole state space too, with the chain's
    conflicts when the chain's layers are the network's; `model`: the outcome model of these
    records, when one was learned already."""
    clashes = conflicts(knowledge.chain.problems) if knowledge.policy is None else ()
    return verify(knowledge.network, records, spec, clashes, model)


def verify_raw(spec: Spec, knowledge: Knowledge, raw: Sequence[RawTransition]) -> Verification:
    """verify_knowledge() over raw transitions, quantized by the network's sensors."""
    quantize = Quantizer(knowledge.network.sensors).transition
    return verify_knowledge(spec, knowledge, [quantize(t) for t in raw])


OUTPUTS = ("knowledge.json", "report.md", "controller.py", "domain.pddl")


def write_outputs(
    spec: Spec,
    knowledge: Knowledge,
    out_dir: str | os.PathLike[str],
    warn: Callable[[str], None],
    dot: str = "dot",
    verification: Verification | None = None,
) -> list[Path]:
    """Write OUTPUTS and the diagrams (network, priority, plan, trees/) under `out_dir`; the files written.
    With `verification`, report.md ends with it.

    The files are written into a fresh folder and moved into `out_dir` together
    (files.updating_folder): a failure or Ctrl-C part-way leaves the earlier version whole.
    """
    out = Path(out_dir)
    texts = {
        "knowledge.json": knowledge_to_json(knowledge),
        "report.md": report_markdown(knowledge, verification),
        "controller.py": emit_python(knowledge.network),
        "domain.pddl": domain_pddl(spec, knowledge),
    }
    with updating_folder(out, DIAGRAM_FILES) as stage:
        for name in OUTPUTS:
            write_text_atomic(stage / name, texts[name])
        drawn = _draw(knowledge, stage, warn, dot, None, verification)
    return [out / name for name in OUTPUTS] + [out / p.relative_to(stage) for p in drawn]


# What write_diagrams draws from: compiled Knowledge, a knowledge.json document, or a Network
# with its chain (a Chain, or the "chain" object of knowledge.json).
DiagramSource = Union[Knowledge, Mapping[str, Any], tuple[Network, Union[Chain, Mapping[str, Any]]]]


def render(
    dot_text: str, svg_path: str | os.PathLike[str], dot: str = "dot", path: str | None = None
) -> bool:
    """Write `dot_text` beside `svg_path` as .dot and, when Graphviz's `dot` is found, the SVG.

    `dot` is the executable's name or path and `path` the search path (None: $PATH). Returns
    whether the SVG was written; False means `dot` was not found (the .dot file is written).
    """
    svg = Path(svg_path)
    write_bytes_atomic(svg.with_suffix(".dot"), dot_text.encode("utf-8"))
    drawn = _run_dot(dot_text, dot, path, f"{svg.with_suffix('.dot')}: ")
    if drawn is None:
        return False
    write_bytes_atomic(svg, drawn)
    return True


def _run_dot(dot_text: str, dot: str, path: str | None, where: str) -> bytes | None:
    """Graphviz's SVG of `dot_text` (None: `dot` is not found); a failure names `where`."""
    exe = shutil.which(dot, path=path)
    if exe is None:
        return None
    try:
        done = subprocess.run(
            [exe, "-Tsvg"], input=dot_text.encode("utf-8"), capture_output=True, timeout=120, check=False
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise ReflexcError(f"{where}running {exe} failed ({exc})") from None
    if done.returncode != 0:
        message = done.stderr.decode("utf-8", "replace").strip()
        raise ReflexcError(f"{where}{exe} -Tsvg failed: {message}")
    return done.stdout


def _resolve(source: DiagramSource) -> tuple[Network, Chain | Mapping[str, Any]]:
    if isinstance(source, Knowledge):
        return source.network, source.chain
    if isinstance(source, tuple):
        return source
    return network_from_dict(source["network"]), source


def _chain_problems(chain: Chain | Mapping[str, Any]) -> list[str]:
    if isinstance(chain, Chain):
        return list(chain.problems)
    doc = chain.get("chain", chain)
    problems = doc.get("problems", []) if isinstance(doc, Mapping) else []
    return [str(p) for p in problems] if isinstance(problems, list) else []


def write_diagrams(
    source: DiagramSource,
    out_dir: str | os.PathLike[str],
    warn: Callable[[str], None],
    dot: str = "dot",
    path: str | None = None,
    verification: Verification | None = None,
) -> list[Path]:
    """Write network.dot/.svg (Fig. 13's wiring, with the chain's problems and, given
    `verification`, its findings marked), priority.dot/.svg (the compact view), plan.dot/.svg,
    trees/<layer>.dot/.svg and, when the escape was learned, trees/cycle_escape.dot/.svg under
    `out_dir`.

    Without `dot` only the .dot files are written, and `warn` is called once to say so.
    Diagram files left from an earlier render that this one does not write (a tree whose
    layer is gone, an SVG without `dot`) are removed, so the diagrams always match the
    network; they are written into a fresh folder and moved in together. Returns the files written.
    """
    out = Path(out_dir)
    with updating_folder(out, DIAGRAM_FILES) as stage:
        drawn = _draw(source, stage, warn, dot, path, verification)
    return [out / p.relative_to(stage) for p in drawn]


# The files write_diagrams makes; an earlier one it does not make again is stale.
DIAGRAM_FILES = ("network.svg", "priority.svg", "plan.svg", "trees/*.dot", "trees/*.svg")


def _draw(
    source: DiagramSource,
    out: Path,
    warn: Callable[[str], None],
    dot: str,
    path: str | None,
    verification: Verification | None = None,
) -> list[Path]:
    network, chain = _resolve(source)
    goal = str(network.goal)
    problems = layer_problems(network, _chain_problems(chain), verification)
    jobs: list[tuple[str, Path]] = [
        (network_dot(network, problems), out / "network.svg"),
        (priority_dot(network), out / "priority.svg"),
        (plan_dot(chain, goal), out / "plan.svg"),
    ]
    for layer, stem in tree_file_stems(network):
        assert layer.tree is not None
        jobs.append(
            (tree_dot(layer.tree, f"layer {layer.index}: {layer.name}"), out / "trees" / f"{stem}.svg")
        )
    if network.escape is not None:  # no layer's stem: those all start "achieve"
        title = "the limit-cycle escape learned from the data (Controller.act)"
        if network.metadata.get("cycle_escape"):
            title = "the limit-cycle escape learned from the data, for a cycle noticed again (Controller.act)"
        jobs.append((tree_dot(network.escape, title), out / "trees" / "cycle_escape.svg"))
    written: list[Path] = []
    rendered = True
    for text, svg in jobs:
        ok = render(text, svg, dot, path)
        rendered = rendered and ok
        written.append(svg.with_suffix(".dot"))
        if ok:
            written.append(svg)
    if not rendered:
        warn(
            f"Graphviz `{dot}` not found: wrote the .dot files only, SVG rendering skipped; "
            f"{INSTALL_HINT}, then run `reflexc render` again"
        )
    return written


def svg_text(dot_text: str, dot: str = "dot") -> str | None:
    """Graphviz's SVG of `dot_text`, as text, written nowhere (None: `dot` is not installed);
    for pages that inline their diagrams (reflexc review)."""
    drawn = _run_dot(dot_text, dot, None, "")
    return None if drawn is None else drawn.decode("utf-8")
