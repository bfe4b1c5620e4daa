"""`RobotEnv`: the spec's robot as a Gymnasium environment over the spec's quantized states.

Gymnasium is optional: reflexc itself never imports this module, and importing it without
Gymnasium installed raises a ReflexcError that says how to install it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from reflexc.errors import ReflexcError, SimulatorError
from reflexc.ir import quantize_readings
from reflexc.robots.registry import CheckedRobot, open_robot
from reflexc.spec.model import Spec

try:
    import gymnasium as gym
    import numpy as np
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - exercised by a test that hides gymnasium
    raise ReflexcError(
        "reflexc.robots.gym_env needs Gymnasium: pip install gymnasium (or pip install 'reflexc[dev]')"
    ) from exc

SOLVED_REWARD = 1.0


class RobotEnv(gym.Env[np.ndarray, np.int64]):
    """One problem of the spec's robot per episode; actions by index into `spec.action_names`.

    - Observation: the spec's quantized state as MultiDiscrete, one entry per sensor in spec
      order, each the index of the sensor's symbolic value in its domain (`decode` turns it back).
      The raw readings are in `info["readings"]`.
    - Reward: 1.0 on the step that solves the problem, else `-step_cost` (default 0.0, so the
      reward is sparse like the paper's goal; a small cost favours short solutions).
    - Terminated: the problem is solved. Truncated: the robot's `step_budget` actions have
      run without solving it (the same budget random collection spends on one problem).
    - `reset(seed=...)` seeds the environment's generator, which draws the problem seed;
      `options={"problem_seed": n}` runs problem n itself (e.g. one that `reflexc evaluate` ran).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        spec: Spec,
        settings: Mapping[str, object] | None = None,
        step_cost: float = 0.0,
        robot: CheckedRobot | None = None,
    ):
        # Not `self.spec`: Gymnasium keeps its registration record (an EnvSpec) under that name.
        self.rover_spec = spec
        self.sim = open_robot(spec, settings=settings) if robot is None else robot
        self.step_cost = float(step_cost)
        self.step_budget = self.sim.step_budget
        self._readings: Mapping[str, float] = {}
        self._sensors = spec.sensors_ir()
        self._domains = [s.domain for s in self._sensors]
        self._index = [{v: i for i, v in enumerate(d)} for d in self._domains]
        self.observation_space: spaces.MultiDiscrete = spaces.MultiDiscrete(
            [len(d) for d in self._domains], dtype=np.int64
        )
        self.n_actions = len(spec.action_names)
        self.action_space: spaces.Discrete = spaces.Discrete(self.n_actions)
        self.action_names = spec.action_names
        self._steps = 0
        self._problem_seed: int | None = None

    def _observe(self) -> np.ndarray:
        state = quantize_readings(self._sensors, self._readings)
        return np.array([index[v] for index, v in zip(self._index, state)], dtype=np.int64)

    def decode(self, obs: np.ndarray) -> dict[str, object]:
        """An observation back to {sensor: symbolic value}."""
        return {s.name: d[int(i)] for s, d, i in zip(self._sensors, self._domains, obs)}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if options and "problem_seed" in options:
            problem_seed = int(options["problem_seed"])
        else:
            problem_seed = int(self.np_random.integers(0, 2**63 - 1))
        self._problem_seed = problem_seed
        readings = self.sim.reset(self.sim.new_problem(problem_seed))
        self._readings = readings
        self._steps = 0
        return self._observe(), {"readings": readings, "problem_seed": problem_seed}

    def step(self, action: np.int64 | int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._problem_seed is None:
            raise SimulatorError("RobotEnv.step before reset: call reset() first")
        if not self.action_space.contains(np.int64(action)):
            raise SimulatorError(
                f"action {action!r} is not an index into the spec's actions 0..{self.n_actions - 1}"
            )
        result = self.sim.execute(self.action_names[int(action)])
        self._readings = result.after
        self._steps += 1
        terminated = result.solved
        truncated = not terminated and self._steps >= self.step_budget
        reward = SOLVED_REWARD if terminated else (-self.step_cost if self.step_cost else 0.0)
        info = {
            "readings": result.after,
            "action": result.action,
            "ticks": result.ticks,
            "collided": bool(getattr(result, "collided", False)),
            "problem_seed": self._problem_seed,
        }
        return self._observe(), reward, terminated, truncated, info
