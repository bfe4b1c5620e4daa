"""The courier from random movements: success of compiled-from-random networks, the random policy
and the scripted reference on fresh problems.

Drives reflexc/robots/courier.py directly (not through `reflexc learn`): uniform random
movements over the spec's actions, a new problem when one is solved or after step_budget
movements, problem seeds from reflexc.robots.collect.problem_seed; compile_raw on them; then the
network, under CycleGuard, on EVAL_STREAM problems.

    PYTHONPATH=. python bench/robot_courier.py --sizes 1000 3000 10000 --seeds 1 2 3 --problems 50
"""

from __future__ import annotations

import argparse
import random
import sys
import time
from collections import Counter
from collections.abc import Callable, Mapping
from pathlib import Path

from reflexc.pipeline import compile_raw
from reflexc.plan.executor import CycleGuard, Executor
from reflexc.plan.network import Knowledge
from reflexc.robots.collect import EVAL_STREAM, collect, problem_seed
from reflexc.robots.courier import Courier
from reflexc.spec import load_spec
from reflexc.spec.model import Spec

SPEC = Path(__file__).resolve().parent.parent / "specs" / "courier.rfx"
MAX_COMMANDS = 400  # as reflexc.runs.evaluate: a problem not solved within this many commands failed

Policy = Callable[[Mapping[str, float]], "str | None"]


def robot_for(spec: Spec) -> Courier:
    return Courier(spec, dict(spec.simulator.settings) if spec.simulator else {})


def run(
    spec: Spec,
    make_policy: Callable[[Courier], Policy],
    problems: int,
    seed: int,
    fault: str | None = None,
    cap: int = MAX_COMMANDS,
) -> tuple[int, list[int], Counter[str]]:
    """Solved count, commands per solved problem, and why the others failed."""
    robot = robot_for(spec)
    robot.set_fault(fault)
    solved, commands, reasons = 0, [], Counter[str]()
    for i in range(problems):
        readings = robot.reset(robot.new_problem(problem_seed(EVAL_STREAM, seed, i)))
        policy = make_policy(robot)
        n, reason = 0, "budget"
        while n < cap:
            action = policy(readings)
            if action is None:
                reason = "no action"
                break
            m = robot.execute(action)
            readings = m.after
            n += 1
            if m.solved:
                reason = "solved"
                break
        reasons[reason] += 1
        if reason == "solved":
            solved += 1
            commands.append(n)
        elif reason == "budget" and robot.delivered is False:
            reasons[f"after stage {robot.key_held + robot.door_open + robot.parcel_held} of 4"] += 1
    return solved, commands, reasons


def network_policy(knowledge: Knowledge) -> Callable[[Courier], Policy]:
    def make(_robot: Courier) -> Policy:
        return CycleGuard(Executor(knowledge.network))

    return make


def random_policy(seed: int) -> Callable[[Courier], Policy]:
    rng = random.Random(f"courier:random-policy:{seed}")

    def make(robot: Courier) -> Policy:
        actions = robot.spec.action_names
        return lambda _readings: rng.choice(actions)

    return make


def reference_policy(robot: Courier) -> Policy:
    return robot.reference()


def _line(
    name: str, solved: int, problems: int, commands: list[int], reasons: Counter[str], extra: str = ""
) -> str:
    mean = sum(commands) / len(commands) if commands else float("nan")
    why = ", ".join(f"{k} {v}" for k, v in sorted(reasons.items()) if k != "solved")
    return f"{name:<28} {solved:>3}/{problems:<3} {100 * solved / problems:5.1f}%  cmds {mean:6.1f}  {extra}  {why}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(SPEC))
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 3000, 10000])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--problems", type=int, default=50)
    ap.add_argument("--baselines", action="store_true", help="also the random policy and the reference")
    ap.add_argument("--fault", default=None)
    args = ap.parse_args(argv)
    spec = load_spec(args.spec)
    if args.baselines:
        for seed in args.seeds:
            for name, make in (("reference", reference_policy), ("random policy", random_policy(seed))):
                t0 = time.perf_counter()
                s, c, r = run(spec, make, args.problems, seed, args.fault)
                print(
                    _line(f"{name} seed {seed}", s, args.problems, c, r, f"{time.perf_counter() - t0:5.1f}s")
                )
    for seed in args.seeds:
        raw = list(collect(spec, max(args.sizes), seed, fault=args.fault))
        for size in args.sizes:
            t0 = time.perf_counter()
            knowledge = compile_raw(spec, raw[:size])
            s, c, r = run(spec, network_policy(knowledge), args.problems, seed, args.fault)
            chain = knowledge.chain
            state = (
                "complete"
                if chain.complete
                else f"incomplete, missing {', '.join(str(lit) for lit, _ in chain.missing)}"
            )
            layers = len(knowledge.network.layers)
            print(
                _line(
                    f"random {size} seed {seed}",
                    s,
                    args.problems,
                    c,
                    r,
                    f"{layers} layers, {state}, {time.perf_counter() - t0:5.1f}s",
                )
            )
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
