"""Reference controllers for the learning curve: a scripted rover that reads the true state, and tabular Q-learning.

Neither learns what reflexc learns; they bracket it. The scripted rover (`oracle_policy`)
shows what the seven actions achieve when the decisions are made well, tabular Q-learning
(`QLearning`) what a standard learner makes of the same quantized states, actions and amount
of experience (docs/guides/evaluation.md).
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from reflexc.errors import ReflexcError
from reflexc.ir import quantize_readings
from reflexc.runs.evaluate import Policy
from reflexc.sim import RoverSim
from reflexc.sim.collect import TRAIN_STREAM, problem_seed
from reflexc.sim.world import HALF_DIAGONAL, Problem
from reflexc.spec.model import Spec

if TYPE_CHECKING:  # Gymnasium is optional; only QLearning.train needs the environment
    from reflexc.sim.gym_env import RoverEnv

# The movement that undoes the last one, for a move the simulator reports impossible (tactile -1).
_UNDO = {1: "TR", 2: "TL", 3: "MB", 4: "MF"}
# Contact codes on the front face and the front halves of the sides: backing off frees them.
_FRONT_CONTACTS = (1, 2, 3, 8)
# How far ahead and behind the scripted rover probes the true clearance when it cannot turn, m.
_PROBE = 0.1
# A (pose, action, subgoal) the scripted rover has met this often means it is going round in
# circles; it then takes a random movement (seeded by the problem) to leave the loop.
_REPEATS = 2


def _clearance(problem: Problem, x: float, y: float) -> float:
    """True distance from (x, y) to the nearest obstacle, known or unknown, or wall."""
    f = problem.field
    walls = min(x, y, f - x, f - y)
    return min([obs.point_distance((x, y)) for obs in problem.obstacles] + [walls])


def oracle_policy(spec: Spec, sim: RoverSim) -> Policy:
    """A scripted rover that reads the simulator's true state: the reference for what good decisions give.

    It is not a learner and not a controller a real rover could run: besides the readings it
    looks at `sim` (the pose, every obstacle of `sim.problem`, known and unknown, and the walls,
    and whether PP set a subgoal). It drives the same rover with the same seven actions:
    WO when a touch is not on the map, back off a contact (MB from the front, MF from the
    rear, the opposite movement when one is impossible), PB at the ball, PP when the current
    target is not reachable on the map, turn toward the current target (TL/TR) until the
    angle reading is in its dead band, then MF.

    Why not steer along a path planned over all obstacles: in this simulator a turn runs until
    a quantized reading changes, and the angle is read toward the *current target* (the ball,
    the goal or PP's subgoal), so a turn ends facing that target (or facing away from it),
    never an arbitrary path vertex. The true obstacles therefore serve where the rover cannot
    turn in place: it moves the way (forward or back) that the true map shows more room, and
    a pose it keeps coming back to ends in a random movement. Unknown obstacles still have to
    be touched before PP can plan around them, as in the paper; that is what its commands
    and movements count.

    Use one policy per `sim`; it notices a new problem by itself (`run_episode` resets `sim`).
    """
    low = [a for a in ("TL", "TR", "MF", "MB") if a in spec.action_names]
    if len(low) < 4 or not {"WO", "PP", "PB"} <= set(spec.action_names):
        raise ReflexcError("the scripted reference rover needs the actions TL, TR, MF, MB, WO, PP and PB")
    deadband = spec.sensor("target_angle").quantization
    band = deadband.deadband if deadband is not None and deadband.kind == "sign" else 0.1
    memory: dict[str, object] = {"problem": None}
    seen: dict[tuple[object, ...], int] = {}

    def reflex(r: Mapping[str, float]) -> str:
        tactile = int(r["tactile"])
        if r["map_updated"] == 1:
            return "WO"
        if tactile == -1:
            return _UNDO.get(int(r["prev_move"]), "MB")
        if tactile != 0:
            return "MB" if tactile in _FRONT_CONTACTS else "MF"
        if r["ball_carried"] == 1 and r["target_distance"] < sim.arrival and sim.subgoal is None:
            return "PB"
        if r["target_reachable"] == 1:
            return "PP"
        if abs(r["target_angle"]) >= band:
            x, y, h = sim.pose
            problem = sim.problem
            if _clearance(problem, x, y) < HALF_DIAGONAL + 0.01:
                # Turning here would sweep a corner into something: first move where there is room.
                ahead = _clearance(problem, x + _PROBE * math.cos(h), y + _PROBE * math.sin(h))
                behind = _clearance(problem, x - _PROBE * math.cos(h), y - _PROBE * math.sin(h))
                return "MB" if behind > ahead else "MF"
            return "TL" if r["target_angle"] > 0 else "TR"
        return "MF"

    def decide(readings: Mapping[str, float]) -> str | None:
        if sim.solved:
            return None
        if memory["problem"] is not sim.problem:
            memory["problem"] = sim.problem
            memory["rng"] = random.Random(f"reflexc:oracle:{sim.problem.seed}")
            seen.clear()
        action = reflex(readings)
        x, y, h = sim.pose
        key = (round(x, 2), round(y, 2), round(h, 1), action, sim.subgoal)
        seen[key] = seen.get(key, 0) + 1
        if seen[key] > _REPEATS and action in low:
            rng = memory["rng"]
            assert isinstance(rng, random.Random)
            return rng.choice(low)
        return action

    return decide


@dataclass
class QLearning:
    """Tabular one-step Q-learning over the spec's quantized states and actions (the `RoverEnv` ones).

    Parameters are declared here; what training learns has a trailing underscore. Choices:
    - reward: RoverEnv's, 1.0 on the step that solves the problem, and `step_cost` (a small
      cost per action, RoverEnv's own option) so that shorter solutions are worth more and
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

    def train(self, env: RoverEnv, transitions: int, seed: int) -> QLearning:
        """Exactly `transitions` environment steps on the training problems of `seed`, in order.

        Problem i is `problem_seed(TRAIN_STREAM, seed, i)`, the same stream random collection
        draws, and a problem ends when solved or after the simulator's step budget (RoverEnv's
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
        default = self.default_action or spec.settings.fallback
        q = self.q_

        def decide(readings: Mapping[str, float]) -> str:
            state = quantize_readings(sensors, readings)
            values = q.get(tuple(ix[v] for ix, v in zip(index, state)))
            if values is None:
                return default
            return actions[values.index(max(values))]

        return decide
