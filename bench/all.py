"""Every speed figure of reflexc with its anchor, measured in one process, side by side: one table.

    .venv/bin/python bench/all.py                       # the table, and docs/data/bench.json
    .venv/bin/python bench/all.py --quick               # a smoke run: small sizes, no figures
    make bench                                          # the same as the first line

Each row is a figure and the anchor it is judged against, both timed in this run (the micro
rows interleaved round by round, so a load that comes and goes slows both alike): quote the
ratios, not the times. Rows:
- decide(): the emitted decide() against a hand-written if-chain that reads each reading
  where it is tested (no validation) and against bench/decide_latency.py's floor (quantize
  every sensor into locals, then the same if/elif);
- Controller.step(): one call per movement, and each reading held for the log's mean ticks
  per movement, against decide();
- the simulator tick (collect()'s time over its physics ticks) against the same pymunk world
  stepped with four ray casts and a decide() per tick;
- collection: transitions per CPU second in one process, and the local pool's speed-up on
  this machine's cores;
- compile: seconds and peak memory on the log repeated to the larger sizes, and the growth
  exponent between sizes;
- reflexc learn: its time against its simulation time alone (the robot's new_problem(),
  reset() and execute(): what collecting as many transitions costs), and against its
  movements alone (execute()), with the share of the compile, at two sizes;
- evaluate: problems in one process against the local pool, and against a second run whose
  baselines (random, scripted) are reused.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import random
import resource
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import compile_speed as cs  # noqa: E402  (the compile measure of bench/compile_speed.py)
import decide_latency as dl  # noqa: E402  (the floor and the timing loop of bench/decide_latency.py)

from reflexc.emit import emit_python  # noqa: E402
from reflexc.ir import EQ, IN, NE, Leaf, Literal, Network, Node, SensorIR, Split  # noqa: E402
from reflexc.logs.jsonl import Quantizer, RawTransition, header  # noqa: E402
from reflexc.pipeline import compile_records  # noqa: E402
from reflexc.robots.collect import collect  # noqa: E402
from reflexc.robots.executors import cpu_count, make_executor  # noqa: E402
from reflexc.robots.parallel import collect_parallel  # noqa: E402
from reflexc.robots.rover import RoverSim  # noqa: E402
from reflexc.spec import load_spec  # noqa: E402
from reflexc.spec.model import Spec  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def cpu_seconds() -> float:
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


# --- the hand-written if-chain -----------------------------------------------------------------


def _holds(s: SensorIR, value: Any) -> str:
    """A test on the raw reading that holds exactly when sensor `s` quantizes to `value`."""
    raw = f"readings[{s.name!r}]"
    q = s.quantization
    if q is None:
        return f"{raw} == {value!r}"
    if q.kind == "sign":
        return {"-": f"{raw} < {-q.deadband!r}", "+": f"{raw} > {q.deadband!r}"}.get(
            value, f"{-q.deadband!r} <= {raw} <= {q.deadband!r}"
        )
    k = q.labels.index(value)
    low = None if k == 0 else q.thresholds[k - 1]
    high = None if k == len(q.thresholds) else q.thresholds[k]
    parts = ([] if low is None else [f"{raw} >= {low!r}"]) + ([] if high is None else [f"{raw} < {high!r}"])
    return " and ".join(parts) or "True"


def _literal(sensors: Mapping[str, SensorIR], lit: Literal, negate: bool = False) -> str:
    s = sensors[lit.sensor]
    if lit.op == IN:
        test = " or ".join(f"({_holds(s, v)})" for v in lit.values)
    else:
        assert lit.op in (EQ, NE)
        test = _holds(s, lit.values[0])
        negate = negate != (lit.op == NE)
    return f"not ({test})" if negate else f"({test})"


def _chain_tree(sensors: Mapping[str, SensorIR], node: Node, indent: int) -> list[str]:
    pad = "    " * indent
    if isinstance(node, Leaf):
        return [f"{pad}return {node.action!r}" if node.action is not None else f"{pad}pass"]
    assert isinstance(node, Split)
    lines = []
    for k, (value, child) in enumerate(node.branches):
        lines.append(f"{pad}{'if' if k == 0 else 'elif'} {_holds(sensors[node.sensor], value)}:")
        lines += _chain_tree(sensors, child, indent + 1)
    if node.branches:
        lines.append(f"{pad}else:")
        lines += _chain_tree(sensors, node.default, indent + 1)
    else:
        lines += _chain_tree(sensors, node.default, indent)
    return lines


def if_chain_source(net: Network) -> str:
    """What one types by hand for this network: each test reads its reading where it is made."""
    sensors = {s.name: s for s in net.sensors}
    goal = " and ".join(_literal(sensors, lit) for lit in net.goal.literals) or "True"
    lines = ["def decide(readings):", f"    if {goal}:", "        return None"]
    for layer in net.layers:
        tests = [_literal(sensors, lit) for lit in layer.condition.literals]
        tests.append(_literal(sensors, layer.subgoal, negate=True))
        lines.append(f"    if {' and '.join(tests)}:")
        if layer.action is not None:
            lines.append(f"        return {layer.action!r}")
        elif layer.tree is not None:
            lines += _chain_tree(sensors, layer.tree.root, 2)
        else:
            lines.append("        pass")
    lines.append(f"    return {net.fallback!r}")
    return "\n".join(lines) + "\n"


# --- the simulator's anchor --------------------------------------------------------------------


def anchor_ticks(spec: Spec, decide: Callable[[Any], Any], readings: Any, ticks: int) -> Callable[[], None]:
    """The rover's pymunk world stepped `ticks` times, each tick four ray casts from the rover and
    a decide(): what a tick must at least cost."""
    sim = RoverSim(spec)
    sim.reset(1)
    physics = sim._physics  # noqa: SLF001 - a benchmark may look inside
    space, body = physics.space, physics.rover
    import pymunk

    everything = pymunk.ShapeFilter()

    def run() -> None:
        for k in range(ticks):
            physics.step(0.3 if k % 50 < 25 else -0.3, 0.0, 0.02)
            x, y = body.position
            for dx, dy in ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)):
                space.segment_query_first((x, y), (x + dx, y + dy), 0.0, everything)
            decide(readings)

    return run


# --- the rows ----------------------------------------------------------------------------------


Row = dict[str, Any]


def micro_rows(spec: Spec, net: Network, raw: Sequence[RawTransition], quick: bool) -> list[Row]:
    """decide(), Controller.step() and the simulator tick, each with its anchors, interleaved."""
    rounds, budget = (3, 0.05) if quick else (9, 0.3)
    source = emit_python(net)
    rng = random.Random("bench:readings:1")
    readings = [dict(t.before) for t in rng.sample(list(raw), min(1000, len(raw)))]
    ticks = [t.ticks for t in raw if t.ticks]
    hold = max(1, round(sum(ticks) / len(ticks)))
    held = [r for r in readings for _ in range(hold)]
    with tempfile.TemporaryDirectory() as tmp:
        module = dl._load(source, Path(tmp))
    chain = dl._compile_function(if_chain_source(net))
    floor = dl._compile_function(dl.floor_source(net))
    for fn in (chain, floor, module.Controller().step):
        assert [fn(r) for r in readings] == [module.decide(r) for r in readings]
    sim_ticks = 2000
    anchor = anchor_ticks(spec, module.decide, readings[0], sim_ticks)
    timings = {
        "if-chain": dl.Timing(chain, readings, False, budget),
        "floor": dl.Timing(floor, readings, False, budget),
        "decide": dl.Timing(module.decide, readings, False, budget),
        "step": dl.Timing(module.Controller().step, readings, False, budget),
        "step held": dl.Timing(module.Controller().step, held, False, budget),
    }
    # The simulator tick: collect()'s time over its ticks (physics, sensing, the stop test, and
    # the high-level actions' planning), each round beside the anchor's run.
    n = 100 if quick else 400
    anchor_best = tick_best = math.inf
    for k in range(rounds):
        for t in timings.values():
            t.once()
        start = time.perf_counter()
        anchor()
        anchor_best = min(anchor_best, (time.perf_counter() - start) / sim_ticks * 1e6)
        if k < 5:
            start = time.perf_counter()
            got = list(collect(spec, n, 2))
            seconds = time.perf_counter() - start
            tick_best = min(tick_best, seconds / sum(t.ticks or 0 for t in got) * 1e6)
    us = {name: t.best for name, t in timings.items()}
    return [
        _row("emitted decide()", us["decide"], "µs", "hand-written if-chain", us["if-chain"], 1.5),
        _row("emitted decide()", us["decide"], "µs", "decide_latency.py floor", us["floor"], 1.2),
        _row("Controller.step(), every call a movement", us["step"], "µs", "decide()", us["decide"], None),
        _row(
            f"Controller.step(), reading held {hold} calls",
            us["step held"],
            "µs",
            "decide()",
            us["decide"],
            1.2,
        ),
        _row(
            "simulator tick (collect)", tick_best, "µs", "pymunk step + 4 rays + decide()", anchor_best, 1.2
        ),
    ]


def _row(what: str, value: float, unit: str, anchor: str, anchor_value: float, target: float | None) -> Row:
    ratio = value / anchor_value if anchor_value else math.nan
    met = None if target is None else ratio <= target
    return {
        "what": what,
        "value": round(value, 3),
        "unit": unit,
        "anchor": anchor,
        "anchor_value": round(anchor_value, 3),
        "ratio": round(ratio, 2),
        "target": target,
        "met": met,
    }


def collection_rows(spec: Spec, quick: bool) -> list[Row]:
    n = 400 if quick else 3000
    cpu0, start = cpu_seconds(), time.perf_counter()
    one = collect_parallel(spec, n, 1, 1)
    one_wall, one_cpu = time.perf_counter() - start, cpu_seconds() - cpu0
    jobs = min(2, cpu_count())
    start = time.perf_counter()
    collect_parallel(spec, n, 1, jobs)
    many_wall = time.perf_counter() - start
    per_cpu = len(one) / one_cpu
    return [
        _row("collection, transitions per CPU second", per_cpu, "/s", "target 3000", 3000.0, None)
        | {"ratio": round(per_cpu / 3000.0, 2), "met": per_cpu >= 3000.0},
        _row(f"collection wall time, {jobs} jobs", many_wall, "s", "1 job", one_wall, None),
    ]


def compile_rows(spec: Spec, raw: Sequence[RawTransition], sizes: Sequence[int]) -> list[Row]:
    """Compile time and peak memory on the log repeated to each size, each in a fresh process
    (bench/compile_speed.py's measure)."""
    out: list[Row] = []
    previous: tuple[int, float] | None = None
    lines = cs.repeated_lines(raw, header(spec), max(sizes))
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "log.jsonl"
        for size in sizes:
            log.write_text("\n".join(lines[: size + 1]) + "\n", encoding="utf-8")
            seconds, mb, stages = cs.measure(ROOT, ROOT / "specs/rover.rfx", log)
            growth = cs.growth(previous, size, seconds)
            previous = (size, seconds)
            out.append(
                _row(
                    f"compile {size} transitions (s; peak MB {mb:.0f}; growth {growth})",
                    seconds,
                    "s",
                    "target 4 s at 100k",
                    4.0,
                    None,
                )
                | {"peak_mb": round(mb), "stages": stages, "growth": "" if growth == "-" else growth}
            )
    return out


def learn_rows(spec: Spec, sizes: Sequence[int]) -> list[Row]:
    """reflexc learn (directed) against its simulation time alone, and its compile share.

    The simulation alone is what the robot's own calls took: new problems, resets and
    movements (what collecting as many transitions costs, learning aside); a second row gives
    the movements alone (execute())."""
    import reflexc.runs.learn as learn_module
    from reflexc.robots.rover.rover import RoverSim as Sim

    out = []
    spent = {"execute": 0.0, "problems": 0.0, "compile": 0.0}
    originals = {"execute": Sim.execute, "new_problem": Sim.new_problem, "reset": Sim.reset}
    compile_ = learn_module.compile_records

    def timed(call: Callable[..., Any], what: str) -> Callable[..., Any]:
        def run(*args: Any, **kwargs: Any) -> Any:
            t = time.perf_counter()
            try:
                return call(*args, **kwargs)
            finally:
                spent[what] += time.perf_counter() - t

        return run

    last: tuple[int, float] | None = None  # the last size and its time beyond the simulation
    for size in sizes:
        spent.update(execute=0.0, problems=0.0, compile=0.0)
        Sim.execute = timed(originals["execute"], "execute")  # type: ignore[method-assign]
        Sim.new_problem = timed(originals["new_problem"], "problems")  # type: ignore[method-assign]
        Sim.reset = timed(originals["reset"], "problems")  # type: ignore[method-assign]
        learn_module.compile_records = timed(compile_, "compile")
        try:
            start = time.perf_counter()
            learn_module.learn(spec, size, 1, random_first=400, round_size=100, strategy="directed")
            total = time.perf_counter() - start
        finally:
            Sim.execute, Sim.new_problem, Sim.reset = (  # type: ignore[method-assign]
                originals["execute"],
                originals["new_problem"],
                originals["reset"],
            )
            learn_module.compile_records = compile_
        simulation = spent["execute"] + spent["problems"]
        beyond = total - simulation
        # How the time beyond the simulation grows with the transitions (1.0: linear).
        growth = (
            math.log(beyond / last[1]) / math.log(size / last[0]) if last and beyond > 0 < last[1] else None
        )
        last = (size, beyond)
        shown = "-" if growth is None else f"{growth:.2f}"
        what = f"reflexc learn {size} (compile share {spent['compile'] / total:.0%}; beyond the simulation, growth {shown})"
        extra = {
            "compile_share": round(spent["compile"] / total, 3),
            "beyond_simulation_s": round(beyond, 3),
            "growth": None if growth is None else round(growth, 2),
        }
        target = 1.3 if size >= 6000 else None
        out.append(_row(what, total, "s", "its simulation alone", simulation, target) | extra)
        out.append(_row(what, total, "s", "its movements alone (execute)", spent["execute"], None) | extra)
    return out


def evaluate_rows(spec: Spec, net: Network, problems: int) -> list[Row]:
    from reflexc.runs import evaluate as ev

    policies = {"learned": ev.EmittedPolicy(emit_python(net)), "random": ev.RandomPolicy(spec, 1)}
    walls = {}
    results = {}
    for name in ("serial", "local"):
        ev._BASELINES.clear()
        executor = make_executor(name)
        start = time.perf_counter()
        results[name] = ev.evaluate(spec, policies, problems, 1, executor=executor, reference="scripted")
        walls[name] = time.perf_counter() - start
        executor.close()
    assert results["serial"] == results["local"], "the pool's summaries differ from one process's"
    start = time.perf_counter()
    ev.evaluate(spec, policies, problems, 1, reference="scripted")
    again = time.perf_counter() - start
    return [
        _row(
            f"evaluate {problems} problems, local pool of {cpu_count()}",
            walls["local"],
            "s",
            "one process",
            walls["serial"],
            None,
        ),
        _row(
            f"evaluate {problems} problems, baselines reused",
            again,
            "s",
            "one process",
            walls["serial"],
            None,
        ),
    ]


def table(rows: Sequence[Row]) -> str:
    lines = [
        "| figure | value | anchor (same run) | anchor value | ratio | target | met |",
        "|---|---:|---|---:|---:|---:|---|",
    ]
    for r in rows:
        target = "" if r["target"] is None else f"<= {r['target']}x"
        met = "" if r["met"] is None else ("yes" if r["met"] else "no")
        lines.append(
            f"| {r['what']} | {r['value']:g} {r['unit']} | {r['anchor']} | {r['anchor_value']:g} | {r['ratio']:.2f} | {target} | {met} |"
        )
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small sizes: a smoke run, not figures")
    ap.add_argument(
        "--out", default=str(ROOT / "docs/data/bench.json"), help="where the JSON goes ('-': nowhere)"
    )
    ap.add_argument("--only", nargs="+", choices=("micro", "collect", "compile", "learn", "evaluate"))
    args = ap.parse_args()
    spec = load_spec(ROOT / "specs/rover.rfx")
    quick = args.quick
    parts = args.only or ["micro", "collect", "compile", "learn", "evaluate"]
    start = time.perf_counter()
    raw = list(collect(spec, 600 if quick else 3000, 1))
    quantize = Quantizer(spec.sensors_ir()).transition
    net = compile_records(spec, [quantize(t) for t in raw]).network
    rows: list[Row] = []
    if "micro" in parts:
        rows += micro_rows(spec, net, raw, quick)
    if "collect" in parts:
        rows += collection_rows(spec, quick)
    if "compile" in parts:
        rows += compile_rows(spec, raw, [1000, 3000] if quick else [10000, 30000, 100000])
    if "learn" in parts:
        rows += learn_rows(spec, [300, 600] if quick else [600, 6000])
    if "evaluate" in parts:
        rows += evaluate_rows(spec, net, 10 if quick else 40)
    text = table(rows)
    print(
        f"Python {platform.python_version()}, {cpu_count()} cores, load {os.getloadavg()[0]:.2f}; {time.perf_counter() - start:.0f} s"
    )
    print(text)
    if args.out != "-" and not quick:
        doc = {
            "command": ".venv/bin/python bench/all.py",
            "python": platform.python_version(),
            "cores": cpu_count(),
            "rows": rows,
        }
        Path(args.out).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":  # spawned workers import this file; only the parent runs the bench
    raise SystemExit(main())
