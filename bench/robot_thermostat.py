"""How well the thermostat's controller learns from random movements, driven through the robot
interface directly: compiled-from-random at several data sizes against the random policy and
the scripted reference, on the same fresh problems.

    .venv/bin/python bench/robot_thermostat.py --transitions 1000 3000 --seeds 1 2 3 --problems 50
    .venv/bin/python bench/robot_thermostat.py --spec examples/thermostat/three-bands.rfx

Training movements are uniform over the spec's actions; a new problem starts when one is
solved or after the robot's step budget (problem i of training seed S is
`problem_seed(TRAIN_STREAM, S, i)`). Evaluation problem i is `problem_seed(EVAL_STREAM, S, i)`,
and each policy gets the step budget in movements. Each score is broken down by how the
problems started (the room's band, the window). `--show` prints each network's layers.
"""

from __future__ import annotations

import argparse
import random
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from reflexc.pipeline import compile_raw
from reflexc.plan.executor import CycleGuard, Executor
from reflexc.plan.network import Knowledge
from reflexc.robots.collect import EVAL_STREAM, collect, problem_seed
from reflexc.robots.thermostat import THERMOMETER, Thermostat
from reflexc.spec import load_spec
from reflexc.spec.model import Spec

Decide = Callable[[Mapping[str, float]], "str | None"]


def build(spec: Spec, fault: str | None = None) -> Thermostat:
    settings = dict(spec.simulator.settings) if spec.simulator is not None else {}
    robot = Thermostat(spec, settings)
    robot.set_fault(fault)
    return robot


@dataclass
class Score:
    solved: int = 0
    problems: int = 0
    movements: int = 0  # over solved problems
    minutes: int = 0  # over solved problems
    stuck: int = 0  # the policy gave no action before the goal held
    # start (the room's band, the window) -> [solved, problems]
    starts: dict[str, list[int]] = field(default_factory=dict)

    def __str__(self) -> str:
        rate = self.solved / self.problems if self.problems else 0.0
        per = (
            f"{self.movements / self.solved:.1f} moves, {self.minutes / self.solved:.0f} min"
            if self.solved
            else "-"
        )
        extra = f", {self.stuck} stuck" if self.stuck else ""
        starts = " ".join(f"{k} {v[0]}/{v[1]}" for k, v in sorted(self.starts.items()))
        return f"{self.solved}/{self.problems} ({rate:.0%}; {per} per solved{extra}) [{starts}]"


def evaluate(
    spec: Spec, make: Callable[[Thermostat], Decide], seed: int, problems: int, fault: str | None = None
) -> Score:
    """Each problem driven by a fresh policy until the goal holds or the step budget is spent."""
    score = Score()
    robot = build(spec, fault)
    # The band's edges, from whichever of the thermometer's sensors the spec reads.
    edges = sorted(
        t for s in spec.sensors if s.name in THERMOMETER and s.quantization for t in s.quantization.thresholds
    )
    for i in range(problems):
        readings: Mapping[str, float] = robot.reset(robot.new_problem(problem_seed(EVAL_STREAM, seed, i)))
        t = next(readings[name] for name in THERMOMETER if name in readings)
        band = "cold" if t < edges[0] else "hot" if t >= edges[-1] else "comfy"
        start = score.starts.setdefault(f"{band}/{'open' if readings['window_closed'] else 'shut'}", [0, 0])
        start[1] += 1
        decide = make(robot)
        score.problems += 1
        moves = minutes = 0
        while not robot.solved and moves < robot.step_budget:
            action = decide(readings)
            if not action:
                score.stuck += 1
                break
            m = robot.execute(action)
            readings = m.after
            moves += 1
            minutes += m.ticks
        if robot.solved:
            start[0] += 1
            score.solved += 1
            score.movements += moves
            score.minutes += minutes
    return score


def random_policy(seed: int, actions: tuple[str, ...]) -> Callable[[Thermostat], Decide]:
    rng = random.Random(f"thermostat:random-policy:{seed}")
    return lambda robot: lambda readings: rng.choice(actions)


def learned_policy(knowledge: Knowledge) -> Callable[[Thermostat], Decide]:
    return lambda robot: CycleGuard(Executor(knowledge.network))


def reference_policy(robot: Thermostat) -> Decide:
    return robot.reference()


def describe(knowledge: Knowledge) -> str:
    lines = [f"    chain complete: {knowledge.chain.complete}; missing {knowledge.chain.missing}"]
    for layer in knowledge.network.layers:
        how = layer.action if layer.action is not None else "tree" if layer.tree is not None else "-"
        lines.append(f"    layer {layer.name}: if {layer.condition} achieve {layer.subgoal} by {how}")
    lines.extend(f"    note: {p}" for p in knowledge.chain.problems)
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--spec", default="specs/thermostat.rfx")
    parser.add_argument("--transitions", type=int, nargs="+", default=[1000, 3000])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--problems", type=int, default=50)
    parser.add_argument(
        "--fault", default=None, help="one of the robot's FAULTS, for training and evaluation"
    )
    parser.add_argument("--show", action="store_true", help="print each learned network's layers")
    args = parser.parse_args()
    spec = load_spec(args.spec)
    print(f"spec {args.spec} sha256 {spec.source_sha256[:12]}; fault {args.fault}")
    for seed in args.seeds:
        print(f"seed {seed}")
        ref = evaluate(spec, reference_policy, seed, args.problems, args.fault)
        rnd = evaluate(spec, random_policy(seed, spec.action_names), seed, args.problems, args.fault)
        print(f"  reference: {ref}")
        print(f"  random:    {rnd}")
        raw = list(collect(spec, max(args.transitions), seed, fault=args.fault))
        for n in args.transitions:
            start = time.perf_counter()
            knowledge = compile_raw(spec, raw[:n])
            score = evaluate(spec, learned_policy(knowledge), seed, args.problems, args.fault)
            took = time.perf_counter() - start
            print(f"  learned from {n}: {score}; chain complete {knowledge.chain.complete} ({took:.1f} s)")
            if args.show:
                print(describe(knowledge))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
