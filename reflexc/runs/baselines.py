"""Tabular Q-learning, a reference controller for the learning curve.

It does not learn what reflexc learns; with the robot's own scripted reference
(`robot.reference()`, which reads the true state) it brackets it: Q-learning shows what a
standard learner makes of the same quantized states, actions and amount of experience
(docs/guides/evaluation.md).
"""

from __future__ import annotations

import random
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from reflexc.errors import ReflexcError
from reflexc.ir import quantize_readings
from reflexc.robots.collect import TRAIN_STREAM, problem_seed
from reflexc.runs.evaluate import Policy
from reflexc.spec.model import Spec

if TYPE_CHECKING:  # Gymnasium is optional; only QLearning.train needs the environment
    from reflexc.robots.gym_env import RobotEnv


@dataclass
class QLearning:
    """Tabular one-step Q-learning over the spec's quantized states and actions (the `RobotEnv` ones).

    Parameters are declared here; what training learns has a trailing underscore. Choices:
    - reward: RobotEnv's, 1.0 on the step that solves the problem, and `step_cost` (a small
      cost per action, RobotEnv's own option) so that shorter solutions are worth more and
      untried actions, still at 0, look better than tried ones (optimistic exploration);
    - epsilon-greedy with a constant epsilon, so that a run of N steps is the first N steps of
      any longer run from the same seed (the curve's checkpoints are then nested);
    - ties go to the first action in spec order; a state never met in training gets
      `default_action` (None: the spec's `fallback` parameter, as the learned controller's).
    """

    alpha: float = 0.2
    gamma: float = 0.98
    epsilon: float = 0.2
    step_cost: float = 0.01
    default_action: str | None = None
    q_: dict[tuple[int, ...], list[float]] = field(default_factory=dict, repr=False)
    steps_: int = 0
    problems_: int = 0
    solved_: int = 0

    def train(self, env: RobotEnv, transitions: int, seed: int) -> QLearning:
        """Exactly `transitions` environment steps on the training problems of `seed`, in order.

        Problem i is `problem_seed(TRAIN_STREAM, seed, i)`, the same stream random collection
        draws, and a problem ends when solved or after the simulator's step budget (RobotEnv's
        truncation), as in collection. Training starts afresh each call.
        """
        if transitions < 0:
            raise ReflexcError(f"cannot train on a negative number of transitions ({transitions})")
        env.step_cost = self.step_cost
        self._spec = env.rover_spec
        rng = random.Random(f"reflexc:qlearning:{seed}")
        n = env.n_actions
        q: dict[tuple[int, ...], list[float]] = {}
        self.q_, self.steps_, self.problems_, self.solved_ = q, 0, 0, 0
        state: tuple[int, ...] | None = None
        while self.steps_ < transitions:
            if state is None:
                obs, _ = env.reset(options={"problem_seed": problem_seed(TRAIN_STREAM, seed, self.problems_)})
                self.problems_ += 1
                state = tuple(int(v) for v in obs)
            values = q.setdefault(state, [0.0] * n)
            if rng.random() < self.epsilon:
                action = rng.randrange(n)
            else:
                action = values.index(max(values))
            obs, reward, terminated, truncated, _ = env.step(action)
            self.steps_ += 1
            after = tuple(int(v) for v in obs)
            future = 0.0 if terminated or after not in q else max(q[after])
            values[action] += self.alpha * (reward + self.gamma * future - values[action])
            self.solved_ += terminated
            state = None if terminated or truncated else after
        return self

    def policy(self) -> Policy:
        """The greedy policy over quantized readings, usable by `run_episode`."""
        spec = getattr(self, "_spec", None)
        if spec is None:
            raise ReflexcError("QLearning.policy() before train(): nothing learned yet")
        assert isinstance(spec, Spec)
        sensors = spec.sensors_ir()
        index = [{v: i for i, v in enumerate(s.domain)} for s in sensors]
        actions = spec.action_names
        # Like the learned controller: the fallback where nothing is known, or no action (None).
        default = self.default_action or spec.settings.fallback or None
        q = self.q_

        def decide(readings: Mapping[str, float]) -> str | None:
            state = quantize_readings(sensors, readings)
            values = q.get(tuple(ix[v] for ix, v in zip(index, state)))
            if values is None:
                return default
            return actions[values.index(max(values))]

        return decide
