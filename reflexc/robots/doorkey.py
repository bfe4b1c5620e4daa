"""The door-key grid: fetch the key in the first room, unlock the door in the dividing wall and
walk onto the goal square in the second room (plain Python, standard library only).

The world is a grid of square cells with outer walls and one dividing wall at a random column;
its one door, at a random row, is locked. The robot stands on a cell facing one of the four
compass directions. One primitive step:

- `left` / `right` turn a quarter in place;
- `forward` steps into the cell ahead when it is free (empty, the goal, or the door once open);
  the key, a wall or the closed door stop it;
- `pickup` takes the key when it is in the cell ahead;
- `toggle` opens the door ahead with the key held, and shuts it again when it is open (the door
  is a door: what opens it also closes it).

The designer's eight sensors read the cell ahead, the held key, the door, which room the robot
is in and the goal, and "the way to go": the current target is the key until it is held, then
the door until it is open, then the goal square; `target_dir` is the turn the first step of a
shortest way there takes (ahead when a shortest way starts ahead), `target_distance` its
length in cells (1: the target is in the cell ahead or beside). StepRobot ends a movement when
a quantized sensor changes: a turn in one step, a walk when the distance crosses a band or the
cell ahead changes, and a step that gets nowhere at once.
"""

from __future__ import annotations

import random
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from reflexc.errors import SimulatorError
from reflexc.robots.interface import Policy, Readings, Setting, StepRobot
from reflexc.spec.model import Spec

# What a cell holds (the `front` sensor's values).
EMPTY, WALL, KEY, CLOSED_DOOR, OPEN_DOOR, GOAL = 0, 1, 2, 3, 4, 5
# Headings, clockwise from east, on a grid whose rows run downward.
STEPS = ((1, 0), (0, 1), (-1, 0), (0, -1))
# target_dir's values: the turn from the heading to the first step of the way.
AHEAD, LEFT, RIGHT, BEHIND = 0, 1, 2, 3
TURNS = {0: AHEAD, 3: LEFT, 1: RIGHT, 2: BEHIND}  # (step heading - heading) % 4 -> turn
LAST_MOVE = {"left": 1, "right": 2, "forward": 3, "pickup": 4, "toggle": 5}
FREE = (EMPTY, GOAL, OPEN_DOOR)  # what a step may enter

Cell = tuple[int, int]


@dataclass(frozen=True)
class Problem:
    """One problem: the grid's size, the dividing wall's column and the door's row, where the
    key and the goal lie, and where the robot starts and which way it faces."""

    seed: int
    width: int
    height: int
    wall: int
    door: int
    key: Cell
    goal: Cell
    start: Cell
    heading: int


@dataclass
class World:
    """The true state while a problem runs."""

    problem: Problem
    at: Cell
    heading: int
    carrying: bool = False
    door_open: bool = False
    last: int = 0
    # Per (carrying, door_open): each cell's distance to the target then (`distances`); the walls,
    # the key and the door are all that change, and only with those two.
    _distances: dict[tuple[bool, bool], dict[Cell, int]] = field(default_factory=dict)

    def holds(self, cell: Cell) -> int:
        """What `cell` holds now."""
        p = self.problem
        x, y = cell
        if x <= 0 or y <= 0 or x >= p.width - 1 or y >= p.height - 1:
            return WALL
        if x == p.wall:
            if y != p.door:
                return WALL
            return OPEN_DOOR if self.door_open else CLOSED_DOOR
        if cell == p.key and not self.carrying:
            return KEY
        return GOAL if cell == p.goal else EMPTY

    def ahead(self) -> Cell:
        dx, dy = STEPS[self.heading]
        return (self.at[0] + dx, self.at[1] + dy)

    def target(self) -> Cell:
        p = self.problem
        if not self.carrying:
            return p.key
        return p.goal if self.door_open else (p.wall, p.door)

    def distances(self) -> dict[Cell, int]:
        """Each free cell's number of steps to the target (the last step enters the target's
        cell, or faces it: the key and the closed door are taken or opened from beside them)."""
        held = self._distances.get((self.carrying, self.door_open))
        if held is not None:
            return held
        target = self.target()
        distance = {target: 0}
        queue = deque([target])
        while queue:
            cell = queue.popleft()
            for dx, dy in STEPS:
                near = (cell[0] + dx, cell[1] + dy)
                if near not in distance and self.holds(near) in FREE:
                    distance[near] = distance[cell] + 1
                    queue.append(near)
        self._distances[(self.carrying, self.door_open)] = distance
        return distance

    def way(self) -> tuple[int, int]:
        """The turn to the first step of a shortest way to the target, and its length in cells
        (distances). Ties go ahead first, then left, right, behind."""
        distance = self.distances()
        here = distance.get(self.at)
        if here is None:
            raise SimulatorError(f"robot doorkey: no way from {self.at} to the target {self.target()}")
        if here == 0:  # on the goal square
            return AHEAD, 0
        for turn in (0, 3, 1, 2):
            dx, dy = STEPS[(self.heading + turn) % 4]
            if distance.get((self.at[0] + dx, self.at[1] + dy)) == here - 1:
                return TURNS[turn], here
        raise AssertionError("a cell on a shortest way has a neighbour one step nearer")


