"""Helpers for the simulator tests: the rover spec, hand-built problems and a designer's controller."""

from __future__ import annotations

import random
from pathlib import Path
from typing import Mapping

from reflexc.ir import Literal, Pattern, Quantization
from reflexc.robots.interface import Movement, Robot
from reflexc.robots.rover import Obstacle, Problem, RoverSim
from reflexc.spec.model import HIGH, LOW, Action, Event, KnownTransition, Sensor, SimulatorBinding, Spec

ROVER_RFX = Path(__file__).resolve().parent.parent / "specs" / "rover.rfx"


def _bool(name: str, index: int, goal: bool = False) -> Sensor:
    return Sensor(name, "bool", (0, 1), index=index, goal=goal)


def _eq(sensor: str, value: object) -> Literal:
    return Literal(sensor, "=", (value,))  # type: ignore[arg-type]


def hand_rover_spec() -> Spec:
    """specs/rover.rfx built by hand from the model dataclasses (sensors, actions, goal, binding)."""
    sensors = (
        Sensor("prev_move", "discrete", (0, 1, 2, 3, 4), index=0, history=True),
        Sensor("tactile", "discrete", tuple(range(-1, 9)), index=1),
        _bool("ball_carried", 2, goal=True),
        _bool("target_reachable", 3, goal=True),
        _bool("map_updated", 4, goal=True),
        Sensor(
            "target_angle",
            "continuous",
            ("-", "0", "+"),
            index=5,
            quantization=Quantization("sign", 0.1),
            unit="m",
        ),
        Sensor(
            "target_distance",
            "continuous",
            ("0", "+"),
            index=6,
            quantization=Quantization("bins", thresholds=(0.15,), labels=("0", "+")),
            unit="m",
        ),
        _bool("rotate_free", 7),
        _bool("at_goal", 8, goal=True),
    )
    wo = KnownTransition(Pattern((_eq("map_updated", 1),)), Pattern((_eq("map_updated", 0),)))
    pp = KnownTransition(
        Pattern((_eq("target_reachable", 1), _eq("map_updated", 0))), Pattern((_eq("target_reachable", 0),))
    )
    pb = KnownTransition(
        Pattern((_eq("ball_carried", 1), _eq("target_distance", "0"))), Pattern((_eq("ball_carried", 0),))
    )
    actions = tuple(Action(n, LOW) for n in ("TL", "TR", "MF", "MB")) + (
        Action("WO", HIGH, transition=wo),
        Action("PP", HIGH, transition=pp),
        Action("PB", HIGH, transition=pb),
    )
    collision = Event(
        "collision",
        KnownTransition(
            Pattern((_eq("tactile", 0),)),
            Pattern(
                (
                    Literal("tactile", "in", (1, 2, 3, 4, 5, 6, 7, 8)),
                    _eq("target_reachable", 1),
                    _eq("map_updated", 1),
                    _eq("rotate_free", 1),
                )
            ),
        ),
    )
    binding = SimulatorBinding(
        "rover",
        {"field": 3.0, "known_obstacles": 2, "unknown_obstacles": 2, "tick_cap": 300, "step_budget": 200},
    )
    goal = Pattern((_eq("ball_carried", 0), _eq("at_goal", 0)))
    return Spec(
        "rover", "test mirror of specs/rover.rfx", sensors, actions, (collision,), goal, simulator=binding
    )


def rover_spec_for_tests() -> Spec:
    """The real specs/rover.rfx when the spec parser is there, else the hand-built mirror."""
    try:
        from reflexc.spec import load_spec
    except ImportError:
        return hand_rover_spec()
    return load_spec(ROVER_RFX)


def box(x: float, y: float, w: float, h: float) -> Obstacle:
    """An axis-aligned rectangle centred at (x, y)."""
    return Obstacle.polygon(
        [(x - w / 2, y - h / 2), (x + w / 2, y - h / 2), (x + w / 2, y + h / 2), (x - w / 2, y + h / 2)]
    )


def problem(
    start: tuple[float, float, float],
    ball: tuple[float, float],
    goal: tuple[float, float],
    known: tuple[Obstacle, ...] = (),
    unknown: tuple[Obstacle, ...] = (),
    field: float = 3.0,
) -> Problem:
    return Problem(field, start, ball, goal, known, unknown)


def scripted(spec: Spec, prob: Problem, settings: Mapping[str, object] | None = None) -> RoverSim:
    return RoverSim.from_problem(spec, prob, settings)


def designer_action(s: Mapping[str, object]) -> str | None:
    """A hand-written priority network in the shape of the paper's Fig. 13, on quantized states."""
    if s["ball_carried"] == 0 and s["at_goal"] == 0:
        return None
    if s["tactile"] == -1:
        return {1: "TR", 2: "TL", 3: "MB", 4: "MF"}.get(int(s["prev_move"]), "MB")  # type: ignore[call-overload]
    if s["map_updated"] == 1:
        return "WO"
    if s["tactile"] != 0:
        return "MB" if s["tactile"] in (1, 2, 3, 8) else "MF"
    if s["rotate_free"] == 1 and s["prev_move"] == 4:
        return "MB"  # undo the move that ended in a collision until the rover can turn
    if s["target_reachable"] == 1:
        return "PP"
    if s["target_angle"] != "0":
        return "TL" if s["target_angle"] == "+" else "TR"
    if s["target_distance"] != "0":
        return "MF"
    if s["ball_carried"] == 1:
        return "PB"
    return "MF"


def run_designer(sim: RoverSim, budget: int = 300) -> tuple[bool, int]:
    """Run `designer_action` until solved or `budget` actions; (solved, actions used)."""
    names = sim.spec.sensor_names
    for n in range(budget):
        state = dict(zip(names, sim.state()))
        action = designer_action(state)
        if action is None:
            return True, n
        sim.execute(action)
    return sim.solved, budget


def random_run(r: Robot, seed: int, moves: int) -> list[Movement]:
    """`moves` random movements from the problem of `seed`, a new problem after each solved one."""
    rng = random.Random(seed)
    r.reset(r.new_problem(seed))
    out = []
    for _ in range(moves):
        if r.solved:
            r.reset(r.new_problem(rng.getrandbits(32)))
        out.append(r.execute(rng.choice(r.ACTIONS)))
    return out
