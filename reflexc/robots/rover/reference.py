"""The scripted rover that reads the true state: the reference for what good decisions give.

`RoverSim.reference()` returns it; the learning curve and the ceiling benches run it beside
the learned controller (docs/guides/evaluation.md).
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

from reflexc.errors import ReflexcError
from reflexc.robots.rover.world import HALF_DIAGONAL, Problem
from reflexc.spec.model import Spec

if TYPE_CHECKING:
    from reflexc.robots.rover.rover import RoverSim

Policy = Callable[[Mapping[str, float]], "str | None"]

# The movement that undoes the last one, for a move the simulator reports impossible (tactile -1).
_UNDO = {1: "TR", 2: "TL", 3: "MB", 4: "MF"}
# Contact codes on the front face and the front halves of the sides: backing off frees them.
_FRONT_CONTACTS = (1, 2, 3, 8)
# How far ahead and behind the scripted rover probes the true clearance when it cannot turn, m.
_PROBE = 0.1
# A (pose, action, subgoal) the scripted rover has met this often means it is going round in
# circles; it then takes a random movement (seeded by the problem) to leave the loop. That holds
# for PP too, which at the same pose plans the same (or, with no way on the map, nothing).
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
    a pose it keeps coming back to (to move or to plan again) ends in a random movement.
    Unknown obstacles still have to be touched before PP can plan around them, as in the
    paper; that is what its commands and movements count.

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
        # The heading modulo a full turn: a loop that turns the same way each time comes back
        # to the same pose with the body's angle a full turn on.
        key = (round(x, 2), round(y, 2), round(math.remainder(h, 2 * math.pi), 1), action, sim.subgoal)
        seen[key] = seen.get(key, 0) + 1
        if seen[key] > _REPEATS and (action in low or action == "PP"):
            rng = memory["rng"]
            assert isinstance(rng, random.Random)
            return rng.choice(low)
        return action

    return decide
