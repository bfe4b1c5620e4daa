"""The learning loop of Fig. 9: random movements until a chain exists, then knowledge-oriented ones.

Plain random movements (the paper's Step 1) rarely reach the later stages of a task, and a
layer's tree learned from them has seen few of the states in which the chain pursues it.
Once a complete chain exists, reflexc therefore moves by its knowledge (Step 5), with a
share `explore` of the commands replaced by random ones so that every action keeps being
tried in the states the controller actually visits, and re-learns from all data so far
after every round. `explore=1.0` with no rounds is the paper's random-only baseline.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from reflexc.logs.jsonl import RawTransition, quantize_transition
from reflexc.plan.executor import CycleGuard, Executor
from reflexc.plan.network import Knowledge, compile_knowledge
from reflexc.runs.collect import TRAIN_STREAM, CollectStats, collect, problem_seed, simulator_settings
from reflexc.sim import RoverSim
from reflexc.spec.model import Spec


@dataclass(frozen=True)
class Round:
    """One re-learning step of the loop."""

    transitions: int  # data so far
    complete: bool  # whether the knowledge had a complete chain
    knowledge_moves: int  # commands chosen by the knowledge in this round
    solved: int  # training problems solved in this round


def compile_raw(spec: Spec, raw: Sequence[RawTransition]) -> Knowledge:
    sensors = spec.sensors_ir()
    return compile_knowledge(spec, [quantize_transition(sensors, t) for t in raw])


def learn(
    spec: Spec,
    transitions: int,
    seed: int,
    random_first: int = 1000,
    round_size: int = 500,
    explore: float = 0.2,
    on_round: Callable[[Round], None] | None = None,
) -> tuple[list[RawTransition], Knowledge, list[Round]]:
    """Gather `transitions` in all: `random_first` at random, then rounds of `round_size`."""
    stats = CollectStats()
    raw = list(collect(spec, min(random_first, transitions), seed, stats=stats))
    episode = stats.problems  # the next training problem to draw
    rng = random.Random(f"reflexc:explore:{seed}")
    settings = simulator_settings(spec)
    budget = int(settings.get("step_budget", 200))  # type: ignore[call-overload]
    sim = RoverSim(spec, settings)
    rounds: list[Round] = []
    knowledge = compile_raw(spec, raw)
    while len(raw) < transitions:
        size = min(round_size, transitions - len(raw))
        if not knowledge.chain.complete:
            more = list(collect(spec, size, seed * 7919 + len(raw)))
            for t in more:
                raw.append(
                    RawTransition(t.episode + episode, t.step, t.before, t.action, t.after, t.ticks, t.solved)
                )
            episode += 1 + max(t.episode for t in more)
            rounds.append(Round(len(raw), False, 0, 0))
        else:
            guard = CycleGuard(Executor(knowledge.network))
            moves = solved = 0
            done = 0
            while done < size:
                readings = sim.reset(problem_seed(TRAIN_STREAM, seed, episode))
                guard.reset()
                for step in range(budget):
                    if done >= size:
                        break
                    action = guard(readings) if rng.random() >= explore else None
                    if action is None:
                        action = rng.choice(spec.action_names)
                    else:
                        moves += 1
                    result = sim.execute(action)
                    raw.append(
                        RawTransition(
                            episode, step, result.before, action, result.after, result.ticks, result.solved
                        )
                    )
                    done += 1
                    readings = result.after
                    if sim.solved:
                        solved += 1
                        break
                episode += 1
            rounds.append(Round(len(raw), True, moves, solved))
        knowledge = compile_raw(spec, raw)
        if on_round is not None:
            on_round(rounds[-1])
    return raw, knowledge, rounds
