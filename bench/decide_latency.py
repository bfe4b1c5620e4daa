"""decide() latency of an emitted controller.py, side by side with the alternatives one would write instead.

    .venv/bin/python bench/decide_latency.py            # rover, 3000 transitions, seed 1
    .venv/bin/python bench/decide_latency.py --quick    # fewer repetitions, for a smoke run

Compiles the rover in-process (collect -> quantize -> compile_records -> emit_python) and
times, per call, on one fixed set of readings drawn from the collected transitions:
- the emitted decide() and Controller.step();
- the in-memory Executor.decide() the emitted module must agree with;
- (a) a hand-written if/elif priority list over the same layers and trees, generated here by
  walking the network into the plainest Python (no reading validation): the practical floor;
- (b) scikit-learn's DecisionTreeClassifier.predict on one sample, fitted to decide()'s answers;
- (c) a py_trees Selector of the same layers, ticked once per reading;
- (d) backward chaining (reflexc.plan.backward.backward_chain) from the current state every
  cycle, then the layer's tree, without the records (with them it is far slower still).
Every alternative is checked against decide() on all readings, so the figures compare the same
answers. Results are printed as a Markdown table (docs/results.md holds one run).
"""

from __future__ import annotations

import argparse
import importlib.util
import platform
import random
import sys
import tempfile
import timeit
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

from reflexc.emit import emit_python
from reflexc.ir import EQ, IN, NE, Leaf, Literal, Network, Node, Split
from reflexc.logs.jsonl import quantize_transition
from reflexc.pipeline import compile_records
from reflexc.plan.backward import backward_chain
from reflexc.plan.executor import Executor
from reflexc.robots.collect import collect
from reflexc.spec import load_spec

Readings = Mapping[str, float]


