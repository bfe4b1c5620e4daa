"""The gantry gripper: picks one block off a rail-side table and sets it down upright on a pad.

The world is plain Python on a grid: a carriage runs along a rail of `cells` columns above a
table; on it stands one block and, at another column, a pad. The carriage carries a lift
(height 0 at the table to 1 at the top, in steps of a quarter) and a two-finger jaw (opening
0 closed to 1 wide, in steps of a quarter; a block is 0.4 wide). One primitive step:

- `left` / `right` move the carriage one column, only with the lift off the table (at the
  table the fingers would hit the block); at the rail's end the carriage stays where it is;
- `lower` / `hoist` move the lift a quarter; lowered onto the block with the jaw narrower
  than the block, the fingers rest on the block's top (a quarter up) and go no lower;
- `close` closes the jaw a quarter; at the table, around the block, it stops on the block at
  0.4 and holds it; `open` opens it a quarter, and opening on a held block lets go of it.

A block let go of at the table stands upright where it is: on the pad, it is placed (the
goal). Let go of (or slipped) above the table, it falls onto the table below the jaw and lies
on its side: never placed until it is picked up again and set down. While the block hangs in
the jaw (held, lift up before and after the step) it slips with chance `slip` per step; the
jaw then snaps shut (the spec's `event slip`).

The readings follow the rover's current target (the paper's Sec. 3.4): `target_offset` is
the signed number of columns from the jaw to the block while the block is not held, to the
pad while it is, so one sensor serves the approach and the carry, and reaching the target is
one movement either way. StepRobot ends a movement when a quantized sensor changes: a move
runs until the jaw is above the target (or stalls at the rail's end), a lowering until the
table, the jaw until it reads closed or open.
"""

from __future__ import annotations

import random
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from reflexc.errors import SimulatorError
from reflexc.robots.interface import Policy, Readings, Setting, StepRobot
from reflexc.spec.model import Spec

QUARTER = 0.25  # one lift or jaw step
BLOCK_WIDTH = 0.4  # a jaw closed on the block reads this
BLOCK_TOP = 0.25  # where closed fingers lowered onto the block come to rest
WEAK_GRIP_FACTOR = 10.0  # weak_grip: slips this many times as often

LAST_MOVE = {"left": 1, "right": 2, "lower": 3, "hoist": 4, "open": 5, "close": 6}


@dataclass(frozen=True)
class Problem:
    """One pick-and-place problem: the rail, where the block, the pad and the carriage start,
    the lift's height and the jaw's opening; `seed` drives the slips."""

    seed: int
    cells: int
    block: int
    pad: int
    carriage: int
    lift: float
    jaw: float


@dataclass
class World:
    """The true state while a problem runs."""

    cells: int
    block: int
    pad: int
    carriage: int
    lift: float
    jaw: float
    holding: bool = False
    upright: bool = True  # the block stands (set down at the table), rather than lying fallen
    last: int = 0

    @property
    def placed(self) -> bool:
        return not self.holding and self.upright and self.block == self.pad

    @property
    def target(self) -> int:
        return self.pad if self.holding else self.block


