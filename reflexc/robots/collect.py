"""Step 1: random movements of the spec's robot, logged as docs/reference/interfaces.md section 1 transitions."""

from __future__ import annotations

import random
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field

from reflexc.errors import stop_if_signalled
from reflexc.logs.jsonl import RawTransition
from reflexc.robots.registry import open_robot
from reflexc.spec.model import Spec

# Problem seeds for training and for evaluation are drawn from disjoint streams, so a
# controller is never evaluated on a problem it was trained on.
TRAIN_STREAM = 1
EVAL_STREAM = 2


def problem_seed(stream: int, seed: int, index: int) -> int:
    """A deterministic 63-bit seed for problem `index` of a stream (no global state)."""
    return random.Random(f"reflexc:{stream}:{seed}:{index}").getrandbits(63)


@dataclass
class CollectStats:
    transitions: int = 0
    problems: int = 0
    solved: int = 0
    goal_values: dict[str, dict[str, int]] = field(default_factory=dict)


def collect(
    spec: Spec,
    transitions: int,
    seed: int,
    on_step: Callable[[CollectStats], None] | None = None,
    stats: CollectStats | None = None,
    fault: str | None = None,
    choices: Callable[[Mapping[str, float]], Sequence[str]] | None = None,
    robot: str | None = None,
) -> Iterator[RawTransition]:
    """Pick actions uniformly at random (the paper's Step 1); a new problem when one is solved
    or after the robot's step budget. With `choices`, among the actions it names for the
    readings at hand rather than among all; `robot` overrides the spec's robot (--robot)."""
    stats = stats if stats is not None else CollectStats()
    sim = open_robot(spec, robot, fault)
    budget = sim.step_budget
    rng = random.Random(f"reflexc:actions:{seed}")
    actions = spec.action_names
    goal_sensors = [s.name for s in spec.sensors if s.goal]
    episode = -1
    step = budget
    readings: Mapping[str, float] = {}
    while stats.transitions < transitions:
        stop_if_signalled()
        if step >= budget or sim.solved:
            episode += 1
            step = 0
            stats.problems += 1
            readings = sim.reset(sim.new_problem(problem_seed(TRAIN_STREAM, seed, episode)))
        result = sim.execute(rng.choice(actions if choices is None else choices(readings)))
        readings = result.after
        t = RawTransition(
            episode, step, result.before, result.action, result.after, result.ticks, result.solved
        )
        step += 1
        stats.transitions += 1
        stats.solved += result.solved
        for name in goal_sensors:
            if result.after[name] != result.before[name]:
                per = stats.goal_values.setdefault(name, {})
                key = str(int(result.after[name]))
                per[key] = per.get(key, 0) + 1
        if on_step is not None:
            on_step(stats)
        yield t
