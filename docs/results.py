"""Writes docs/results.md from docs/data/*.json: every table and every measured figure on the page.

    python3 docs/results.py               # rewrites docs/results.md
    python3 docs/results.py -o OUT.md     # writes elsewhere (the test compares the two)

The page is generated: change a data file (or the text here), then run this script. Each
table names its data file and the command that wrote it: the file's own "command" when it
records one, else COMMANDS below. Standard library only; the same data give the same bytes,
and the page is replaced atomically (a temp file beside it, then os.replace).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

DOCS = Path(__file__).resolve().parent
DATA = DOCS / "data"
PAGE = DOCS / "results.md"
PY = ".venv/bin/python"

# The command that wrote each data file that does not record its own.
COMMANDS = {
    "sweep_random.json": f"{PY} bench/sweep.py --mode random --sizes 1000 3000 10000 --seeds 1 2 3 4 5 \\\n"
    "    --problems 40 --random --json docs/data/sweep_random.json",
    "sweep_learn.json": f"{PY} bench/sweep.py --mode learn --sizes 1000 2000 3000 5000 --seeds 1 2 3 4 5 \\\n"
    "    --problems 40 --json docs/data/sweep_learn.json",
    "sweep_directed.json": f"{PY} bench/sweep.py --mode learn --strategy directed --random-first 400 "
    "--round-size 100 \\\n    --sizes 1000 2000 3000 --seeds 1 2 3 4 5 --problems 40 --json docs/data/sweep_directed.json",
    "sweep_dropping.json": f"{PY} bench/sweep.py --mode random --generalizer dropping --sizes 3000 10000 \\\n"
    "    --seeds 1 2 3 --problems 40 --json docs/data/sweep_dropping.json",
    "ceiling.json": f"{PY} bench/ceiling.py --transitions 600 --seeds 1 2 3 4 5 --problems 200 \\\n"
    "    --json docs/data/ceiling.json",
    "ceiling_learned.json": f"{PY} bench/ceiling.py --transitions 600 --seeds 1 2 3 4 5 --problems 200 \\\n"
    "    --json docs/data/ceiling_learned.json",
    "adaptation_directed.json": f"{PY} bench/adaptation.py --strategy directed --random-first 400 "
    "--round-size 100 --every 250 \\\n    --transitions 5000 --fault-at 2000 --seed 1 --problems 40 --jobs 2 \\\n"
    "    --json docs/data/adaptation_directed.json --plot docs/img/adaptation_directed.svg",
    "adaptation_directed_fine.json": f"{PY} bench/adaptation.py --strategy directed --random-first 400 "
    "--round-size 100 --every 100 \\\n    --faults swap_turns dead_touch --transitions 4000 --fault-at 2000 "
    "--seed 1 --problems 40 --jobs 2 \\\n    --json docs/data/adaptation_directed_fine.json",
    "adaptation_directed_seed2.json": f"{PY} bench/adaptation.py --strategy directed --random-first 400 "
    "--round-size 100 --every 100 \\\n    --faults none swap_turns dead_touch --transitions 4000 --fault-at 2000 "
    "--seed 2 --problems 40 --jobs 2 \\\n    --json docs/data/adaptation_directed_seed2.json",
    "adaptation_directed_seed3.json": f"{PY} bench/adaptation.py --strategy directed --random-first 400 "
    "--round-size 100 --every 100 \\\n    --faults none swap_turns dead_touch --transitions 4000 --fault-at 2000 "
    "--seed 3 --problems 40 --jobs 2 \\\n    --json docs/data/adaptation_directed_seed3.json",
    "fault_ceiling.json": f"{PY} bench/fault_ceiling.py --faults dead_touch swap_turns slow_motors big_obstacles "
    "\\\n    --seeds 1 2 3 --checkpoints 1000 2000 3000 --json docs/data/fault_ceiling.json",
    "adaptation.json": f"{PY} bench/adaptation.py --transitions 5000 --fault-at 2000 --seed 1 --problems 40 \\\n"
    "    --jobs 2 --json docs/data/adaptation.json --plot docs/img/adaptation.svg",
}

# What the traces of the scripted rover's remaining failures showed (bench/ceiling.py --draw), and
# the command that draws them.
CEILING_TRACED = (
    "Traced (drawn below): with the marks the rover wrote, the map leaves it only the 0.41 m "
    "corridor between a known obstacle and the right wall, narrower than twice the clearance, so PP plans "
    "there with the half-diagonal (its tight fallback); the rover touches the wall and goes back and forth "
    "at the corridor's mouth until its commands run out."
)
CEILING_DRAW = f"{PY} bench/ceiling.py --draw 1:115 -o docs/img/scripted_failures.png"

# What each simulated fault is (reflexc.robots.rover.FAULTS, as `reflexc learn --help` words it).
FAULTS = {
    "swap_turns": "TL and TR wired the wrong way round",
    "dead_touch": "the front-left touch sensor (contact codes 1 and 2) reports nothing",
    "slow_motors": "drive and turn at half speed",
    "big_obstacles": "new problems have obstacles 1.6 times as large",
}
FAULT_ORDER = ("swap_turns", "dead_touch", "slow_motors", "big_obstacles")
TARGET = 0.95  # "back at 95%": the adaptation target


class Page:
    """The lines of the page, and the data files it was built from."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.used: list[str] = []
        self._cache: dict[str, Any] = {}

    def data(self, name: str) -> Any:
        if name not in self._cache:
            self._cache[name] = json.loads((DATA / name).read_text(encoding="utf-8"))
        return self._cache[name]

    def add(self, *lines: str) -> None:
        self.lines.extend(lines)

    def para(self, text: str) -> None:
        self.lines.extend([*wrap(text), ""])

    def bullets(self, items: Iterable[str]) -> None:
        for item in items:
            first, *rest = wrap(item, WIDTH - 2)
            self.lines.extend(["- " + first, *("  " + line for line in rest)])
        self.lines.append("")

    def heading(self, level: int, text: str) -> None:
        self.lines.extend(["#" * level + " " + text, ""])

    def command(self, *names: str) -> None:
        """The command block that wrote these data files, and links to them."""
        commands = []
        for name in names:
            doc = self.data(name)
            recorded = doc.get("command") if isinstance(doc, dict) else None
            text = recorded or COMMANDS.get(name) or curve_command(doc)
            if text not in commands:
                commands.append(text)
            if name not in self.used:
                self.used.append(name)
        self.lines.extend(["```sh", *"\n".join(commands).split("\n"), "```", ""])
        self.para("Data: " + ", ".join(f"[data/{n}](data/{n})" for n in names) + ".")

    def table(self, head: Sequence[str], align: str, rows: Iterable[Sequence[object]]) -> None:
        """A Markdown table; `align` has one letter per column: l(eft) or r(ight)."""
        self.lines.append("| " + " | ".join(head) + " |")
        self.lines.append("|" + "|".join("---:" if a == "r" else "---" for a in align) + "|")
        for row in rows:
            self.lines.append("| " + " | ".join(str(c) for c in row) + " |")
        self.lines.append("")

    def text(self) -> str:
        while self.lines and self.lines[-1] == "":
            self.lines.pop()
        return "\n".join(self.lines) + "\n"


# ---- formatting ---------------------------------------------------------------------------

WIDTH = 100
# A word that would start a list, a heading, a quote or a table if it began a line.
_OPENS_BLOCK = re.compile(r"^([-+*>|]|#+|\d+[.)])$")


def wrap(text: str, width: int = WIDTH) -> list[str]:
    """Greedy wrap at spaces outside code spans; a word that would open a Markdown block if it
    began a line stays on the line before."""
    words, word, in_code = [], "", False
    for ch in text:
        if ch == "`":
            in_code = not in_code
        if ch == " " and not in_code:
            words.append(word)
            word = ""
        else:
            word += ch
    words.append(word)
    lines: list[str] = []
    line = ""
    for word in words:
        if not line:
            line = word
        elif len(line) + 1 + len(word) <= width or _OPENS_BLOCK.match(word):
            line += " " + word
        else:
            lines.append(line)
            line = word
    return [*lines, line]


def dec(x: float, digits: int = 1) -> str:
    """A measurement with a fixed number of decimals (41.0, 1.28)."""
    return f"{x:.{digits}f}"


def ratio2(x: float) -> str:
    return dec(x, 2)


def times(n: int) -> str:
    return {1: "once", 2: "twice"}.get(n, f"{n} times")


def num(x: float, digits: int = 1) -> str:
    """A number with at most `digits` decimals, trailing zeros dropped (97.50 -> 97.5, 100.0 -> 100)."""
    text = f"{x:.{digits}f}"
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if text == "-0" else text


def pct(x: float) -> str:
    """A share as a percentage: exact for 40 or 200 problems (each is a multiple of 0.5%)."""
    return num(100 * x) + "%"


def pcts(xs: Sequence[float]) -> str:
    """0.975, 1.0 -> '97.5, 100%'."""
    return ", ".join(num(100 * x) for x in xs) + "%"


def span(xs: Iterable[float], fmt: Callable[[float], str] = num) -> str:
    values = list(xs)
    lo, hi = fmt(min(values)), fmt(max(values))
    return lo if lo == hi else f"{lo}-{hi}"


def pspan(xs: Iterable[float]) -> str:
    values = list(xs)
    lo, hi = num(100 * min(values)), num(100 * max(values))
    return f"{lo}%" if lo == hi else f"{lo}-{hi}%"


def mean(xs: Iterable[float]) -> float:
    values = list(xs)
    return sum(values) / len(values)


def seeds_text(seeds: Sequence[int]) -> str:
    """[3, 4, 5] -> 'seeds 3-5'; [2, 4] -> 'seeds 2 and 4'; [1] -> 'seed 1'."""
    s = sorted(seeds)
    if len(s) == 1:
        return f"seed {s[0]}"
    if len(s) > 2 and s == list(range(s[0], s[-1] + 1)):
        return f"seeds {s[0]}-{s[-1]}"
    return "seeds " + ", ".join(map(str, s[:-1])) + " and " + str(s[-1])


