"""How true `verify`'s model check is: the cycles it reports against what the robot really does.

    PYTHONPATH=. .venv/bin/python bench/verify_vs_runs.py specs/rover.rfx --transitions 3000 \\
        --seeds 1 3 --problems 200

Per seed: `--transitions` random movements (`reflexc collect`'s stream), compiled and verified
as `reflexc compile` does; then the emitted controller.py drives the robot through
`Controller.act` (the network and its cycle escape) on `--problems` fresh problems of the
evaluation stream (`reflexc evaluate`'s), and every run's quantized states and actions are
recorded, with whether each action was the network's decision or the cycle escape's.

For every cycle the model check reports ("cycles with no way out"):

- entered: runs that were in one of its states;
- circled: runs that came back to one of its states without leaving them for any other
  state in between (the network really goes round in it), and of those, how many got out
  only by the cycle escape or not at all (ended in it);
- left by the network: runs that entered it and always left it by the network's own action.

A reported cycle is *true* when some run circled it and got out only by the escape or not at
all; *false* when runs entered it and every one left it by the network's own action; *unseen*
when no run entered it. Precision: true / (true + false).

For every failed run (out of commands, stuck, or a limit cycle), its last `--tail` states:
whether verify reported one of them in a cycle, and whether it predicted one of them as not
reaching the goal. Recall: failed runs foreseen / failed runs. And how specific the second is:
the share of solved runs that passed through a state predicted as not reaching the goal.
The cycles of the check over the data's seen outcomes are judged the same way, and the
failed runs that end in one counted. `--set NAME=VALUE` sets a learning parameter (e.g.
`--set planner=chain` on the gripper, whose chain network solves nothing: a check of recall).

Measured (docs/decisions.md, "Verify's rare outcomes"): rover, 3000, seeds 1 and 3, 200
problems: 21 and 23 cycles before, 4 entered by runs and all left by the network's own
action; none after.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from reflexc.ir import State
from reflexc.logs.jsonl import Quantizer
from reflexc.pipeline import compile_records, verify_knowledge
from reflexc.plan.verify import Trap
from reflexc.robots.collect import collect
from reflexc.robots.registry import open_robot
from reflexc.runs.curve import eval_seeds
from reflexc.runs.evaluate import ModulePolicy, emitted_controller, run_episode
from reflexc.spec import load_spec
from reflexc.spec.model import Spec


class Recorder(ModulePolicy):
    """A ModulePolicy that keeps each command's quantized state, action, and whether the cycle
    escape issued it instead of the network's decision."""

    def __init__(self, module: Any, quantize: Any):
        super().__init__(module)
        self.quantize = quantize
        self.steps: list[tuple[State, str, bool]] = []

    def reset(self) -> None:
        super().reset()
        self.steps = []

    def __call__(self, readings: Mapping[str, float]) -> str | None:
        issued = super().__call__(readings)
        if issued is not None:
            decided = self.controller._decided
            self.steps.append((self.quantize(readings), issued, issued != decided))
        return issued


@dataclass
class Run:
    seed: int
    reason: str
    steps: list[tuple[State, str, bool]]


def trap_verdict(trap: Trap, runs: Sequence[Run]) -> dict[str, int]:
    """How the runs that met the trap's states fared in them (see the module)."""
    members = set(trap.members)
    out = Counter(entered=0, circled=0, escaped=0, ended_in=0, left_by_network=0)
    for run in runs:
        steps = run.steps
        if not any(s in members for s, _, _ in steps):
            continue
        out["entered"] += 1
        circled = stuck = False
        i = 0
        while i < len(steps):
            if steps[i][0] not in members:
                i += 1
                continue
            j = i
            while j + 1 < len(steps) and steps[j + 1][0] in members:
                j += 1
            segment = [s for s, _, _ in steps[i : j + 1]]
            again = len(set(segment)) < len(segment)
            circled |= again
            if j + 1 == len(steps):  # the run ended in the trap's states
                stuck |= run.reason != "solved"
            elif steps[j][2] and again:  # left it by the cycle escape, having gone round
                stuck = True
            i = j + 1
        out["circled"] += circled
        if circled and stuck:
            out["escaped" if run.reason == "solved" or steps[-1][0] not in members else "ended_in"] += 1
        elif not stuck:
            out["left_by_network"] += 1
    return dict(out)


def _verdict(v: Mapping[str, int]) -> str:
    if not v["entered"]:
        return "unseen"
    if v["escaped"] + v["ended_in"]:
        return "true"
    return "false" if v["left_by_network"] == v["entered"] else "mixed"