class DoorKey(StepRobot):
    """Fetch the key, unlock the door, walk onto the goal square."""

    NAME: ClassVar[str] = "doorkey"
    SENSORS: ClassVar[tuple[str, ...]] = (
        "front",
        "target_dir",
        "target_distance",
        "carrying",
        "door_open",
        "room",
        "at_goal",
        "last_move",
    )
    ACTIONS: ClassVar[tuple[str, ...]] = ("left", "right", "forward", "pickup", "toggle")
    SETTINGS: ClassVar[Mapping[str, Setting]] = {
        "width": Setting(9, "cells across, the outer walls included (7 to 16)"),
        "height": Setting(7, "cells down, the outer walls included (5 to 16)"),
        "step_budget": Setting(100, "movements per problem before it is given up"),
    }
    FAULTS: ClassVar[Mapping[str, str]] = {
        "swapped_turns": "left and right turn the other way",
        "sticky_door": "the door opens on every other try only",
    }
    STEP_BUDGET: ClassVar[int] = 100
    MAX_TICKS: ClassVar[int] = 16  # the longest straight walk across the largest grid

    def __init__(self, spec: Spec, settings: Mapping[str, Any]):
        resolved = self.resolve_settings(settings)
        super().__init__(spec, resolved)
        self.width = int(resolved["width"])
        self.height = int(resolved["height"])
        if not 7 <= self.width <= 16:
            raise SimulatorError(f"doorkey setting width = {self.width}: it takes 7 to 16 cells")
        if not 5 <= self.height <= 16:
            raise SimulatorError(f"doorkey setting height = {self.height}: it takes 5 to 16 cells")
        self._names = spec.sensor_names
        self.world: World | None = None
        self._tries = 0  # toggles at the closed door with the key, for the sticky_door fault
        self._changed = False  # whether the last step changed the world

    # ---- problems ------------------------------------------------------------------------

    def new_problem(self, seed: int) -> Problem:
        """The dividing wall at a column that leaves each room at least two columns wide, the
        door at a random row; the key and the robot in the first room, the goal in the second."""
        rng = random.Random(seed)
        w, h = self.width, self.height
        wall = rng.randrange(3, w - 3)
        door = rng.randrange(1, h - 1)
        first = [(x, y) for x in range(1, wall) for y in range(1, h - 1)]
        second = [(x, y) for x in range(wall + 1, w - 1) for y in range(1, h - 1)]
        key, start = rng.sample(first, 2)
        goal = rng.choice(second)
        return Problem(seed, w, h, wall, door, key, goal, start, rng.randrange(4))

    def start(self, problem: Problem) -> Readings:
        self.world = World(problem, problem.start, problem.heading)
        self._tries = 0
        return self.readings()

    def _world(self) -> World:
        if self.world is None:
            raise SimulatorError("robot doorkey: start (or reset) a problem before stepping it")
        return self.world

    def readings(self) -> dict[str, float]:
        w = self._world()
        turn, length = w.way()
        every = {
            "front": w.holds(w.ahead()),
            "target_dir": turn,
            "target_distance": float(length),
            "carrying": int(w.carrying),
            "door_open": int(w.door_open),
            "room": int(w.at[0] >= w.problem.wall),
            "at_goal": int(w.at == w.problem.goal),
            "last_move": w.last,
        }
        return {name: every[name] for name in self._names}

    # ---- one primitive step --------------------------------------------------------------

    def step(self, action: str) -> Readings:
        if action not in LAST_MOVE:
            raise SimulatorError(
                f"robot doorkey has no action {action!r}; its actions: {', '.join(LAST_MOVE)}"
            )
        w = self._world()
        w.last = LAST_MOVE[action]
        self._changed = False
        if action in ("left", "right"):
            quarter = 3 if action == "left" else 1
            if self.fault == "swapped_turns":
                quarter = 4 - quarter
            w.heading = (w.heading + quarter) % 4
            self._changed = True
        elif action == "forward":
            if w.holds(w.ahead()) in FREE:
                w.at = w.ahead()
                self._changed = True
        elif action == "pickup":
            if w.holds(w.ahead()) == KEY:
                w.carrying = True
                self._changed = True
        else:
            self._toggle(w)
        return self.readings()

    def _toggle(self, w: World) -> None:
        front = w.holds(w.ahead())
        if front == OPEN_DOOR:
            w.door_open = False
            self._changed = True
        elif front == CLOSED_DOOR and w.carrying:
            self._tries += 1
            if self.fault != "sticky_door" or self._tries % 2 == 0:
                w.door_open = True
                self._changed = True

    def stuck(self, action: str) -> bool:
        """A step that changed nothing in the world ends the movement: it would do the same again."""
        return not self._changed

    # ---- the ceiling ---------------------------------------------------------------------

    def reference(self) -> Policy:
        """Reads the true state: turn toward the way to the target, walk it, and at the key or
        the closed door ahead, take it or open it."""

        def policy(readings: Readings) -> str | None:
            w = self._world()
            if w.at == w.problem.goal:
                return None
            turn, _ = w.way()
            ahead = w.holds(w.ahead())
            if turn == RIGHT:
                return "right" if self.fault != "swapped_turns" else "left"
            if turn != AHEAD:
                return "left" if self.fault != "swapped_turns" else "right"
            if ahead == KEY:
                return "pickup"
            if ahead == CLOSED_DOOR:
                return "toggle"
            return "forward"

        return policy