def _load(source: str, directory: Path) -> ModuleType:
    path = directory / "controller.py"
    path.write_text(source, encoding="utf-8")
    spec = importlib.util.spec_from_file_location("bench_controller", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# --- (a) the hand-written floor -------------------------------------------------------------


def _test(var: str, lit: Literal, negate: bool = False) -> str:
    if lit.op == IN:
        return f"{var} {'not in' if negate else 'in'} {tuple(lit.values)!r}"
    assert lit.op in (EQ, NE)
    equal = (lit.op == EQ) != negate
    return f"{var} {'==' if equal else '!='} {lit.values[0]!r}"


def _tree_lines(node: Node, var: Mapping[str, str], indent: int, ret: Callable[[str], str]) -> list[str]:
    pad = "    " * indent
    if isinstance(node, Leaf):
        # A "no action needed" leaf falls through to the next layer, as the semantics say.
        return [f"{pad}{ret(repr(node.action))}" if node.action is not None else f"{pad}pass"]
    assert isinstance(node, Split)
    lines = []
    for k, (value, child) in enumerate(node.branches):
        lines.append(f"{pad}{'if' if k == 0 else 'elif'} {var[node.sensor]} == {value!r}:")
        lines += _tree_lines(child, var, indent + 1, ret)
    if node.branches:
        lines.append(f"{pad}else:")
        lines += _tree_lines(node.default, var, indent + 1, ret)
    else:
        lines += _tree_lines(node.default, var, indent, ret)
    return lines


def _quantize_lines(net: Network, var: Mapping[str, str]) -> list[str]:
    lines = []
    for s in net.sensors:
        v, raw = var[s.name], f"readings[{s.name!r}]"
        q = s.quantization
        if q is None:
            lines.append(f"    {v} = {raw}")
        elif q.kind == "sign":
            lines += [
                f"    x = {raw}",
                f"    {v} = '-' if x < {-q.deadband!r} else '+' if x > {q.deadband!r} else '0'",
            ]
        else:
            lines.append(f"    x = {raw}")
            expr = repr(q.labels[-1])
            for threshold, label in reversed(list(zip(q.thresholds, q.labels))):
                expr = f"{label!r} if x < {threshold!r} else {expr}"
            lines.append(f"    {v} = {expr}")
    return lines


def _blocks(net: Network, var: Mapping[str, str], ret: Callable[[str], str]) -> list[list[str]]:
    """One block of code per priority step: the goal, each layer, the fallback."""
    goal = " and ".join(_test(var[lit.sensor], lit) for lit in net.goal.literals) or "True"
    blocks = [[f"    if {goal}:", f"        {ret('None')}"]]
    for layer in net.layers:
        tests = [_test(var[lit.sensor], lit) for lit in layer.condition.literals]
        tests.append(_test(var[layer.subgoal.sensor], layer.subgoal, negate=True))
        block = [f"    if {' and '.join(tests)}:  # layer {layer.index}: {layer.name}"]
        if layer.action is not None:
            block.append(f"        {ret(repr(layer.action))}")
        elif layer.tree is not None:
            block += _tree_lines(layer.tree.root, var, 2, ret)
        else:
            block.append("        pass")
        blocks.append(block)
    blocks.append([f"    {ret(repr(net.fallback))}"])
    return blocks


def floor_source(net: Network) -> str:
    """What a careful programmer would type for this network: quantize inline, then one if per
    layer with its tree nested inside. It trusts its readings, so it checks nothing."""
    var = {s.name: f"v{i}" for i, s in enumerate(net.sensors)}
    body = _quantize_lines(net, var)
    for block in _blocks(net, var, lambda action: f"return {action}"):
        body += block
    return "def decide(readings):\n" + "\n".join(body) + "\n"


def floor_parts(net: Network) -> tuple[Callable[..., Any], list[Callable[..., Any]]]:
    """The floor cut for a behaviour tree: quantize(readings) -> state, and one function per
    priority step taking the state and returning (matched, action)."""
    var = {s.name: f"v{i}" for i, s in enumerate(net.sensors)}
    names = ", ".join(var.values())
    quantize = _compile_function(
        "def quantize(readings):\n" + "\n".join(_quantize_lines(net, var)) + f"\n    return ({names},)\n",
        "quantize",
    )
    steps = []
    for block in _blocks(net, var, lambda action: f"return True, {action}"):
        source = f"def step({names}):\n" + "\n".join(block) + "\n    return False, None\n"
        steps.append(_compile_function(source, "step"))
    return quantize, steps


def floor_choose_source(net: Network) -> str:
    """The floor's choice alone, on a quantized state (for the breakdown rows)."""
    var = {s.name: f"v{i}" for i, s in enumerate(net.sensors)}
    body: list[str] = []
    for block in _blocks(net, var, lambda action: f"return {action}"):
        body += block
    return f"def choose({', '.join(var.values())}):\n" + "\n".join(body) + "\n"


def _nothing(readings: Readings) -> None:
    return None


def _compile_function(source: str, name: str = "decide") -> Callable[..., Any]:
    scope: dict[str, Any] = {}
    exec(compile(source, "<floor>", "exec"), scope)
    return scope[name]  # type: ignore[no-any-return]


# --- (b) scikit-learn -------------------------------------------------------------------------


def sklearn_predict(
    net: Network, readings: Sequence[Readings], answers: Sequence[str | None]
) -> tuple[Callable[[Any], Any], list[Any], float] | str:
    """A tree fitted to decide()'s answers on the raw readings; each call predicts one sample."""
    try:
        import numpy as np
        from sklearn.tree import DecisionTreeClassifier
    except ImportError:
        return "scikit-learn is not installed (.venv/bin/pip install scikit-learn)"
    names = [s.name for s in net.sensors]
    x = np.array([[r[n] for n in names] for r in readings], dtype=float)
    y = np.array(["<none>" if a is None else a for a in answers])
    clf = DecisionTreeClassifier(random_state=0).fit(x, y)
    fidelity = float((clf.predict(x) == y).mean())
    samples = [x[i : i + 1] for i in range(len(x))]  # built beforehand: time predict() alone
    return clf.predict, samples, fidelity


# --- (c) py_trees -------------------------------------------------------------------------


def py_trees_selector(net: Network) -> Callable[[Readings], Any] | str:
    """A Selector (no memory) over goal, layers and fallback, ticked once per reading; each
    child runs that step's floor code on the state quantized once before the tick."""
    try:
        import py_trees
    except ImportError:
        return "py_trees is not installed (.venv/bin/pip install py_trees)"
    status = py_trees.common.Status
    quantize, steps = floor_parts(net)
    box: dict[str, Any] = {}

    class Step(py_trees.behaviour.Behaviour):  # type: ignore[misc]
        def __init__(self, name: str, choose: Callable[..., Any]):
            super().__init__(name)
            self.choose = choose

        def update(self) -> Any:
            matched, action = self.choose(*box["state"])
            if not matched:
                return status.FAILURE
            box["action"] = action
            return status.SUCCESS

    children = [Step(f"step {i}", f) for i, f in enumerate(steps)]
    root = py_trees.composites.Selector("reflexion network", memory=False, children=children)

    def decide(readings: Readings) -> Any:
        box["state"] = quantize(readings)
        root.tick_once()
        return box["action"]

    return decide


# --- (d) planning every cycle -----------------------------------------------------------------


def replanner(
    spec: Any, operators: Sequence[Any], net: Network, records: Sequence[Any] = ()
) -> Callable[[Readings], Any]:
    """Quantize, chain back from the goal, take the first step that applies, then its tree."""
    executor = Executor(net)
    trees = {layer.subgoal: layer for layer in net.layers}
    names = spec.sensor_names

    def decide(readings: Readings) -> Any:
        state = executor.quantize(readings)
        if net.goal.holds(names, state):
            return None
        chain = backward_chain(spec, operators, records)
        for step in chain.steps:
            if step.operator.source == "given" or not step.condition.holds(names, state):
                continue
            k = names.index(step.literal.sensor)
            if step.literal.holds(state[k]):
                continue
            layer = trees.get(step.literal)
            if layer is None:
                continue
            action, _ = executor._layer_action(layer, state)
            if action is not None:
                return action
        return net.fallback

    return decide


# --- timing -------------------------------------------------------------------------------


class Timing:
    """One function's timed loop over its inputs; `best` is the fastest run, in µs per call.

    The loop is the same for every function, so its overhead (the "empty function" row)
    cancels in ratios. Runs of all functions are interleaved round by round (see `time_all`),
    so a load that comes and goes on the machine slows them alike and spares the ratios.
    """

    def __init__(self, fn: Callable[..., Any], inputs: Sequence[Any], star: bool, budget: float):
        def run() -> None:
            for item in inputs:
                fn(item)

        def run_star() -> None:
            for item in inputs:
                fn(*item)

        self.timer = timeit.Timer(run_star if star else run)
        number, took = self.timer.autorange()
        self.number = max(1, int(number * budget / max(took, 1e-9)))
        self.calls = self.number * len(inputs)
        self.best = float("inf")

    def once(self) -> None:
        self.best = min(self.best, self.timer.timeit(self.number) / self.calls * 1e6)


def time_all(timings: Sequence[Timing], rounds: int) -> None:
    for _ in range(rounds):
        for timing in timings:
            timing.once()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="specs/rover.rfx")
    ap.add_argument("--transitions", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--readings", type=int, default=1000, help="fixed readings timed (default 1000)")
    ap.add_argument("--quick", action="store_true", help="short runs: a smoke test, not figures")
    args = ap.parse_args()
    repeat, budget = (3, 0.05) if args.quick else (7, 0.4)

    spec = load_spec(args.spec)
    sensors = spec.sensors_ir()
    raw = list(collect(spec, args.transitions, args.seed))
    records = [quantize_transition(sensors, t) for t in raw]
    knowledge = compile_records(spec, records)
    net = knowledge.network
    source = emit_python(net)
    rng = random.Random(f"bench:readings:{args.seed}")
    readings = [dict(t.before) for t in rng.sample(raw, min(args.readings, len(raw)))]

    # A movement lasts several control cycles in which the readings stay put; hold each reading
    # for the log's mean ticks per movement to see Controller.step() in its usual case.
    ticks = [t.ticks for t in raw if t.ticks]
    hold = max(1, round(sum(ticks) / len(ticks))) if ticks else 1
    held = [r for r in readings for _ in range(hold)]

    timed: list[tuple[str, Timing, str]] = []
    skipped: list[tuple[str, str]] = []
    with tempfile.TemporaryDirectory() as tmp:
        module = _load(source, Path(tmp))
        floor = _compile_function(floor_source(net))
        floor_quantize, _ = floor_parts(net)
        floor_choose = _compile_function(floor_choose_source(net), "choose")
        states = [module._quantize(r) for r in readings]
        worst, usual = module.Controller(), module.Controller()

        # (name, function, inputs, call as fn(*item), what its answers must equal, note)
        candidates: list[tuple[str, Callable[..., Any], Sequence[Any], bool, Any, str]] = [
            ("(a) hand-written if/elif (floor)", floor, readings, False, module.decide, ""),
            ("  empty function", _nothing, readings, False, None, "the loop and call overhead in every row"),
            ("emitted decide()", module.decide, readings, False, None, ""),
            (
                "emitted Controller.step(), every call ends a movement",
                worst.step,
                readings,
                False,
                module.decide,
                "worst case: checks PREDICTIONS on each call",
            ),
            (
                f"emitted Controller.step(), each reading held {hold} calls",
                usual.step,
                held,
                False,
                module.decide,
                "the log's mean ticks per movement",
            ),
            (
                "in-memory Executor.decide()",
                Executor(net).decide,
                readings,
                False,
                module.decide,
                "reference",
            ),
            ("  floor quantize only", floor_quantize, readings, False, module._quantize, "breakdown"),
            ("  emitted _quantize() only", module._quantize, readings, False, None, "breakdown: validates"),
            ("  floor choose on a state", floor_choose, states, True, module._choose, "breakdown"),
            ("  emitted _choose(*state)", module._choose, states, True, None, "breakdown"),
        ]
        sk = sklearn_predict(net, readings, [module.decide(r) for r in readings])
        if isinstance(sk, str):
            skipped.append(("(b) sklearn DecisionTreeClassifier.predict", sk))
        else:
            predict, samples, fidelity = sk
            note = f"one sample per call; fitted to decide(): {fidelity:.1%} agree"
            candidates.append(
                ("(b) sklearn DecisionTreeClassifier.predict", predict, samples, False, None, note)
            )
        pt = py_trees_selector(net)
        if isinstance(pt, str):
            skipped.append(("(c) py_trees Selector tick", pt))
        else:
            candidates.append(("(c) py_trees Selector tick", pt, readings, False, module.decide, ""))
        plan = replanner(spec, knowledge.generalization.operators, net)
        note = "chain without the records, so its layer order can differ"
        candidates.append(("(d) backward_chain every cycle", plan, readings, False, module.decide, note))
        plan = replanner(spec, knowledge.generalization.operators, net, records)
        note = f"with the {len(records)} records, as compile orders layers"
        candidates.append(
            ("(d) backward_chain every cycle, with records", plan, readings, False, module.decide, note)
        )

        for name, fn, inputs, star, reference, note in candidates:
            # The slow alternatives are timed (and checked) on the first readings only.
            if name.endswith("with records"):
                inputs = inputs[:20]
            elif name.startswith(("(b)", "(d)")):
                inputs = inputs[:100]
            if reference is not None:
                got = [fn(*x) if star else fn(x) for x in inputs]
                want = [reference(*x) if star else reference(x) for x in inputs]
                agree = sum(g == w for g, w in zip(got, want)) / len(want)
                note = "; ".join(x for x in (note, f"{agree:.1%} of {len(want)} agree") if x)
            slow = name.startswith(("(b)", "(d)"))
            timed.append((name, Timing(fn, inputs, star, budget / 4 if slow else budget), note))
        time_all([t for name, t, _ in timed if not name.startswith(("(b)", "(d)"))], repeat)
        time_all([t for name, t, _ in timed if name.startswith(("(b)", "(d)"))], 3)
        rows = [(name, t.best, note) for name, t, note in timed]

    by_name = {name: us for name, us, _ in rows}
    floor_us = by_name["(a) hand-written if/elif (floor)"]
    decide_us = by_name["emitted decide()"]
    step_us = by_name["emitted Controller.step(), every call ends a movement"]
    usual_us = by_name[f"emitted Controller.step(), each reading held {hold} calls"]
    print(f"spec {spec.name}, {args.transitions} transitions, seed {args.seed}: {len(net.layers)} layers")
    print(f"Python {platform.python_version()} on {platform.machine()}, {len(readings)} fixed readings")
    print(f"controller.py: {len(source.encode('utf-8'))} bytes")
    print()
    print("| implementation | µs per call | × floor | note |")
    print("|---|---:|---:|---|")
    for name, us, note in rows:
        print(f"| {name} | {us:.2f} | {us / floor_us:.2f} | {note} |")
    for name, why in skipped:
        print(f"| {name} | skipped | | {why} |")
    print()
    targets = [
        (f"decide() within 1.5x of the floor: {decide_us / floor_us:.2f}x", decide_us <= 1.5 * floor_us),
        (f"decide() under 1 µs per call: {decide_us:.2f} µs", decide_us < 1.0),
        (
            f"Controller.step() within 3x of decide(), every call ending a movement: {step_us / decide_us:.2f}x",
            step_us <= 3 * decide_us,
        ),
        (
            f"Controller.step() within 3x of decide(), readings held {hold} calls: {usual_us / decide_us:.2f}x",
            usual_us <= 3 * decide_us,
        ),
    ]
    for text, met in targets:
        print(f"- {text}: {'met' if met else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