def measure(spec: Spec, transitions: int, seed: int, problems: int, tail: int) -> dict[str, Any]:
    raw = list(collect(spec, transitions, seed))
    quantize = Quantizer(spec.sensors_ir()).transition
    records = [quantize(t) for t in raw]
    knowledge = compile_records(spec, records)
    model = None if knowledge.policy is None else knowledge.policy.model
    verification = verify_knowledge(spec, knowledge, records, model)
    checked = verification.model
    assert checked is not None, "the state space is too large for the model check"
    sim = open_robot(spec)
    runs: list[Run] = []
    with emitted_controller(knowledge.network) as module:
        from reflexc.plan.executor import Executor

        recorder = Recorder(module, Executor(knowledge.network).quantize)
        for s in eval_seeds(seed, problems):
            episode = run_episode(spec, sim, recorder, s)
            runs.append(Run(s, episode.reason, list(recorder.steps)))
    traps = []
    verdicts = Counter(true=0, false=0, unseen=0)
    for trap in checked.traps:
        v = trap_verdict(trap, runs)
        verdict = _verdict(v)
        verdicts[verdict] += 1
        traps.append({"cycle": trap.text(), "verdict": verdict, **v})
    data_verdicts: Counter[str] = Counter()
    data_traps = []
    for trap in verification.traps:  # the check over the outcomes seen in the data
        v = trap_verdict(trap, runs)
        data_verdicts[_verdict(v)] += 1
        data_traps.append({"cycle": trap.text(), "verdict": _verdict(v), **v})
    in_data_trap = set().union(*(set(t.members) for t in verification.traps))
    in_trap = set().union(*(set(t.members) for t in checked.traps)) if checked.traps else set()
    failed = [r for r in runs if r.reason != "solved"]
    foresaw_cycle = sum(any(s in in_trap for s, _, _ in r.steps[-tail:]) for r in failed)
    foresaw_data = sum(any(s in in_data_trap for s, _, _ in r.steps[-tail:]) for r in failed)
    foresaw_unreached = sum(any(s in checked.unreached for s, _, _ in r.steps[-tail:]) for r in failed)
    # How specific "does not reach the goal" is: solved runs that passed through such a state.
    solved = [r for r in runs if r.reason == "solved"]
    alarms = sum(any(s in checked.unreached for s, _, _ in r.steps) for r in solved)
    escapes = sum(sum(e for _, _, e in r.steps) > 0 for r in runs)
    judged = verdicts["true"] + verdicts["false"]
    return {
        "seed": seed,
        "transitions": transitions,
        "problems": problems,
        "solved": sum(r.reason == "solved" for r in runs),
        "failed": dict(Counter(r.reason for r in failed)),
        "runs_with_escape": escapes,
        "model_cycles": len(checked.traps),
        "verdicts": dict(verdicts),
        "escaped_cycles": sum(bool(t.escape) for t in checked.traps),
        "data_cycles": len(verification.traps),
        "data_verdicts": dict(data_verdicts),
        "precision": verdicts["true"] / judged if judged else None,
        "failed_runs": len(failed),
        "recall_cycle": foresaw_cycle / len(failed) if failed else None,
        "recall_data_cycle": foresaw_data / len(failed) if failed else None,
        "recall_unreached": foresaw_unreached / len(failed) if failed else None,
        "solved_through_unreached": alarms / len(solved) if solved else None,
        "entered": checked.entered,
        "entered_reach": checked.entered_reach,
        "traps": traps,
        "data_traps": data_traps,
        "failures": [
            {"seed": r.seed, "reason": r.reason, "tail": [[list(s), a, e] for s, a, e in r.steps[-8:]]}
            for r in failed
        ],
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("spec")
    parser.add_argument("--transitions", type=int, nargs="+", default=[3000])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1])
    parser.add_argument("--problems", type=int, default=200)
    parser.add_argument("--tail", type=int, default=30, help="the last states of a failed run looked at")
    parser.add_argument("--json", help="write every figure, cycle and failure here")
    parser.add_argument("--verbose", action="store_true", help="print every cycle's verdict")
    parser.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE", help="learning parameters")
    args = parser.parse_args(argv)
    spec = load_spec(args.spec)
    if args.set:
        values = {**spec.parameters.values, **dict(item.split("=", 1) for item in args.set)}
        spec = dataclasses.replace(spec, parameters=dataclasses.replace(spec.parameters, values=values))
    rows = []
    for n in args.transitions:
        for seed in args.seeds:
            row = measure(spec, n, seed, args.problems, args.tail)
            rows.append(row)
            p = "-" if row["precision"] is None else f"{row['precision']:.0%}"
            rc = "-" if row["recall_cycle"] is None else f"{row['recall_cycle']:.0%}"
            fa = "-" if row["solved_through_unreached"] is None else f"{row['solved_through_unreached']:.0%}"
            rd = "-" if row["recall_data_cycle"] is None else f"{row['recall_data_cycle']:.0%}"
            ru = "-" if row["recall_unreached"] is None else f"{row['recall_unreached']:.0%}"
            print(
                f"{spec.name} n={n} seed={seed}: solved {row['solved']}/{row['problems']} "
                f"(failed {row['failed']}; {row['runs_with_escape']} runs used the escape); "
                f"{row['model_cycles']} model cycles {row['verdicts']} ({row['escaped_cycles']} left by the "
                f"escape under the model), precision {p}; data-check cycles {row['data_verdicts']} "
                f"(failures in one: {rd}); "
                f"recall of {row['failed_runs']} failures: in a cycle {rc}, predicted unreached {ru}; "
                f"solved runs through a state predicted unreached: {fa}",
                flush=True,
            )
            if args.verbose:
                for t in row["traps"] + [
                    {**t, "verdict": "data: " + t["verdict"]} for t in row["data_traps"]
                ]:
                    print(
                        f"  [{t['verdict']}] entered {t['entered']} circled {t['circled']} "
                        f"escaped {t['escaped']} ended_in {t['ended_in']} left {t['left_by_network']}: "
                        f"{t['cycle']}"
                    )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=1, default=str)
    return 0


if __name__ == "__main__":
    sys.exit(main())