def words(n: int) -> str:
    return {1: "one", 2: "two", 3: "three", 4: "four", 5: "five"}.get(n, str(n))


def curve_command(doc: dict[str, Any]) -> str:
    """`reflexc evaluate` with the settings a curve.json records."""
    s = doc["settings"]
    most = doc["checkpoints"][-1]["training_problems"]
    return (
        f".venv/bin/reflexc evaluate specs/{s['spec']}.rfx --every {s['every']} --max-problems {most} "
        f"--problems {s['problems']} --seed {s['seed']} --mode {s['mode']} --jobs 2\n"
        "# writes build/curve/curve.json (kept as docs/data/curve.json) and curve.png (docs/img/curve.png)"
    )


# ---- reading the data ---------------------------------------------------------------------


def grid(rows: Sequence[dict[str, Any]], key: str = "success") -> dict[tuple[int, int], Any]:
    """{(transitions, seed): row[key]} of a sweep."""
    return {(r["transitions"], r["seed"]): r[key] for r in rows}


def sizes_seeds(rows: Sequence[dict[str, Any]]) -> tuple[list[int], list[int]]:
    return sorted({r["transitions"] for r in rows}), sorted({r["seed"] for r in rows})


def restarts(run: dict[str, Any]) -> list[int]:
    return [e["spent"] for e in run["events"] if "restart at" in e["event"]]


def restart_reason(run: dict[str, Any]) -> str:
    """'32% of the last 50 checked movements contradicted the knowledge (> 30%)' from the event text."""
    for e in run["events"]:
        if "restart at" in e["event"]:
            reason = e["event"].split("transitions: ", 1)[1].split(";")[0]
            return reason.replace(" (> ", ", more than ").rstrip(")")
    raise ValueError("no restart in this run")


def before_fault(run: dict[str, Any]) -> dict[str, Any]:
    return [c for c in run["checkpoints"] if c["spent"] < run["fault_at"]][-1]


def at(run: dict[str, Any], spent: int) -> dict[str, Any]:
    return next(c for c in run["checkpoints"] if c["spent"] == spent)


def first_held(run: dict[str, Any], share: float = 1.0) -> int | None:
    """The first checkpoint from which success stays at `share` or more to the end."""
    first = None
    for c in run["checkpoints"]:
        if c["success"] >= share:
            first = c["spent"] if first is None else first
        else:
            first = None
    return first


def held(run: dict[str, Any]) -> tuple[str, int | None]:
    """The share a run holds to its end and from where: ('100%', 1600), or, when it never holds
    100% to its end, ('at least 97.5%', the first checkpoint from which it holds its last share)."""
    if first_held(run) is not None:
        return "100%", first_held(run)
    level = run["checkpoints"][-1]["success"]
    return f"at least {pct(level)}", first_held(run, level)


def gap(run: dict[str, Any]) -> int:
    """The usual number of transitions between two checkpoints of a run."""
    spent = [c["spent"] for c in run["checkpoints"]]
    steps = [b - a for a, b in zip(spent, spent[1:])]
    return max(sorted(set(steps)), key=steps.count)


