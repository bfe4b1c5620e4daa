"""Any Gymnasium environment with discrete actions as a reflexc robot, given a sensor function.

    class Lake(GymRobot):
        NAME = "lake"
        SENSORS = ("row", "col")
        ACTIONS = ("left", "down", "right", "up")     # the env's action indices, in order

        def make_env(self):
            return gymnasium.make("FrozenLake-v1", is_slippery=False)

        def sensors(self, observation, info):
            return {"row": observation // 4, "col": observation % 4}

A movement repeats the chosen primitive action until a quantized sensor changes, the
episode ends, or MAX_TICKS steps (StepRobot's loop). The problem of a seed is the episode
`env.reset(seed=seed)` starts. An episode the environment ends without success (`solved`
below says what success is: by default a positive reward on the terminating step) is over:
the robot then stands still, each further movement ending on the time limit with no step
taken, until the next problem.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from reflexc.errors import need_extra
from reflexc.robots.interface import TIME, Movement, Readings, StepRobot
from reflexc.spec.model import Spec


class GymRobot(StepRobot):
    """A Gymnasium environment driven as a reflexc robot; subclass it (see the module docstring)."""

    MAX_TICKS: ClassVar[int] = 20

    def __init__(self, spec: Spec, settings: Mapping[str, Any]):
        need_extra("gym", f"robot {self.NAME} (a Gymnasium environment)", "gymnasium")
        super().__init__(spec, settings)
        self.env = self.make_env()
        self._over = False  # the environment ended the episode
        self._won = False  # ... with success
        self._last: Readings = {}

    def make_env(self) -> Any:
        """The environment, made once per robot."""
        raise NotImplementedError

    def sensors(self, observation: Any, info: Mapping[str, Any]) -> Readings:
        """The readings {sensor: number} of an observation."""
        raise NotImplementedError

    def solved_by(self, reward: float, terminated: bool, info: Mapping[str, Any]) -> bool:
        """Whether a terminating step completed the task (default: it paid a positive reward)."""
        return terminated and reward > 0

    def new_problem(self, seed: int) -> int:
        return seed

    def start(self, problem: Any) -> Readings:
        observation, info = self.env.reset(seed=int(problem) % 2**32)
        self._over = self._won = False
        self._last = self.sensors(observation, info)
        return self._last

    def step(self, action: str) -> Readings:
        if self._over:
            return self._last
        observation, reward, terminated, truncated, info = self.env.step(self.ACTIONS.index(action))
        self._last = self.sensors(observation, info)
        self._won = self.solved_by(float(reward), bool(terminated), info)
        self._over = bool(terminated or truncated)
        return self._last

    def at_goal(self, readings: Readings) -> bool:
        return self._won

    def execute(self, action: str) -> Movement:
        if self._over and not self._won:
            # The episode is over: stand still, the movement ending on the time limit at once.
            return Movement(dict(self._last), dict(self._last), action, 0, TIME)
        return super().execute(action)
