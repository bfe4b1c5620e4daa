"""The gripper robot driven directly: random movements, compile, and success on fresh problems.

    PYTHONPATH=. .venv/bin/python bench/robot_gripper.py --transitions 1000 3000 --seeds 1 2 3 \
        --problems 50

For each seed and size: that many random movements (uniform over the spec's actions; a new
problem when one is solved or after the step budget, problem seeds from the training stream),
compiled by reflexc.pipeline.compile_raw, and the network run through CycleGuard on `problems`
fresh problems of the evaluation stream. The random policy and the robot's all-seeing
reference run on the same problems. Printed: whether the chain is complete, the layers, the
chain's problems, and how many problems each solved and how the others ended.
"""

from __future__ import annotations

import argparse
import random
from collections import Counter
from collections.abc import Callable, Mapping, Sequence

from reflexc.logs.jsonl import RawTransition
from reflexc.pipeline import compile_raw
from reflexc.plan.executor import CycleGuard, Executor
from reflexc.plan.network import Knowledge
from reflexc.robots.collect import EVAL_STREAM, TRAIN_STREAM, problem_seed
from reflexc.robots.gripper import Gripper
from reflexc.spec import load_spec
from reflexc.spec.model import Spec

SPEC = "specs/gripper.rfx"
Policy = Callable[[Mapping[str, float]], "str | None"]


def make_robot(spec: Spec, fault: str | None = None) -> Gripper:
    settings = dict(spec.simulator.settings) if spec.simulator is not None else {}
    robot = Gripper(spec, settings)
    robot.set_fault(fault)
    return robot


def random_transitions(spec: Spec, robot: Gripper, count: int, seed: int) -> list[RawTransition]:
    """The paper's Step 1 on the gripper: uniform random actions, `count` movements."""
    rng = random.Random(f"gripper:actions:{seed}")
    actions = spec.action_names
    out: list[RawTransition] = []
    episode, step = -1, robot.step_budget
    while len(out) < count:
        if step >= robot.step_budget or robot.solved:
            episode += 1
            step = 0
            robot.reset(robot.new_problem(problem_seed(TRAIN_STREAM, seed, episode)))
        m = robot.execute(rng.choice(actions))
        out.append(RawTransition(episode, step, m.before, m.action, m.after, m.ticks, m.solved))
        step += 1
    return out


def run_problems(
    robot: Gripper, make_policy: Callable[[], Policy], seeds: Sequence[int]
) -> tuple[int, Counter[str]]:
    """Problems solved of `seeds`, and how each ended (solved, budget, no action), plus how
    many problems saw the block held at some time (the first half of the task done)."""
    endings: Counter[str] = Counter()
    for s in seeds:
        readings = robot.reset(robot.new_problem(s))
        policy = make_policy()
        ending = "budget"
        held = False
        for _ in range(robot.step_budget):
            if robot.solved:
                break
            action = policy(readings)
            if action is None:
                ending = "no action"
                break
            readings = robot.execute(action).after
            held = held or readings["holding"] == 1
        endings["solved" if robot.solved else ending] += 1
        endings["held the block"] += held
    return endings["solved"], endings


def learned_policy(knowledge: Knowledge) -> Callable[[], Policy]:
    return lambda: CycleGuard(Executor(knowledge.network))


def random_policy(spec: Spec, seed: int) -> Callable[[], Policy]:
    rng = random.Random(f"gripper:random-policy:{seed}")
    return lambda: lambda readings: rng.choice(spec.action_names)


def describe(knowledge: Knowledge) -> list[str]:
    chain = knowledge.chain
    lines = [f"  chain complete: {chain.complete}"]
    for lit, parent in chain.missing:
        lines.append(f"  missing: {lit} (needed by {parent or 'the goal'})")
    for layer in knowledge.network.layers:
        how = layer.action or ("tree" if layer.tree is not None else "none")
        lines.append(f"  layer {layer.name}: IF {layer.condition} -> {layer.subgoal} ({how})")
    lines.extend(f"  problem: {p}" for p in chain.problems)
    return lines


def trace(robot: Gripper, knowledge: Knowledge, seed: int, moves: int) -> list[str]:
    """The learned network on one problem: each movement with the layer that chose it."""
    executor = Executor(knowledge.network)
    guard = CycleGuard(executor)
    readings = robot.reset(robot.new_problem(seed))
    lines = []
    for _ in range(moves):
        decision = executor.decide_state(executor.quantize(readings))
        action = guard(readings)
        if action is None:
            break
        state = dict(zip(robot.spec.sensor_names, executor.quantize(readings)))
        lines.append(f"    {state} -> {action} ({decision.layer})")
        readings = robot.execute(action).after
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spec", default=SPEC)
    p.add_argument("--transitions", type=int, nargs="+", default=[1000, 3000])
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    p.add_argument("--problems", type=int, default=50)
    p.add_argument("--fault", default=None, help="train and evaluate with this fault")
    p.add_argument("--trace", type=int, default=0, help="print this many movements of the first problem")
    p.add_argument("--quiet", action="store_true", help="no layers, only the figures")
    args = p.parse_args(argv)
    spec = load_spec(args.spec)
    robot = make_robot(spec, args.fault)
    for seed in args.seeds:
        seeds = [problem_seed(EVAL_STREAM, seed, i) for i in range(args.problems)]
        n, _ = run_problems(robot, robot.reference, seeds)
        print(f"seed {seed}: reference {n}/{len(seeds)}")
        n, ends = run_problems(robot, random_policy(spec, seed), seeds)
        print(f"seed {seed}: random    {n}/{len(seeds)}  {dict(ends)}")
        raw = random_transitions(spec, robot, max(args.transitions), seed)
        for size in args.transitions:
            data = raw[:size]
            goals = sum(t.solved for t in data)
            knowledge = compile_raw(spec, data)
            n, ends = run_problems(robot, learned_policy(knowledge), seeds)
            print(
                f"seed {seed}: learned from {size} ({goals} reached the goal): {n}/{len(seeds)}  {dict(ends)}"
            )
            if not args.quiet:
                print("\n".join(describe(knowledge)))
            if args.trace:
                print("\n".join(trace(robot, knowledge, seeds[0], args.trace)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