def by_fault(runs: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    return {r["fault"]: r for r in runs}


def solved_share(row: dict[str, Any]) -> float:
    return row["solved"] / row["problems"]


# ---- the sections -------------------------------------------------------------------------


def intro(p: Page) -> None:
    p.heading(1, "Results: do learned controllers solve problems?")
    p.add(
        "<!-- Generated by docs/results.py from docs/data/*.json: do not edit. Change a data file,",
        "     then run `make results` (or `.venv/bin/python docs/results.py`). -->",
        "",
    )
    p.para(
        "Every success rate here is that of an **emitted `controller.py`** (the file itself, imported "
        "and driven through `Controller.act`) on fresh random rover problems, with the mean commands "
        "and movements per solved problem. The problems are as hard as the paper's Fig. 3 (see "
        "[the simulator](guides/simulator.md#problem-generation-and-how-hard-the-problems-are)); "
        "training and evaluation problems come from disjoint seed streams. Each table names the data "
        "file it is built from and the command that wrote it. How the measurements are made is in "
        "[the evaluation guide](guides/evaluation.md); what was tried and not kept, and the figures "
        "that decided it, is in [decisions.md](decisions.md)."
    )


def targets(p: Page) -> None:
    rnd, loop, directed = (p.data(f"sweep_{m}.json") for m in ("random", "learn", "directed"))
    healthy = by_fault(p.data("adaptation_directed.json"))["none"]
    ceiling, retry = p.data("ceiling.json"), p.data("ceiling_retry.json")
    curve = p.data("curve.json")["checkpoints"]
    oracle = curve[0]["oracle"]["mean_movements"]
    demo = p.data("demo.json")["rows"][0]
    demo_oracle = _demo_scripted(p.data("demo.json")["rows"])
    rows = []

    # Reproduce.
    def full_sizes(sweep: list[dict[str, Any]]) -> dict[int, list[int]]:
        sizes, seeds = sizes_seeds(sweep)
        g = grid(sweep)
        return {n: [s for s in seeds if g[n, s] == 1.0] for n in sizes}

    d_full, r_full = full_sizes(directed), full_sizes(rnd)
    first_d = min(d_full)
    r_parts = [f"at {n} on {seeds_text(s)}" for n, s in r_full.items() if s]
    r_rest = [v for (n, s), v in grid(rnd).items() if v < 1.0 and n >= 3000]
    every = [n for sweep in (d_full, r_full) for n, s in sweep.items() if len(s) == len(sizes_seeds(rnd)[1])]
    share, since = held(healthy)
    rows.append(
        [
            "Reproduce: 100% of 40 problems; at how many transitions (paper: about 1250)",
            f"directed strategy: {share} from {since} on (seed 1, measured to "
            f"{healthy['checkpoints'][-1]['spent']}); 100% at {first_d} on {seeds_text(d_full[first_d])}. "
            f"Random movements only: 100% {', '.join(r_parts)}, {pspan(r_rest)} on the others from 3000 on",
            f"reached on every seed at {every[0]}"
            if every
            else "reached on some seeds, not on every seed at once",
            "[directed](#the-directed-strategy-the-default-of-reflexc-learn), "
            "[random](#random-movements-only-the-papers-step-1), "
            "[adaptation](#a-changed-robot)",
        ]
    )

    # Beat.
    learned = [1 - len(r["learned_failed"]) / r["problems"] for r in p.data("ceiling_learned.json")]
    scripted = [
        1 - len(r["scripted_failed"]) / r["problems"] for r in p.data("ceiling_scripted.json")["rows"]
    ]
    total = sum(r["problems"] for r in ceiling)
    rows.append(
        [
            f"Beat: 100% of {ceiling[0]['problems']} problems with at most {ceiling[0]['transitions']} "
            f"transitions, {len(ceiling)} seeds",
            f"directed: {pcts(learned)}. The scripted rover that sees "
            f"every obstacle: {pcts(scripted)}; before, {len(retry['solved_by_none'])} of the {total} problems "
            "defeated it and every learned controller tried",
            "reached" if min(learned) == 1.0 else "not reached",
            "[how close to 100%](#how-close-to-100-a-controller-can-get)",
        ]
    )

    # Efficiency.
    moves = [c["learned"]["mean_movements"] for c in curve]
    g = grid(directed, "movements")
    sizes, _ = sizes_seeds(directed)
    ok_from = next(n for n in sizes if all(v / oracle <= 1.5 for (m, _), v in g.items() if m >= n))
    worst = max(g.items(), key=lambda kv: kv[1])
    rows.append(
        [
            "Efficiency: movements per solved problem within 1.5x the scripted rover's",
            f"curve: {span(moves, dec)} against {dec(oracle)} ({span([m / oracle for m in moves], ratio2)}x); "
            f"`make demo`: {dec(demo['mean_movements'])} against its scripted rover's "
            f"{dec(demo_oracle['mean_movements'])} ({dec(demo['mean_movements'] / demo_oracle['mean_movements'], 2)}x); "
            "directed at "
            f"{worst[0][0]} on seed {worst[0][1]}: {dec(worst[1])} ({dec(worst[1] / oracle)}x)",
            f"reached from {ok_from} transitions on",
            "[learning curve](#the-learning-curve-the-papers-fig-14), "
            "[directed](#the-directed-strategy-the-default-of-reflexc-learn)",
        ]
    )

    # Adaptation.
    runs = adaptation_seed_runs(p)
    loop_runs = by_fault(p.data("adaptation.json"))
    directed_runs = by_fault(p.data("adaptation_directed.json"))
    cells, reached = [], []
    quick = [f for f in ("slow_motors", "big_obstacles") if directed_runs[f]["recovered_after"] == 0]
    if quick:
        cells.append(
            " and ".join(FAULT_SHORT[f] for f in quick)
            + f": {pspan(directed_runs[f]['success_after'] for f in quick)} right after the fault (+0, seed 1)"
        )
    for fault in ("swap_turns", "dead_touch"):
        per_seed = [runs[s][fault]["recovered_after"] for s in sorted(runs)]
        shown = ", ".join("not by 4000" if r is None else f"+{r}" for r in per_seed)
        cells.append(
            f"{FAULT_SHORT[fault]}: {shown} on seeds 1-3 (directed), "
            f"+{loop_runs[fault]['recovered_after']} (loop, seed 1)"
        )
        if all(r is not None and r <= 1000 for r in per_seed):
            reached.append(fault)
    reached += quick
    best = [max(solved_share(r) for r in fault_rows("dead_touch", s, p)) for s in (1, 2, 3)]
    cells.append(f"learning from scratch with the dead sensor reaches {pspan(best)} at best")
    missing = [FAULT_SHORT[f] for f in FAULT_ORDER if f not in reached]
    rows.append(
        [
            "Adaptation: back to 95% within 1000 transitions after each fault",
            "; ".join(cells),
            f"reached for {words(len(reached))} faults of four; not for the {', '.join(missing)}"
            if missing
            else "reached for every fault",
            "[a changed robot](#a-changed-robot)",
        ]
    )

    # The Controller flags the fault.
    det = p.data("fault_detection_directed.json")["rows"]
    flagged = {f: [r["flagged_after"][f] for r in det if r["flagged_after"][f] is not None] for f in FAULTS}
    false_alarms = sum(r["flagged_after"]["healthy"] is not None for r in det)
    swap_random = next(r for r in p.data("fault_detection_random.json")["rows"] if r["fault"] == "swap_turns")
    sizes = sorted({r["transitions"] for r in det})
    misses = sorted({len(det) - len(flagged[f]) for f in ("dead_touch", "swap_turns")})
    rows.append(
        [
            "The emitted `Controller` flags the faults on its own",
            f"`reflexc learn`'s module, {sizes[0]}-{sizes[-1]} transitions, {len(det)} runs: dead touch sensor "
            f"in {len(flagged['dead_touch'])} (after {span(flagged['dead_touch'])} movements), swapped turns in "
            f"{len(flagged['swap_turns'])} ({span(flagged['swap_turns'])}), "
            + ("no false alarm" if not false_alarms else f"{false_alarms} false alarms")
            + f"; `reflexc compile`'s (random movements): swapped turns after {swap_random['needs_relearning_after']}",
            "reached for the faults that need re-learning, with misses on "
            f"{'-'.join(map(str, misses))} runs in {len(det)}",
            "[does the emitted controller flag a fault](#does-the-emitted-controller-flag-a-fault-on-its-own)",
        ]
    )

    # Q-learning.
    learned_rates = [c["learned"]["success_rate"] for c in curve]
    q_rates = [c["qlearning"]["success_rate"] for c in curve]
    rows.append(
        [
            "Higher success than tabular Q-learning at every checkpoint",
            f"learned {pspan(learned_rates)}, Q-learning {pspan(q_rates)} at "
            f"{curve[0]['transitions']}-{curve[-1]['transitions']} transitions",
            "reached" if all(a > b for a, b in zip(learned_rates, q_rates)) else "not reached",
            "[learning curve](#the-learning-curve-the-papers-fig-14)",
        ]
    )
    p.heading(2, "The targets, in one table")
    p.table(["target", "measured", "status", "where"], "llll", rows)


FAULT_SHORT = {
    "swap_turns": "swapped turns",
    "dead_touch": "dead touch sensor",
    "slow_motors": "slow motors",
    "big_obstacles": "larger obstacles",
}


def fault_rows(fault: str, seed: int, p: Page) -> list[dict[str, Any]]:
    return [r for r in p.data("fault_ceiling.json") if r["fault"] == fault and r["seed"] == seed]


def adaptation_seed_runs(p: Page) -> dict[int, dict[str, dict[str, Any]]]:
    """Seed -> fault -> run, measured every 100 transitions (seed 1's healthy run every 250-300)."""
    seed1 = by_fault(p.data("adaptation_directed_fine.json"))
    seed1["none"] = by_fault(p.data("adaptation_directed.json"))["none"]
    return {
        1: seed1,
        2: by_fault(p.data("adaptation_directed_seed2.json")),
        3: by_fault(p.data("adaptation_directed_seed3.json")),
    }


def sweep_table(
    p: Page, rows: list[dict[str, Any]], extra: Callable[[int], object] | None = None, extra_head: str = ""
) -> None:
    sizes, seeds = sizes_seeds(rows)
    g = grid(rows)
    head = ["transitions", *(f"seed {s}" for s in seeds), "mean"] + ([extra_head] if extra else [])
    body = []
    for n in sizes:
        cells: list[object] = [n, *(pct(g[n, s]) for s in seeds), pct(mean(g[n, s] for s in seeds))]
        if extra:
            cells.append(extra(n))
        body.append(cells)
    p.table(head, "r" * len(head), body)


def chains_text(rows: list[dict[str, Any]]) -> str:
    layers = [r["layers"] for r in rows]
    usual = max(set(layers), key=layers.count)
    odd = [f"{r['layers']} at seed {r['seed']} with {r['transitions']}" for r in rows if r["layers"] != usual]
    complete = all(r["complete"] for r in rows)
    head = (
        "Every configuration found a complete chain"
        if complete
        else "Not every configuration found a complete chain"
    )
    return f"{head} ({usual} layers" + ("; " + ", ".join(odd) if odd else "") + ")."


def robots(p: Page) -> None:
    """The one table across robots (bench/robots_table.py)."""
    name = "robots.json"
    if not (DATA / name).exists():
        return
    doc = p.data(name)
    p.heading(2, "Across robots")
    p.para(
        f"Each bundled robot, on {doc['problems']} fresh problems per seed: the controller compiled "
        "from random movements, the controller of `reflexc learn` (directed strategy, its defaults), "
        "the robot's scripted reference that reads the true state (the ceiling), a uniformly random "
        "controller and tabular Q-learning trained on as many transitions as the largest `learn` "
        "size. Each cell: mean success over the seeds (lowest and highest seed in brackets) / mean "
        "movements per solved problem; `chains` counts the seeds whose chain (or, with the policy "
        "planner, whose policy) reaches the goal; `verified` is what `reflexc verify` found under the "
        "learned outcome model: the mean share of the states the robot can get into from those the "
        "data visited from which the network reaches the goal, and the cycles with no way out over "
        "all seeds. A robot named with a planner is that robot compiled with the planner its spec "
        "does not choose: the baseline beside it."
    )
    for robot, entry in sorted(doc["robots"].items()):
        rows = entry["rows"]
        seeds = [r["seed"] for r in rows]

        def cell(cells: list[dict[str, Any]]) -> str:
            shares = [c["solved"] / c["problems"] for c in cells]
            solved = [c for c in cells if c["solved"]]
            moves = mean([c["movements"] for c in solved]) if solved else None
            low, high = min(shares), max(shares)
            spread = f" ({pct(low)}-{pct(high)})" if low != high else ""
            return f"{pct(mean(shares))}{spread} / {dec(moves) if moves is not None else '-'}"

        def verified(cells: list[dict[str, Any]]) -> str:
            known = [c for c in cells if c.get("entered")]
            if not known:
                return "-"
            share = mean([c["entered_reach"] / c["entered"] for c in known])
            cycles = sum(c["model_cycles"] for c in known)
            return f"{pct(share)}, {cycles} cycle{'s' * (cycles != 1)}"

        table = []
        for kind, label in (("compile", "compiled from {n} random"), ("learn", "`learn`, {n} transitions")):
            for n in entry[kind]:
                cells = [r[kind][str(n)] for r in rows]
                complete = sum(bool(r["complete"][f"{kind} {n}"]) for r in rows)
                table.append([label.format(n=n), cell(cells), f"{complete}/{len(rows)}", verified(cells)])
        q = rows[0]["qlearning"]["transitions"]
        for key, label in (
            ("scripted", "scripted (true state)"),
            ("random", "uniformly random"),
            ("qlearning", f"Q-learning, {q} transitions"),
        ):
            table.append([label, cell([r[key] for r in rows]), "", ""])
        p.heading(3, f"{robot} ({seeds_text(seeds)})")
        if entry.get("note"):
            p.para(entry["note"])
        p.table(["controller", "success / movements per solved", "chains", "verified"], "lrrr", table)
    p.command(name)
    robot_targets(p, {robot: entry for robot, entry in doc["robots"].items() if "(" not in robot})


# The cross-robot targets: a learned controller within TARGET_POINTS of the scripted reference,
# from at most TARGET_COMPILE random transitions and within TARGET_LEARN of `reflexc learn`; with
# more random data no seed losing more than TARGET_LOSS points.
TARGET_POINTS, TARGET_LOSS, TARGET_COMPILE, TARGET_LEARN = 1, 2, 3000, 600


def target_cell(shares: dict[int, float], limit: int, need: float) -> tuple[str, bool]:
    """The share at the largest size within `limit` (as a designer would collect it), and whether
    it reaches `need`; bold when it does not."""
    sizes = [n for n in shares if n <= limit]
    if not sizes:
        return "-", False
    n = max(sizes)
    ok = shares[n] >= need - 1e-9
    text = f"{pct(shares[n])} at {n}"
    return (text if ok else f"**{text}**"), ok


def robot_targets(p: Page, entries: dict[str, dict[str, Any]]) -> None:
    """Each robot and seed against the targets, from the rows of the table above."""
    p.heading(3, "The targets, per robot and seed")
    p.para(
        f"Each robot with the planner and generalizer its spec chooses, seed by seed: the scripted "
        f"reference's share of the problems; the controller compiled from the largest random collection of at "
        f"most {TARGET_COMPILE} transitions and that of `learn` at the largest size of at most "
        f"{TARGET_LEARN} (target: the scripted share minus {TARGET_POINTS} point); the most the success fell from a smaller "
        f"random collection to a larger one (target: at most {TARGET_LOSS} points); and the cycles "
        "`reflexc verify` found, over every network of the row (target: none), with how many of them "
        "the data never made (from none of their states did a logged movement make the network's "
        "action: the model's generalization; [verify](reference/command-line.md#verify)). A cell "
        "that misses its target is in bold."
    )
    body = []
    met = {"compile": 0, "learn": 0, "loss": 0, "cycles": 0}
    for robot, entry in sorted(entries.items()):
        for r in entry["rows"]:
            share = {
                kind: {int(n): c["solved"] / c["problems"] for n, c in r[kind].items()}
                for kind in ("compile", "learn")
            }
            scripted = r["scripted"]["solved"] / r["scripted"]["problems"]
            need = scripted - TARGET_POINTS / 100
            cells: list[object] = [robot, r["seed"], pct(scripted)]

            for kind, limit in (("compile", TARGET_COMPILE), ("learn", TARGET_LEARN)):
                text, ok = target_cell(share[kind], limit, need)
                cells.append(text)
                met[kind] += ok
            sizes = sorted(share["compile"])
            drops = [
                (share["compile"][a] - share["compile"][b], a, b)
                for i, a in enumerate(sizes)
                for b in sizes[i + 1 :]
            ]
            drop, a, b = max(drops, default=(0.0, 0, 0))
            ok = drop <= TARGET_LOSS / 100 + 1e-9
            text = f"{num(100 * drop)} points ({a} to {b})" if drop > 0 else "none"
            cells.append(text if ok else f"**{text}**")
            met["loss"] += ok
            networks = [c for kind in ("compile", "learn") for c in r[kind].values()]
            cycles = sum(c.get("model_cycles", 0) for c in networks)
            never = [c["model_cycles_never_made"] for c in networks if "model_cycles_never_made" in c]
            text = str(cycles)
            if cycles and len(never) == len(networks):  # measured for every network of the row
                text += f" ({sum(never)} never made)"
            cells.append(text if cycles == 0 else f"**{text}**")
            met["cycles"] += cycles == 0
            body.append(cells)
    head = [
        "robot",
        "seed",
        "scripted",
        f"compiled, at most {TARGET_COMPILE}",
        f"`learn`, at most {TARGET_LEARN}",
        "largest loss with more data",
        "verify's cycles",
    ]
    p.table(head, "lrrrrrr", body)
    p.para(
        f"Met on {met['compile']} of {len(body)} (robot, seed) pairs compiled from random transitions, "
        f"{met['learn']} with `learn`, {met['loss']} for the loss with more data and {met['cycles']} "
        "for verify's cycles."
    )


def random_sweep(p: Page) -> None:
    rows = p.data("sweep_random.json")
    curve = p.data("curve.json")["checkpoints"][0]
    p.heading(2, "Random movements only (the paper's Step 1)")
    p.para(
        "Knowledge compiled from N random movements (`reflexc collect`, then `reflexc compile`), with the "
        "contrast generalizer of [the learning guide](guides/learning.md); a uniformly random controller on "
        "the same problems for reference."
    )
    p.command("sweep_random.json")
    randoms = {r["seed"]: r["random_success"] for r in rows}
    sweep_table(p, rows, lambda n: pspan(randoms.values()), "random controller")
    big = [r for r in rows if r["transitions"] >= 3000]
    moves = [r["movements"] / curve["oracle"]["mean_movements"] for r in big]
    p.para(
        f"Mean commands per solved problem {span((r['commands'] for r in big), dec)} (movements "
        f"{span((r['movements'] for r in big), dec)}) for the learned controllers at 3000 and more. On seed 1's "
        f"problems (the learning curve below) the random controller needs {dec(curve['random']['mean_commands'])} "
        f"commands ({dec(curve['random']['mean_movements'])} movements) per solved problem, and the scripted "
        f"rover that sees the true state {dec(curve['oracle']['mean_commands'])} "
        f"({dec(curve['oracle']['mean_movements'])}), so the learned ones use {span(moves, dec)} times its "
        "movements. " + chains_text(rows)
    )
    sizes, seeds = sizes_seeds(rows)
    g = grid(rows)
    at3000 = [g[n, s] for n in sizes if n >= 3000 for s in seeds]
    p.para(
        f"The paper reports every problem solved above about 1250 records. With random movements only, "
        f"reflexc solves {pspan(at3000)} of 40 problems from 3000 transitions on, on all {words(len(seeds))} "
        f"seeds, and {pspan(g[sizes[0], s] for s in seeds)} at {sizes[0]}. What the remaining failures are "
        "(traced with `reflexc explain` and the `budget`/`cycle` reasons of `reflexc evaluate`): commands "
        "running out while wall-following around large unknown obstacles, and rare limit cycles that the "
        "escape does not break."
    )


def loop_sweep(p: Page) -> None:
    rows, rnd = p.data("sweep_learn.json"), p.data("sweep_random.json")
    p.heading(2, "The paper's loop")
    p.para(
        "`reflexc learn --strategy loop --random-first 1000 --round-size 500`: random movements, then "
        "movements chosen by the knowledge with 20% random ones, re-learning from all data every round, "
        "and every knowledge-chosen movement checked against the learned outcome table."
    )
    p.command("sweep_learn.json")
    sweep_table(p, rows)
    sizes, seeds = sizes_seeds(rows)
    g, gr = grid(rows), grid(rnd)
    same = all(g[sizes[0], s] == gr.get((sizes[0], s)) for s in seeds)
    text = []
    if same:
        text.append(f"({sizes[0]} is the loop's random start, hence the same as the random sweep above.)")
    text.append(
        f"At {sizes[1]} transitions the loop reaches {pct(mean(g[sizes[1], s] for s in seeds))} on average."
    )
    for r in rows:
        if not r["complete"]:
            later = [g[n, r["seed"]] for n in sizes if n > r["transitions"]]
            text.append(
                f"Seed {r['seed']} at {r['transitions']}: {pct(r['success'])} with an incomplete chain of "
                f"{r['layers']} layers. A false alarm of the knowledge check had discarded the data shortly "
                "before ([decisions.md](decisions.md#check-movements-against-the-first-outcome-table))"
                + (f"; at {sizes[-1]} it is back at {pct(later[-1])}." if later else ".")
            )
    p.para(" ".join(text))


def directed_sweep(p: Page) -> None:
    rows, loop = p.data("sweep_directed.json"), p.data("sweep_learn.json")
    oracle = p.data("curve.json")["checkpoints"][0]["oracle"]["mean_movements"]
    p.heading(2, "The directed strategy (the default of reflexc learn)")
    p.para(
        "`reflexc learn`'s defaults: 400 random movements among the actions that can do something, then "
        "rounds of 100 in which untried actions come first in each layer's situation "
        "([the learning guide](guides/learning.md#learning-from-few-transitions---strategy-directed))."
    )
    p.command("sweep_directed.json")
    gl = grid(loop)
    _, loop_seeds = sizes_seeds(loop)
    sweep_table(
        p,
        rows,
        lambda n: pct(mean(gl[n, s] for s in loop_seeds)) if (n, loop_seeds[0]) in gl else "-",
        "the loop (mean)",
    )
    sizes, seeds = sizes_seeds(rows)
    g = grid(rows)
    ratios = {(r["transitions"], r["seed"]): r["movements"] / oracle for r in rows}
    later = [v for (n, _), v in ratios.items() if n > sizes[0]]
    worst_seed = min(seeds, key=lambda s: min(g[n, s] for n in sizes))
    loop_means = {n: mean(gl[n, s] for s in loop_seeds) for n in sorted({n for n, _ in gl})}
    loop_best = max(loop_means, key=lambda n: loop_means[n])
    p.para(
        f"Movements per solved problem {span((r['movements'] for r in rows), dec)} ({span(ratios.values(), dec)} "
        f"times the scripted rover's {dec(oracle)} on seed 1's problems; {span(later, dec)} from {sizes[1]} on). With "
        f"{sizes[0]} transitions the directed strategy solves {pct(mean(g[sizes[0], s] for s in seeds))} on "
        f"average; the loop, at any size up to {max(loop_means)}, at most {pct(loop_means[loop_best])} (at "
        f"{loop_best}). Seed {worst_seed} "
        f"drops to {pspan(g[n, worst_seed] for n in sizes[1:])} with more data. That is why `reflexc learn` and "
        "`reflexc demo` use it by default ([decisions.md](decisions.md#the-directed-strategy-as-the-default)); "
        "`--strategy loop --random-first 1000 --round-size 500` is the paper's loop."
    )


def dropping(p: Page) -> None:
    rows, rnd = p.data("sweep_dropping.json"), p.data("sweep_random.json")
    p.heading(2, "The paper's dropping rule as the generalizer")
    p.para('Random movements only, everything else equal, with `generalizer = "dropping"`:')
    p.command("sweep_dropping.json")
    sizes, seeds = sizes_seeds(rows)
    g = grid(rows)
    p.table(
        ["transitions", *(f"seed {s}" for s in seeds)],
        "r" * (len(seeds) + 1),
        [[n, *(pct(g[n, s]) for s in seeds)] for n in sizes],
    )
    contrast = [r["layers"] for r in rnd if r["transitions"] in sizes and r["seed"] in seeds]
    p.para(
        "The dropping rule keeps every literal the positives share; its networks have "
        f"{span(r['layers'] for r in rows)} layers (against {span(contrast)} with the contrast generalizer "
        "on the same data), most of them subgoals that only skewed data suggest."
    )


def learning_curve(p: Page) -> None:
    doc = p.data("curve.json")
    cps = doc["checkpoints"]
    p.heading(2, "The learning curve (the paper's Fig. 14)")
    p.para(
        "Random training problems; every ten of them the knowledge is compiled from all records so far, "
        "emitted, and run on the same 40 evaluation problems as a uniformly random controller, a scripted "
        "rover that sees the true state, and tabular Q-learning trained on as many transitions "
        "([the evaluation guide](guides/evaluation.md) says how)."
    )
    p.command("curve.json")
    p.para("![learning curve](img/curve.png)")
    p.para(
        f"Each cell is success on the {doc['settings']['problems']} evaluation problems / mean movements per "
        "solved problem (mean commands in brackets)."
    )

    def cell(c: dict[str, Any], name: str, full: bool) -> str:
        s = c[name]
        if not s["solved"]:
            return f"{pct(s['success_rate'])} / -"
        text = f"{pct(s['success_rate'])} / {dec(s['mean_movements'])}"
        return text + (f" ({dec(s['mean_commands'])})" if full else "")

    body = []
    for i, c in enumerate(cps):
        full = i == 0
        body.append(
            [
                c["training_problems"],
                c["transitions"],
                cell(c, "learned", True),
                cell(c, "random", full),
                cell(c, "oracle", full),
                cell(c, "qlearning", full),
            ]
        )
    p.table(
        ["training problems", "transitions", "learned", "random", "scripted (true state)", "Q-learning"],
        "rrrrrr",
        body,
    )
    layers = sorted({c["layers"] for c in cps})
    complete = all(c["complete"] for c in cps)
    learned = [c["learned"]["success_rate"] for c in cps]
    moves = [c["learned"]["mean_movements"] for c in cps]
    oracle = cps[0]["oracle"]["mean_movements"]
    best_from = next(c for c in cps if c["learned"]["success_rate"] == max(learned))
    rnd = cps[0]["random"]
    p.para(
        ("Every checkpoint had a complete " if complete else "Not every checkpoint had a complete ")
        + f"{'-'.join(map(str, layers))}-layer chain."
    )
    p.bullets(
        [
            f"**The learned controller solves {pspan(learned)} from the first checkpoint on** "
            f"({cps[0]['transitions']} transitions, {cps[0]['training_problems']} training problems), and "
            f"{pct(max(learned))} from {best_from['transitions']} on; the paper reports 100% above about 1250 "
            "records.",
            f"**Efficiency**: {span(moves, dec)} movements per solved problem against the scripted rover's "
            f"{dec(oracle)}, {span([m / oracle for m in moves], dec)} times as many (the scripted rover reads the "
            "true state).",
            f"**The random controller** solves {pct(rnd['success_rate'])} with {dec(rnd['mean_movements'] / oracle)} "
            f"times the scripted rover's movements ({dec(rnd['mean_movements'])}).",
            f"**Tabular Q-learning solves {pspan(c['qlearning']['success_rate'] for c in cps)}** at every "
            f"checkpoint (up to {cps[-1]['transitions']} steps). The reward comes only at the end of a two-stage "
            "task that random moves rarely finish, and the table never carries value back from the goal. This is "
            "the contrast the paper draws: a learner that reuses one-step transitions as knowledge gets far with "
            "data that a reward-driven tabular learner cannot use yet.",
        ]
    )


def ceiling(p: Page) -> None:
    now = p.data("ceiling_scripted.json")["rows"]
    rows, retry = p.data("ceiling.json"), p.data("ceiling_retry.json")
    p.heading(2, "How close to 100% a controller can get")
    n = now[0]["problems"]
    p.para(
        "The scripted rover of [the evaluation guide](guides/evaluation.md#the-references-and-what-each-is-for) "
        "sees every obstacle and drives the same rover with the same seven actions, plan-path (PP) included; "
        "beside it, the controller the directed strategy learns from 600 transitions in all (the paper's open "
        "problem: random movements rarely reach the later stages of the task). "
        f"On {n} problems per seed, with PP planning with the clearance the rover needs "
        "([the simulator](guides/simulator.md#target_reachable-the-clearance-test-and-its-hysteresis)):"
    )
    p.command("ceiling_scripted.json", "ceiling_learned.json")
    seeds = [r["seed"] for r in now]
    solved = [1 - len(r["scripted_failed"]) / r["problems"] for r in now]
    learned_now = p.data("ceiling_learned.json")
    learned_rate = [1 - len(r["learned_failed"]) / r["problems"] for r in learned_now]
    p.table(
        [f"{n} problems", *(f"seed {s}" for s in seeds), "mean"],
        "l" + "r" * (len(seeds) + 1),
        [
            ["scripted rover (sees every obstacle)", *map(pct, solved), pct(mean(solved))],
            [
                "not solved",
                *(len(r["scripted_failed"]) for r in now),
                sum(len(r["scripted_failed"]) for r in now),
            ],
            [
                "commands per solved problem",
                *(dec(r["mean_commands"]) for r in now),
                dec(mean(r["mean_commands"] for r in now)),
            ],
            [
                "movements per solved problem",
                *(dec(r["mean_movements"]) for r in now),
                dec(mean(r["mean_movements"] for r in now)),
            ],
            [
                f"learned, directed, {learned_now[0]['transitions']} transitions",
                *map(pct, learned_rate),
                pct(mean(learned_rate)),
            ],
            [
                "failed by both",
                *(len(r["both_failed"]) for r in learned_now),
                sum(len(r["both_failed"]) for r in learned_now),
            ],
        ],
    )
    failed = [(r["seed"], int(i), why) for r in now for i, why in r["scripted_failed"].items()]
    kinds = []
    for why, label in (("cycle", "a limit cycle"), ("budget", "running out of commands"), ("stuck", "stuck")):
        these = [f"{s}#{i}" for s, i, w in failed if w == why]
        if these:
            kinds.append(f"{label} ({', '.join(these)})")
    before = [1 - len(r["scripted_failed"]) / r["problems"] for r in rows]
    learned_before = [1 - len(r["learned_failed"]) / r["problems"] for r in rows]
    p.para(
        f"Before, with PP planning with the rover's half-diagonal, the scripted rover solved {pcts(before)} "
        f"(mean {pct(mean(before))}) and the learned controller {pcts(learned_before)} (mean "
        f"{pct(mean(learned_before))}; below). The scripted rover's failures left: {len(failed)} of "
        f"{sum(r['problems'] for r in now)} problems, " + "; ".join(kinds) + ". " + CEILING_TRACED
    )
    p.para("![problems the all-seeing scripted rover does not solve](img/scripted_failures.png)")
    p.para(f"*`{CEILING_DRAW}`*")
    p.heading(3, "Before: PP with the half-diagonal, against a learned controller")
    first = rows[0]
    p.para(
        f"With only {first['transitions']} transitions in all (the paper's open problem: random movements "
        "rarely reach the later stages of the task), the directed strategy against the scripted rover, on the "
        f"same {first['problems']} problems per seed, both with PP as it was before the clearance above "
        "(the half-diagonal, graph vertices that far from the walls)."
    )
    p.command("ceiling.json", "ceiling_retry.json")
    scripted = before
    learned = [1 - len(r["learned_failed"]) / r["problems"] for r in rows]
    p.table(
        [f"{first['problems']} problems", *(f"seed {s}" for s in seeds), "mean"],
        "l" + "r" * (len(seeds) + 1),
        [
            ["scripted rover (sees every obstacle)", *map(pct, scripted), pct(mean(scripted))],
            [
                f"learned, directed, {first['transitions']} transitions",
                *map(pct, learned),
                pct(mean(learned)),
            ],
            [
                "failed by both",
                *(len(r["both_failed"]) for r in rows),
                sum(len(r["both_failed"]) for r in rows),
            ],
        ],
    )
    reasons = [v for r in rows for v in r["scripted_failed"].values()]
    total = sum(r["problems"] for r in rows)
    both = sum(len(r["both_failed"]) for r in rows)
    own = sum(len(r["learned_failed"]) for r in rows) - both
    learned_reasons = sorted({v for r in rows for v in r["learned_failed"].values()})
    better = [r["seed"] for r, a, b in zip(rows, learned, scripted) if a > b]
    pair = lambda sp: f"{sp[0]}#{sp[1]}"  # noqa: E731
    p.para(
        f"The scripted rover's {len(reasons)} failures in {total} problems were limit cycles "
        f"({reasons.count('cycle')}) and running out of commands ({reasons.count('budget')}). In those traced "
        "(seed 3 #2 and #90, seed 4 #82, seed 5 #176), plan-path led the rover into a narrow gap (between two "
        "obstacles, or an obstacle and the wall) that the map planner judged wide enough, and the rover did not "
        "get through before its commands ran out; the PP of now solves all four."
    )
    text = (
        "Each problem is solvable in the generator's sense (a planner that sees everything finds a path), but "
        f"was not for this rover with that plan-path. {both} of the {len(reasons)} defeated the learned controller "
        f"as well. Controllers learned from {retry['transitions']} transitions ({seeds_text(retry['seeds'])}, "
        f"`--retry`) solve {len(retry['solved_by_some'])} of those {both} "
        f"({', '.join(map(pair, retry['solved_by_some']))}) and none of the other {len(retry['solved_by_none'])} "
        f"({', '.join(map(pair, retry['solved_by_none']))})"
    )
    if better:
        text += "; the learned one did beat the scripted rover on " + ", ".join(
            f"seed {s} ({pct(learned[seeds.index(s)])} against {pct(scripted[seeds.index(s)])})"
            for s in better
        )
    text += (
        f". Its other {own} failures were its own, every one "
        + ("ran out of commands" if learned_reasons == ["budget"] else "/".join(learned_reasons))
        + "; those traced were the contact layer answering a touch with the movement that undoes the last "
        "turn, so that the turn and the touch repeat (a contact code seen fewer than `tree_min_samples` times "
        "gets no branch of its own; [decisions.md](decisions.md#tree_min_samples-stays-at-15))."
    )
    p.para(text)


def adaptation(p: Page) -> None:
    runs = by_fault(p.data("adaptation_directed.json"))
    fine = by_fault(p.data("adaptation_directed_fine.json"))
    p.heading(2, "A changed robot")
    p.heading(3, "A fault at 2000 transitions, with reflexc learn's defaults")
    p.para(
        "The learning loop (`reflexc learn --fault NAME --fault-at 2000 --curve 40`) with each fault of the "
        f"simulated rover; after a re-learning (about every {gap(runs['none'])} transitions) the emitted "
        "`controller.py` drives the rover as it is at that moment (with the fault from 2000 on) on 40 fresh "
        "problems. The point at 2000 is the healthy knowledge on the changed robot."
    )
    p.command("adaptation_directed.json")
    p.para("![success against transitions with each fault, directed strategy](img/adaptation_directed.svg)")
    adaptation_table(p, runs, fine)
    healthy = runs["none"]
    swap, dead = runs["swap_turns"], runs["dead_touch"]
    fswap, fdead = fine["swap_turns"], fine["dead_touch"]
    quiet = [f for f in ("slow_motors", "big_obstacles") if not restarts(runs[f])]
    restart = restarts(fswap)[0]
    after_restart = [c for c in fswap["checkpoints"] if c["spent"] > restart]
    back = next(c for c in after_restart if c["success"] >= TARGET)
    rest = [c["success"] for c in after_restart if c["spent"] > back["spent"]]
    dead_back = at(dead, dead["fault_at"] + dead["recovered_after"])
    dead_rest = [c["success"] for c in dead["checkpoints"] if c["spent"] >= dead_back["spent"]]
    share, since = held(healthy)
    p.bullets(
        [
            f"**Healthy, the controller solves {share} of the 40 problems from {since} on**"
            + f", measured every {gap(healthy)} transitions to {healthy['checkpoints'][-1]['spent']}, "
            + ("with no false alarm" if not restarts(healthy) else "with false alarms")
            + (
                f': the paper\'s "every problem solved above about 1250 records", reproduced at {since}.'
                if share == "100%"
                else ': the paper\'s "every problem solved above about 1250 records" is not reproduced on this '
                "seed."
            ),
            f"**{words(len(quiet)).capitalize()} of the four faults need no re-learning.** The healthy knowledge "
            "still solves "
            + " and ".join(f"{pct(runs[f]['success_after'])} with {FAULT_SHORT[f]}" for f in quiet)
            + " (a movement runs until a quantized reading changes, so slower motors just take longer); "
            "neither is flagged.",
            f"**Swapped turns are flagged {swap['detected_after']} transitions after the fault** "
            f"({restart_reason(swap)}; the check is [against the first outcome table]"
            "(decisions.md#check-movements-against-the-first-outcome-table)). Measured after every re-learning "
            f"(below), the {after_restart[0]['kept']} random movements after the restart give "
            f"{pct(after_restart[0]['success'])}, the next round {pct(after_restart[1]['success'])}: **back at 95% "
            f"{fswap['recovered_after']} transitions after the fault**, and at {pspan(rest)} from the next round "
            f"on (to {fswap['checkpoints'][-1]['spent']}).",
            f"**A dead touch sensor costs {num(100 * (before_fault(dead)['success'] - dead['success_after']))} "
            f"points**, is flagged after {dead['detected_after']} transitions and is back at 95% after "
            f"{fdead['recovered_after']} (measured every 100; {dead['recovered_after']} in the table), then at "
            f"{pspan(dead_rest)}.",
        ]
    )
    p.para("Measured after every re-learning (every 100 transitions), 2000-4000:")
    p.command("adaptation_directed_fine.json")
    series = []
    for fault, run in fine.items():
        faulty = [c for c in run["checkpoints"] if c["faulty"]]
        r = restarts(run)[0]
        pre = [c for c in faulty if c["spent"] < r]
        post = [c for c in faulty if c["spent"] > r]
        series.append(f"{fault}: {series_text(pre)}, restart at {r}, then {series_text(post)}")
    p.para("; ".join(series) + ".")

    # Three seeds.
    p.heading(3, "Three seeds, measured after every re-learning")
    p.command("adaptation_directed_seed2.json", "adaptation_directed_seed3.json")
    p.para(
        "Seed 1 is the run above, measured every 100 (its healthy run every "
        f"{gap(by_fault(p.data('adaptation_directed.json'))['none'])})."
    )
    seeds = adaptation_seed_runs(p)
    body = []
    for seed, faults in seeds.items():
        h = faults["none"]
        cell = pct(at(h, h["fault_at"])["success"])
        if at(h, h["fault_at"])["success"] < TARGET:
            cell += f" ({pct(h['checkpoints'][-1]['success'])} from {first_held(h, TARGET)})"
        body.append([seed, cell, recovery_cell(faults["swap_turns"]), recovery_cell(faults["dead_touch"])])
    p.table(
        [
            "seed",
            "healthy, at 2000",
            "swapped turns: flagged / back at 95%",
            "dead touch sensor: flagged / back at 95%",
        ],
        "rrll",
        body,
    )
    swap_ok = [s for s, f in seeds.items() if (f["swap_turns"]["recovered_after"] or 10**9) <= 1000]
    dead_ok = [s for s, f in seeds.items() if (f["dead_touch"]["recovered_after"] or 10**9) <= 1000]
    text = [
        "Swapped turns: back at 95% within 1000 transitions on "
        + (f"all {words(len(seeds))} seeds." if len(swap_ok) == len(seeds) else f"{seeds_text(swap_ok)}.")
    ]
    for seed, f in seeds.items():
        run = f["swap_turns"]
        r = restarts(run)
        if r and run["recovered_after"] is not None and run["fault_at"] + run["recovered_after"] < r[0]:
            good = [
                c for c in run["checkpoints"] if c["faulty"] and c["spent"] < r[0] and c["success"] >= TARGET
            ]
            post = [c["success"] for c in run["checkpoints"] if c["spent"] > r[0]]
            text.append(
                f"On seed {seed} the re-learned knowledge had already taken the fault in ("
                + ", ".join(f"{pct(c['success'])} at {c['spent']}" for c in good)
                + f") when the first table's contradictions discarded it at {r[0]}; learned again from scratch, "
                f"it stays at {pspan(post)}."
            )
    text.append(f"The dead touch sensor: within 1000 on {seeds_text(dead_ok)} only." if dead_ok else "")
    alarms = sum(bool(restarts(f["none"])) for f in seeds.values())
    text.append(
        f"No false alarm in the {words(len(seeds))} healthy runs."
        if not alarms
        else f"{alarms} false alarms."
    )
    p.para(" ".join(t for t in text if t))


def series_text(cps: Sequence[dict[str, Any]]) -> str:
    """'0, 2.5, 32.5, 30% at 2000-2300' (or '90% at 2000-2700' when they are all the same)."""
    values = [c["success"] for c in cps]
    where = f"{cps[0]['spent']}" + (f"-{cps[-1]['spent']}" if len(cps) > 1 else "")
    if len(set(values)) == 1:
        return f"{pct(values[0])} at {where}"
    return f"{pcts(values)} at {where}"


def recovery_cell(run: dict[str, Any]) -> str:
    r = restarts(run)
    flagged = f"+{run['detected_after']}" if run["detected_after"] is not None else "never"
    end = run["checkpoints"][-1]["spent"]
    back = run["recovered_after"]
    if back is None:
        pre = [c["success"] for c in run["checkpoints"] if c["faulty"] and (not r or c["spent"] < r[0])]
        post = [c["success"] for c in run["checkpoints"] if r and c["spent"] > r[0]]
        detail = f"at most {pct(max(pre))} before the restart" + (f", {pspan(post)} after it" if post else "")
        return f"{flagged} / not by {end} ({detail})"
    if r and run["fault_at"] + back < r[0]:
        post = [c["success"] for c in run["checkpoints"] if c["spent"] > r[0]]
        return f"{flagged} / +{back}, before the restart; {pspan(post)} after it, to {end}"
    return f"{flagged} / +{back}"


def adaptation_table(
    p: Page, runs: dict[str, dict[str, Any]], fine: dict[str, dict[str, Any]] | None
) -> None:
    first = next(iter(runs.values()))
    before = before_fault(first)["spent"]
    end = first["checkpoints"][-1]["spent"]
    body = []
    for fault in ("none", *FAULT_ORDER):
        run = runs[fault]
        r = restarts(run)
        if not r:
            discarded = "never"
        else:
            discarded = ", ".join(
                f"{s} (+{s - run['fault_at']})" if i == 0 and fault != "none" else str(s)
                for i, s in enumerate(r)
            )
            if fault == "none":
                discarded += " (a false alarm)"
        if fault == "none":
            back = "-"
        elif run["recovered_after"] is None:
            back = f"not by {end}"
        else:
            back = f"{run['fault_at'] + run['recovered_after']} (+{run['recovered_after']}"
            if fine and fault in fine and fine[fault]["recovered_after"] != run["recovered_after"]:
                back += f"; +{fine[fault]['recovered_after']} measured every 100"
            back += ")"
        name = "none" if fault == "none" else f"`{fault}`: {FAULTS[fault]}"
        body.append(
            [
                name,
                pct(before_fault(run)["success"]),
                pct(run["success_after"]),
                discarded,
                back,
                pct(run["final_success"]),
            ]
        )
    p.table(
        [
            "fault (at 2000)",
            f"before ({before})",
            "at the fault",
            "data discarded",
            "first back at 95%",
            f"at {end}",
        ],
        "lrrrrr",
        body,
    )


def fault_ceiling(p: Page) -> None:
    rows, directed = p.data("fault_ceiling.json"), p.data("sweep_directed.json")
    runs = by_fault(p.data("adaptation_directed.json"))
    p.heading(3, "What re-learning can give back: the fault from the first movement")
    p.para(
        "After a restart the loop learns again from nothing on the changed robot. How well that can go is the "
        "same run with the fault present from the start (`reflexc learn`'s defaults; 40 fresh problems, with "
        "the fault, at each checkpoint):"
    )
    p.command("fault_ceiling.json")
    seeds = sorted({r["seed"] for r in rows})
    g = grid(directed)
    # The checkpoints: a run that restarted is scored at its first compile past one.
    sizes = sorted({r["transitions"] for r in rows} & {n for n, _ in g})
    shifted = [r for r in rows if r["transitions"] not in sizes]
    body = [["none (the directed sweep above)", *(pcts([g[n, s] for n in sizes]) for s in seeds)]]
    for fault in ("dead_touch", "swap_turns", "slow_motors", "big_obstacles"):
        body.append(
            [f"`{fault}`", *(pcts([solved_share(r) for r in fault_rows(fault, s, p)]) for s in seeds)]
        )
    p.table(
        [f"fault from the start ({', '.join(map(str, sizes))} transitions)", *(f"seed {s}" for s in seeds)],
        "l" + "l" * len(seeds),
        body,
    )
    # A run that restarted (the loop's check took the fault, present from the start, for a change
    # and discarded what it had learned) is scored on the data since, at its first compile past a
    # checkpoint.
    fresh = [r for r in rows if r.get("learned_from", r["transitions"]) < r["transitions"]]
    restarted = fresh + [r for r in shifted if r not in fresh]
    if restarted:
        p.para(
            "A run that restarted (its check discarded the data) is scored at its first compile past the "
            "checkpoint, on the data since the restart: "
            + ", ".join(
                f"`{r['fault']}` seed {r['seed']} at {r['transitions']}"
                + (f" (from {r['learned_from']} transitions)" if "learned_from" in r else "")
                for r in restarted
            )
            + "."
        )
    dead = [solved_share(r) for r in rows if r["fault"] == "dead_touch"]
    best = [max(solved_share(r) for r in fault_rows("dead_touch", s, p)) for s in seeds]
    swap = [solved_share(r) for r in rows if r["fault"] == "swap_turns"]
    worst_seed = min(seeds, key=lambda s: min(g[n, s] for n in sizes))
    kept = [runs[f]["success_after"] for f in ("slow_motors", "big_obstacles")]
    scratch = [
        solved_share(r) for r in rows if r["fault"] in ("slow_motors", "big_obstacles") and r not in fresh
    ]
    healthy = [g[n, worst_seed] for n in sizes]
    reached = sum(1 for b in best if b >= 0.95)
    healthy_runs = (
        f"The healthy robot's own runs vary as much (seed {worst_seed}: {pcts(healthy)})."
        if max(healthy) - min(healthy) >= 0.05
        else f"The healthy robot's own runs vary less (seed {worst_seed}, the one with the lowest run: {pcts(healthy)})."
    )
    p.bullets(
        [
            f"**With a dead front-left touch sensor the rover learns to {pspan(dead)}, at best {pspan(best)} a "
            f"seed**: {reached} of {len(seeds)} seeds reach 95% at some size from scratch.",
            f"**Re-learning from scratch is itself uneven**: {pspan(swap)} with swapped turns, a fault that only "
            f"renames two actions. {healthy_runs} The slower motors and the larger obstacles, learned from "
            f"scratch ({pspan(scratch)}"
            + (", runs scored after a restart aside" if fresh else "")
            + f"), do worse than the healthy knowledge kept ({pspan(kept)} right after the "
            "fault above): discarding data is right only when the knowledge no longer works, as the loop's check "
            "decides"
            + (
                "; and the check itself discards good data: a run learned on the faulty robot from the start "
                "has nothing healthy to tell the fault from."
                if fresh
                else "."
            ),
        ]
    )


def loop_adaptation(p: Page) -> None:
    runs = by_fault(p.data("adaptation.json"))
    p.heading(3, "The same with the paper's loop")
    p.para("`--strategy loop --random-first 1000 --round-size 500`, measured after every re-learning:")
    p.command("adaptation.json")
    p.para("![success against transitions with each fault, the paper's loop](img/adaptation.svg)")
    adaptation_table(p, runs, None)
    swap = runs["swap_turns"]
    # Data discarded where nothing is wrong (the healthy run) or nothing needs re-learning.
    needless = [
        (label, at, [c for c in runs[fault]["checkpoints"] if c["spent"] <= at][-1])
        for fault, label in (("none", "the healthy run"), ("slow_motors", "the half-speed run"))
        for at in restarts(runs[fault])
    ]
    text = (
        f"The loop flags swapped turns after {swap['detected_after']} transitions, but re-learning from scratch "
        "takes 1000 random movements and the first knowledge-oriented round, so it is back above 95% after "
        f"{swap['recovered_after']}."
    )
    if needless:
        text += (
            " It also discards data where nothing is wrong or nothing needs re-learning: "
            + ", ".join(
                f"{label} at {at} (its success was {pct(then['success'])} then)"
                for label, at, then in needless
            )
            + ". The window of 50 checked movements against a threshold of 30% is noisy "
            "([decisions.md](decisions.md#discarding-the-data-when-the-robot-changed))."
        )
    else:
        text += " No other run discarded its data."
    p.para(text)


def fault_detection(p: Page) -> None:
    rnd = p.data("fault_detection_random.json")
    det = p.data("fault_detection_directed.json")
    mid = p.data("fault_detection_midway.json")
    runs = by_fault(p.data("adaptation_directed.json"))
    p.heading(2, "Does the emitted controller flag a fault on its own?")
    p.para(
        "The emitted `Controller` checks every movement against the learned outcome table "
        "([the controller reference](reference/controller.md#controller-knowledge-checking-and-trace)). First, "
        "knowledge from random movements (`reflexc compile`), emitted as `controller.py`; the module's own "
        "`Controller.act` drives the rover on training problems, healthy and with each fault (the module's own "
        "counts, the last movement of each problem included):"
    )
    p.command("fault_detection_random.json")
    body = []
    for r in rnd["rows"]:
        after = r["needs_relearning_after"]
        body.append(
            [
                r["fault"],
                r["movements"],
                r["checked"],
                r["contradicted"],
                pct(r["contradicted"] / r["checked"]),
                "never" if after is None else f"{after} movements",
                pct(r["episode_share_10"]),
            ]
        )
    p.table(
        [
            "fault",
            "movements",
            "checked",
            "contradicted",
            "share",
            "`needs_relearning` after",
            "per problem, 10 in a row",
        ],
        "lrrrrrr",
        body,
    )
    by = {r["fault"]: r for r in rnd["rows"]}
    flagged = [r for r in rnd["rows"] if r["needs_relearning_after"] is not None]
    healthy = by["none"]
    p.para(
        "The Controller flags "
        + ", ".join(
            f"{FAULT_SHORT[r['fault']]} after {r['needs_relearning_after']} movements" for r in flagged
        )
        + (
            " and raises no false alarm on the healthy robot"
            if healthy["needs_relearning_after"] is None
            else ""
        )
        + f". It does not flag the other {words(len(rnd['rows']) - 1 - len(flagged))}: their movements end at "
        "values the healthy robot also reached, in about the same shares. (The last column: each problem's own "
        "share, the largest mean over 10 problems in a row.)"
    )
    floor, ratio = det["relearn_floor"], det["relearn_ratio"]
    p.para(
        "A module from `reflexc learn` (the directed strategy) contradicts far fewer movements on the healthy "
        "robot, and the faults then stay under the spec's 30% too, so it has a second, per-episode test: after "
        "learning, the final controller drives the rover alone on 20 more training problems, and "
        f"{num(ratio)} times the mean share per problem it contradicted there, at least {pct(floor)}, becomes "
        "`RELEARN_FRACTION` ([the learning guide](guides/learning.md#step-5-and-the-loop-reflexcrunslearnpy), "
        "[decisions.md](decisions.md#a-per-episode-test-in-the-emitted-controller)). After how many movements "
        '`needs_relearning` first held (40 problems; "-": never):'
    )
    p.command("fault_detection_directed.json")
    names = ["healthy", "big_obstacles", "dead_touch", "slow_motors", "swap_turns"]
    p.table(
        ["transitions", "seed", "`RELEARN_FRACTION`", *names],
        "r" * (3 + len(names)),
        [
            [
                r["transitions"],
                r["seed"],
                num(r["relearn_fraction"], 3),
                *("-" if r["flagged_after"][f] is None else r["flagged_after"][f] for f in names),
            ]
            for r in det["rows"]
        ],
    )
    rows = det["rows"]
    n = len(rows)
    got = {f: [r["flagged_after"][f] for r in rows if r["flagged_after"][f] is not None] for f in names}
    early = [v for v in got["swap_turns"] if v < 100]
    late = [v for v in got["swap_turns"] if v >= 100]
    misses = []
    for r in rows:
        for f in ("dead_touch", "swap_turns"):
            if r["flagged_after"][f] is not None:
                continue
            where = f"seed {r['seed']} at {r['transitions']} ({FAULT_SHORT[f]})"
            share = r.get("missed_episode_share", {}).get(f)
            rf = r["relearn_fraction"]
            if share is not None and rf <= floor:
                misses.append(f"{where}: {pct(share)} per problem, under the {pct(floor)} floor")
            elif share is not None:
                misses.append(
                    f"{where}: its calibration measured {pct(rf / ratio)} per problem, so its threshold "
                    f"{pct(rf)} is above the fault's {pct(share)}"
                )
            else:
                misses.append(
                    f"{where}: threshold {pct(rf)} (its calibration measured {pct(rf / ratio)} per problem)"
                )
    big = got["big_obstacles"]
    p.bullets(
        [
            f"**No false alarm on the healthy rover in {n} runs.**"
            if not got["healthy"]
            else f"{len(got['healthy'])} false alarms on the healthy rover in {n} runs.",
            f"**The dead touch sensor is flagged in {len(got['dead_touch'])} of {n}** (after "
            f"{span(got['dead_touch'])} movements), **swapped turns in {len(got['swap_turns'])} of {n}** (after "
            f"{span(early)} movements on the {words(len(early))} runs where the first test, over all checks, fires; "
            f"else after {span(late)}, the five problems the second test waits for). The misses: "
            + "; ".join(misses)
            + ".",
            f"Slower motors are never flagged, larger obstacles {times(len(big)) if big else 'never'}: there "
            "the knowledge still solves "
            f"{pspan(runs[f]['success_after'] for f in ('slow_motors', 'big_obstacles'))} (the adaptation runs above), "
            "and the directed loop does not flag them either.",
            f"Knowledge from `reflexc compile` (random movements) keeps the first test only: its healthy robot "
            f"contradicts {pspan([healthy['contradicted'] / healthy['checked'], healthy['episode_share_10']])}, "
            f"and it flags swapped turns after {by['swap_turns']['needs_relearning_after']} movements.",
        ]
    )
    p.para(
        f"With the fault applied after {mid['healthy_first']} healthy problems instead ({mid['transitions']} "
        "transitions; `--healthy-first`), `needs_relearning` first held this many movements after the fault "
        '("-": never):'
    )
    p.command("fault_detection_midway.json")
    mnames = ["dead_touch", "swap_turns", "big_obstacles", "slow_motors"]
    p.table(
        ["seed", *mnames],
        "r" * (1 + len(mnames)),
        [
            [
                r["seed"],
                *(
                    "-" if r["flagged_after_fault"][f] is None else r["flagged_after_fault"][f]
                    for f in mnames
                ),
            ]
            for r in mid["rows"]
        ],
    )
    before = sum(r["alarm_before_fault"] for r in mid["rows"])
    p.para(
        ("No alarm before the fault. " if not before else f"{before} alarms before the fault. ")
        + "The window of ten episodes has to fill with faulty ones first."
    )


def _demo_scripted(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The scripted rover's row of `make demo`'s evaluation: the same 40 problems."""
    return next(r for r in rows if r["controller"].startswith("scripted"))


def demo(p: Page) -> None:
    rows = p.data("demo.json")["rows"]
    oracle = _demo_scripted(rows)["mean_movements"]
    p.heading(2, "Reproduce one run")
    p.para("`make demo` runs:")
    p.command("demo.json")
    p.para(
        "It learns (400 random movements, then directed rounds of 100), compiles and evaluates on 40 "
        "problems beside a uniformly random controller and the scripted rover that reads the true state; "
        "the last row is the same command with the paper's loop (`--strategy loop "
        "--random-first 1000 --round-size 500`):"
    )
    p.table(
        ["strategy", "controller", "solved", "mean commands", "mean movements"],
        "llrrr",
        [
            [
                r["strategy"],
                r["controller"],
                f"{pct(solved_share(r))} ({r['solved']}/{r['problems']})",
                dec(r["mean_commands"]),
                dec(r["mean_movements"]),
            ]
            for r in rows
        ],
    )
    learned = rows[0]
    row = next(r for r in p.data("sweep_directed.json") if r["transitions"] == 3000 and r["seed"] == 1)
    same = (
        row["success"] == solved_share(learned)
        and dec(row["movements"]) == dec(learned["mean_movements"])
        and dec(row["commands"]) == dec(learned["mean_commands"])
    )
    p.para(
        f"The learned controller's {dec(learned['mean_movements'])} movements per solved problem are "
        f"{dec(learned['mean_movements'] / oracle, 2)} times the scripted rover's {dec(oracle)} on the same "
        "problems"
        + (", and its figures are the seed 1, 3000-transition row of the directed sweep." if same else ".")
    )


def pictures(p: Page) -> None:
    p.heading(2, "Episode pictures (the paper's Figs. 15 and 16)")
    p.add(
        "```sh",
        f"{PY} bench/episode_pictures.py --sizes 1000 3000 --seed 3 --problem 0 -o docs/img/fig16.svg",
        "```",
        "",
    )
    p.para("![the same problem with little and with much data](img/fig16.svg)")
    p.para(
        "The same fresh problem under the controller compiled from the first 1000 random transitions of seed 3 "
        "(left: it plans a path toward the ball, then moves back and forth near its start until the commands run "
        "out) and from 3000 (right: plan, turn, drive to the ball, then to the goal). A run of the `make demo` "
        "controller is in the [README](../README.md); [the pictures guide](guides/pictures.md) says how to draw "
        "any episode."
    )


def speed(p: Page) -> None:
    comp, coll, lat = (
        p.data("compile_speed.json"),
        p.data("collect_speed.json"),
        p.data("decide_latency.json"),
    )
    p.heading(2, "Speed")
    p.para(
        "Timed by the benchmark scripts under `bench/`, never by tests, on the 2-core development VM, which is "
        "often shared with other jobs: repeat a run before trusting a small difference "
        "([the evaluation guide](guides/evaluation.md#speed-benchmarks) says what each script times)."
    )
    p.heading(3, "Compile time")
    p.command("compile_speed.json")
    p.table(
        ["transitions", "seconds", "transitions per second", "growth exponent"],
        "rrrr",
        [
            [
                r["transitions"],
                f"{r['seconds']:.2f}",
                r["per_second"],
                "" if r["growth_exponent"] is None else f"{r['growth_exponent']:.2f}",
            ]
            for r in comp["rows"]
        ],
    )
    last = comp["rows"][-1]
    exps = [r["growth_exponent"] for r in comp["rows"] if r["growth_exponent"] is not None]
    p.para(
        f"Generalization, chaining, the per-layer trees and the outcome table from {last['transitions']:,} "
        f"transitions take {dec(last['seconds'])} s (target: under {num(comp['target_seconds'])} s), growing "
        f"slightly faster than linearly (an exponent of {span(exps, lambda x: f'{x:.2f}')} between sizes; "
        "n log n would show about 1.1). Measured while a simulator sweep ran on the other core."
    )
    p.heading(3, "Collection")
    p.command("collect_speed.json")
    target = coll["target_per_core"]
    p.para(f"{coll['cores']} cores; 1-minute load average before the runs: {coll['load_average_before']}.")
    p.table(
        [
            "jobs",
            "transitions",
            "wall s",
            "transitions/s",
            "per core/s",
            "CPU s",
            "per CPU-s",
            f"target ({target:,} per CPU-s)",
        ],
        "rrrrrrrl",
        [
            [
                r["jobs"],
                r["transitions"],
                f"{r['wall_seconds']:.2f}",
                r["per_second"],
                r["per_core"],
                f"{r['cpu_seconds']:.2f}",
                r["per_cpu_second"],
                "met" if r["per_cpu_second"] >= target else "missed",
            ]
            for r in coll["rows"]
        ],
    )
    one, two = coll["rows"][0], coll["rows"][1]
    ws = coll["worker_start"]
    p.bullets(
        [
            f"One job: {one['per_second']:,} transitions/s on one core, "
            f"{round(100 * (one['per_second'] / target - 1))}% above the target.",
            f"Two jobs: {two['per_second']:,} transitions/s, {dec(two['per_second'] / one['per_second'], 2)} times "
            f"one job, {two['per_cpu_second']:,} per CPU second. Starting {ws['workers']} spawned workers (each its "
            f"own interpreter importing reflexc, pymunk, numpy and networkx) costs {ws['wall_seconds']:.2f} s of "
            f"wall time and {ws['cpu_seconds']:.2f} CPU s before collection starts; merging and pickling the "
            "transitions back costs the rest. So `--jobs` pays off only with idle cores, and only for more than a few "
            "thousand transitions.",
            f"A bare pymunk step takes {dec(coll['pymunk_step_us'])} µs, a whole simulator tick (physics and the "
            f"per-tick sensor reads) {dec(coll['tick_us'])} µs over {coll['ticks']:,} ticks; a transition is "
            f"{dec(coll['ticks_per_transition'])} "
            "ticks on average (low-level moves run until a quantized state changes; high-level actions take none). "
            "Where the rest of the time goes: [decisions.md](decisions.md#collection-where-the-time-goes).",
        ]
    )
    p.heading(3, "The emitted controller")
    p.command("decide_latency.json")
    p.para(
        f"Spec {lat['spec']}, {lat['transitions']} transitions, seed {lat['seed']}: {lat['layers']} layers; "
        f"Python {lat['python']} on {lat['machine']}, {lat['readings']} fixed readings; `controller.py`: "
        f"{lat['controller_bytes']:,} bytes."
    )
    p.table(
        ["implementation", "µs per call", "× floor", "note"],
        "lrrl",
        [
            [
                ("  " if r["breakdown"] else "") + r["implementation"],
                f"{r['us_per_call']:.2f}",
                f"{r['x_floor']:.2f}",
                r["note"],
            ]
            for r in lat["rows"]
        ],
    )
    p.table(
        ["target", "measured", "met?"],
        "lrl",
        [
            [
                t["target"],
                f"{t['measured']:.2f} {t['unit']}" if t["unit"] != "x" else f"{t['measured']:.2f}x",
                "yes" if t["measured"] < t["limit"] else "no",
            ]
            for t in lat["targets"]
        ],
    )
    us = {r["implementation"]: r["us_per_call"] for r in lat["rows"]}
    decide = us["emitted decide()"]
    p.para(
        "The alternatives are one to four orders of magnitude slower than the emitted `decide()`: a "
        f"behaviour-tree library ticks the same layers {round(us['(c) py_trees Selector tick'] / decide)} times "
        f"slower, scikit-learn's per-sample `predict` {round(us['(b) sklearn DecisionTreeClassifier.predict'] / decide)} "
        f"times (its per-call overhead, not the tree, dominates), and planning every cycle "
        f"{round(us['(d) backward_chain every cycle'] / decide)} times (without the records) to "
        f"{round(us['(d) backward_chain every cycle, with records'] / decide):,} times (with them); that last is "
        "the point of compiling the plan into a network, as the paper argues. How the emitted code got this "
        "fast: [decisions.md](decisions.md#the-emitted-controllers-fast-path)."
    )


SECTIONS = (
    intro,
    targets,
    robots,
    random_sweep,
    loop_sweep,
    directed_sweep,
    dropping,
    learning_curve,
    ceiling,
    adaptation,
    fault_ceiling,
    loop_adaptation,
    fault_detection,
    demo,
    pictures,
    speed,
)


def build() -> tuple[str, list[str]]:
    """The page's text, and the data files it was built from."""
    page = Page()
    for section in SECTIONS:
        section(page)
    return page.text(), page.used


def write_atomic(path: Path, text: str) -> None:
    """Write `text` to `path` whole or not at all: a temp file beside it, then os.replace."""
    handle = tempfile.NamedTemporaryFile(
        "w",
        encoding="utf-8",
        newline="\n",
        dir=path.parent,
        prefix=f".{path.name}.",
        suffix=".tmp",
        delete=False,
    )
    try:
        with handle:
            handle.write(text)
        os.replace(handle.name, path)
    except BaseException:
        os.unlink(handle.name)
        raise


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "-o", "--output", type=Path, default=PAGE, help="where to write the page (default docs/results.md)"
    )
    args = ap.parse_args(argv)
    text, _ = build()
    write_atomic(args.output, text)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