class Gripper(StepRobot):
    """A gantry gripper that picks one block up and sets it down upright on a pad."""

    NAME = "gripper"
    SENSORS = ("last_move", "target_offset", "lift", "jaw", "holding", "placed")
    ACTIONS = ("left", "right", "lower", "hoist", "open", "close")
    SETTINGS: ClassVar[Mapping[str, Setting]] = {
        "cells": Setting(10, "columns along the rail (4 to 20)"),
        "slip": Setting(0.03, "chance per step that a block hanging in the jaw slips out"),
        "step_budget": Setting(100, "movements per problem before it is given up"),
    }
    FAULTS: ClassVar[Mapping[str, str]] = {
        "weak_grip": f"a hanging block slips {WEAK_GRIP_FACTOR:g} times as often",
        "swapped_rail": "left and right drive the carriage the other way",
        "slow_lift": "the lift moves an eighth per step instead of a quarter",
    }
    STEP_BUDGET = 100
    MAX_TICKS = 24  # a rail of 20 columns crossed once, with room to spare

    def __init__(self, spec: Spec, settings: Mapping[str, Any]):
        resolved = self.resolve_settings(settings)
        super().__init__(spec, resolved)
        for kind, names, known in (
            ("sensor", spec.sensor_names, self.SENSORS),
            ("action", spec.action_names, self.ACTIONS),
        ):
            for name in names:
                if name not in known:
                    raise SimulatorError(
                        f"spec {spec.name} declares {kind} {name!r}, which robot gripper does not "
                        f"have; its {kind}s: {', '.join(known)}"
                    )
        self.cells = int(resolved["cells"])
        if not 4 <= self.cells <= 20:
            raise SimulatorError(f"gripper setting cells = {self.cells}: it takes 4 to 20 columns")
        self.slip = float(resolved["slip"])
        if not 0.0 <= self.slip <= 1.0:
            raise SimulatorError(f"gripper setting slip = {self.slip}: a chance between 0 and 1")
        self.world: World | None = None
        self.slips = 0  # slips since the last start
        self._rng = random.Random(0)

    # ---- problems ------------------------------------------------------------------------

    def new_problem(self, seed: int) -> Problem:
        """Block, pad and carriage at distinct random columns (the carriage at least two columns
        from the block, so no problem starts one movement from a grasp); lift and jaw random."""
        rng = random.Random(seed)
        block, pad = rng.sample(range(self.cells), 2)
        far = [c for c in range(self.cells) if abs(c - block) >= 2 and c != pad]
        carriage = rng.choice(far)
        lift = rng.choice((0.0, 0.25, 0.5, 0.75, 1.0))
        jaw = rng.choice((0.0, 0.25, 0.5, 0.75, 1.0))
        return Problem(seed, self.cells, block, pad, carriage, lift, jaw)

    def start(self, problem: Problem) -> Readings:
        self.world = World(
            problem.cells, problem.block, problem.pad, problem.carriage, problem.lift, problem.jaw
        )
        self._rng = random.Random(f"gripper-slips:{problem.seed}")
        self.slips = 0
        return self.readings()

    def readings(self) -> dict[str, float]:
        w = self._world()
        return {
            "last_move": w.last,
            "target_offset": float(w.target - w.carriage),
            "lift": w.lift,
            "jaw": w.jaw,
            "holding": int(w.holding),
            "placed": int(w.placed),
        }

    def _world(self) -> World:
        if self.world is None:
            raise SimulatorError("robot gripper: start (or reset) a problem before stepping it")
        return self.world

    # ---- one primitive step --------------------------------------------------------------

    def step(self, action: str) -> Readings:
        if action not in LAST_MOVE:
            raise SimulatorError(
                f"robot gripper has no action {action!r}; its actions: {', '.join(LAST_MOVE)}"
            )
        w = self._world()
        w.last = LAST_MOVE[action]
        hanging = w.holding and w.lift > 0
        if action in ("left", "right"):
            self._travel(w, -1 if action == "left" else 1)
        elif action in ("lower", "hoist"):
            self._lift(w, -1 if action == "lower" else 1)
        elif action == "open":
            self._open(w)
        else:
            self._close(w)
        if hanging and w.holding and w.lift > 0 and self._rng.random() < self._slip_chance():
            self._drop(w)
            w.jaw = 0.0  # the jaw was pressing on the block: it snaps shut
            self.slips += 1
        return self.readings()

    def _slip_chance(self) -> float:
        return min(1.0, self.slip * WEAK_GRIP_FACTOR) if self.fault == "weak_grip" else self.slip

    def _travel(self, w: World, direction: int) -> None:
        if self.fault == "swapped_rail":
            direction = -direction
        if w.lift <= 0:
            return  # at the table the fingers would hit the block: the interlock holds the carriage
        w.carriage = min(w.cells - 1, max(0, w.carriage + direction))
        if w.holding:
            w.block = w.carriage

    def _lift(self, w: World, direction: int) -> None:
        rate = QUARTER / 2 if self.fault == "slow_lift" else QUARTER
        floor = 0.0
        if not w.holding and w.carriage == w.block and w.jaw < BLOCK_WIDTH:
            floor = BLOCK_TOP  # closed fingers come down on top of the block
        w.lift = min(1.0, max(min(floor, w.lift), w.lift + direction * rate))

    def _open(self, w: World) -> None:
        w.jaw = min(1.0, w.jaw + QUARTER)
        if w.holding:
            self._drop(w)

    def _close(self, w: World) -> None:
        if w.holding:
            return  # already pressing on the block
        around = w.lift <= 0 and w.carriage == w.block and w.jaw > BLOCK_WIDTH
        w.jaw = max(0.0, w.jaw - QUARTER)
        if around and w.jaw <= BLOCK_WIDTH:
            w.jaw = BLOCK_WIDTH
            w.holding = True

    def _drop(self, w: World) -> None:
        """Let go of the block: set down upright at the table, fallen over from above it."""
        w.holding = False
        w.block = w.carriage
        w.upright = w.lift <= 0

    # ---- the ceiling ---------------------------------------------------------------------

    def reference(self) -> Policy:
        """Looks at the true state: to the block, open, lower, close, hoist, to the pad, lower, open."""

        def policy(readings: Readings) -> str | None:
            w = self._world()
            if w.placed:
                return None
            toward = "right" if w.target > w.carriage else "left"
            if self.fault == "swapped_rail":
                toward = "left" if toward == "right" else "right"
            if w.carriage != w.target:
                return toward if w.lift > 0 else "hoist"
            if w.holding:
                return "open" if w.lift <= 0 else "lower"
            if w.lift <= 0:
                return "close" if w.jaw > BLOCK_WIDTH else "hoist"
            return "lower" if w.jaw > BLOCK_WIDTH else "open"

        return policy
