"""The courier: a two-room building robot that fetches a key, opens the door, picks up a parcel
in the far room and delivers it back in the first (plain Python, standard library only).

The building is a grid of unit cells: outer walls, a dividing wall with one door, and a few
pieces of furniture, all on the courier's map; boxes left in the rooms are not on it. The
courier is a disk of `radius` cells at a float position with a float heading. It turns in
place and drives forward or back in small primitive steps; StepRobot repeats a step until a
quantized sensor changes. The high-level actions are one step each.

The sensors follow the rover's "current target" (docs/guides/simulator.md): the final target
is the key, then the cell in front of the door, then the parcel, then the drop point; `PP`
plans a path on the map and sets as current target a waypoint that is reachable in a straight
line, and reaching that waypoint hands the target back to the final one. So
`target_distance` reads "0" only at the final target. Touching a box that is not on the map
makes the map stale (`map_updated` 1) and the route unknown (`target_reachable` 1) until `WO`
writes the box onto the map. Every reading is a number: ints for the discrete sensors, floats
(cells) for the angle and the distance, which the spec quantizes.
"""

from __future__ import annotations

import heapq
import math
import random
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, ClassVar

from reflexc.errors import SimulatorError
from reflexc.robots.interface import Policy, Setting, StepRobot
from reflexc.spec.model import Spec

Cell = tuple[int, int]
Point = tuple[float, float]

LOW_LEVEL = ("TL", "TR", "MF", "MB")
HIGH_LEVEL = ("WO", "PP", "PK", "OD", "PU", "DL")
_MOVE_CODE = {"TL": 1, "TR": 2, "MF": 3, "MB": 4}
# Tactile codes, clockwise from the front: which side of the body a touch is on.
FRONT, RIGHT, REAR, LEFT = 1, 2, 3, 4
STUCK = -1  # the commanded move cannot be made (pushing against what is already touched)

# The neighbours A* steps to: (dx, dy, cost); diagonals only where both side cells are free.
_STEPS = ((1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0)) + tuple(
    (dx, dy, math.sqrt(2.0)) for dx in (1, -1) for dy in (1, -1)
)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _centre(cell: Cell) -> Point:
    return (cell[0] + 0.5, cell[1] + 0.5)


def _cell_of(p: Point) -> Cell:
    return (math.floor(p[0]), math.floor(p[1]))


def _point_cell(x: float, y: float, cell: Cell) -> float:
    """Distance from a point to the unit square of a cell (0 inside it)."""
    i, j = cell
    dx = max(i - x, 0.0, x - i - 1.0)
    dy = max(j - y, 0.0, y - j - 1.0)
    return math.hypot(dx, dy)


def _point_segment(px: float, py: float, a: Point, b: Point) -> float:
    ax, ay = a
    bx, by = b
    vx, vy = bx - ax, by - ay
    n = vx * vx + vy * vy
    t = 0.0 if n == 0 else max(0.0, min(1.0, ((px - ax) * vx + (py - ay) * vy) / n))
    return math.hypot(ax + t * vx - px, ay + t * vy - py)


def _crosses(a: Point, b: Point, cell: Cell) -> bool:
    """Whether the segment a-b meets the cell's square (Liang-Barsky clipping)."""
    lo, hi = 0.0, 1.0
    dx, dy = b[0] - a[0], b[1] - a[1]
    i, j = cell
    for p, q in ((-dx, a[0] - i), (dx, i + 1 - a[0]), (-dy, a[1] - j), (dy, j + 1 - a[1])):
        if p == 0:
            if q < 0:
                return False
            continue
        t = q / p
        if p < 0:
            lo = max(lo, t)
        else:
            hi = min(hi, t)
        if lo > hi:
            return False
    return True


def _segment_cell(a: Point, b: Point, cell: Cell) -> float:
    """Distance from a segment to a cell's square: 0 when they meet, else the least of the
    endpoints' distances to the square and the corners' distances to the segment."""
    if _crosses(a, b, cell):
        return 0.0
    i, j = cell
    corners = ((i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1))
    return min(
        _point_cell(a[0], a[1], cell),
        _point_cell(b[0], b[1], cell),
        *(_point_segment(cx, cy, a, b) for cx, cy in corners),
    )


@dataclass(frozen=True)
class Layout:
    """One problem: the building, where things are, and what the map does not show."""

    width: int  # cells, outer walls included
    height: int
    walls: frozenset[Cell]  # outer and dividing walls, on the map
    furniture: frozenset[Cell]  # on the map
    boxes: frozenset[Cell]  # not on the map
    door: Cell  # the door cell in the dividing wall; closed (blocked) at the start
    approach: Cell  # the cell in front of the door on the start room's side
    beyond: Cell  # the cell behind the door
    start: tuple[float, float, float]  # x, y, heading (rad)
    key: Cell
    parcel: Cell
    drop: Cell

    @property
    def known(self) -> frozenset[Cell]:
        return self.walls | self.furniture


SETTINGS: Mapping[str, Setting] = {
    "step_budget": Setting(250, "movements a collector spends on one problem before drawing the next"),
    "unknown_obstacles": Setting(5, "boxes left in the rooms that are not on the map"),
    "known_obstacles": Setting(3, "pieces of furniture, on the map"),
    "on_route": Setting(0.8, "chance that a box is put on the straight line of a leg of the route"),
    "radius": Setting(0.2, "the courier's radius, cells"),
    "speed": Setting(0.1, "how far one primitive step forward or back goes, cells"),
    "turn_step": Setting(0.5, "how far one primitive step of a turn goes, degrees"),
    "touch_range": Setting(
        0.05, "how near to something its body must come for a touch sensor to fire, cells"
    ),
    "plan_margin": Setting(
        0.15, "room beyond the radius that a straight route keeps from map obstacles, cells"
    ),
}
_INT_SETTINGS = ("step_budget", "unknown_obstacles", "known_obstacles")

FAULTS: Mapping[str, str] = {
    "swap_turns": "TL and TR wired the wrong way round",
    "dead_bumper": "the front touch sensor reports nothing (the courier still cannot pass)",
    "forgetful_map": "WO clears the stale-map flag but writes nothing onto the map",
}


def resolve_settings(settings: Mapping[str, Any]) -> dict[str, Any]:
    """The defaults, overridden by `settings`; unknown names and values of the wrong kind are errors."""
    out: dict[str, Any] = {name: s.default for name, s in SETTINGS.items()}
    for name, value in settings.items():
        if name not in SETTINGS:
            raise SimulatorError(
                f"unknown courier setting {name!r}; the courier takes: {', '.join(SETTINGS)}"
            )
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SimulatorError(f"courier setting {name!r} must be a number, not {value!r}")
        if name in _INT_SETTINGS and (not isinstance(value, int) or value < 0):
            raise SimulatorError(f"courier setting {name!r} must be a whole number >= 0, not {value!r}")
        if name not in _INT_SETTINGS and name != "on_route" and not value > 0:
            raise SimulatorError(f"courier setting {name!r} must be positive, not {value!r}")
        out[name] = value
    if not 0.0 <= float(out["on_route"]) <= 1.0:
        raise SimulatorError(f"courier setting 'on_route' must lie in [0, 1], not {out['on_route']!r}")
    if not float(out["radius"]) < 0.4:
        raise SimulatorError("courier setting 'radius' must be under 0.4 cells, or the door is too narrow")
    return out


def _connected(free: set[Cell], start: Cell, goals: list[Cell]) -> bool:
    """Whether every goal cell is 4-connected to start through free cells."""
    seen = {start}
    todo = [start]
    while todo:
        x, y = todo.pop()
        for n in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
            if n in free and n not in seen:
                seen.add(n)
                todo.append(n)
    return all(g in seen for g in goals)


def _line_cells(a: Cell, b: Cell) -> list[Cell]:
    """The cells the straight line between two cell centres passes, ends excluded."""
    (ax, ay), (bx, by) = _centre(a), _centre(b)
    n = max(2, int(3 * math.hypot(bx - ax, by - ay)))
    cells: list[Cell] = []
    for k in range(1, n):
        c = _cell_of((ax + (bx - ax) * k / n, ay + (by - ay) * k / n))
        if c not in (a, b) and c not in cells:
            cells.append(c)
    return cells


def draw_layout(seed: int, settings: Mapping[str, Any]) -> Layout:
    """A problem from the seed alone: room sizes, door, furniture, boxes, start, key, parcel, drop."""
    rng = random.Random(seed)
    for _ in range(200):
        layout = _try_layout(rng, settings)
        if layout is not None:
            return layout
    raise SimulatorError(
        f"no layout with {settings['known_obstacles']} pieces of furniture and "
        f"{settings['unknown_obstacles']} boxes leaves the route open; ask for fewer"
    )


def _try_layout(rng: random.Random, settings: Mapping[str, Any]) -> Layout | None:
    wa, wb, h = rng.randint(4, 7), rng.randint(4, 7), rng.randint(4, 7)
    width, height = wa + wb + 3, h + 2
    wall_x = wa + 1
    door_y = rng.randint(1, h)
    walls = {(x, y) for x in range(width) for y in (0, height - 1)}
    walls |= {(x, y) for x in (0, width - 1) for y in range(height)}
    walls |= {(wall_x, y) for y in range(height)}
    door = (wall_x, door_y)
    walls.discard(door)
    room_a = [(x, y) for x in range(1, wall_x) for y in range(1, height - 1)]
    room_b = [(x, y) for x in range(wall_x + 1, width - 1) for y in range(1, height - 1)]
    approach, beyond = (wall_x - 1, door_y), (wall_x + 1, door_y)

    def far(c: Cell, others: list[Cell], least: float = 2.0) -> bool:
        return all(math.dist(c, o) >= least for o in others)

    start_cell = rng.choice(room_a)
    key = rng.choice([c for c in room_a if c != approach and far(c, [start_cell])])
    drop = rng.choice(
        [c for c in room_a if c != approach and c not in (start_cell, key) and far(c, [approach])]
    )
    parcel = rng.choice([c for c in room_b if c != beyond and far(c, [beyond])])
    reserved = {start_cell, key, drop, parcel, approach, beyond, door}
    free = set(room_a) | set(room_b) | {door}

    def place(count: int, legs: list[tuple[Cell, Cell]], on_route: float) -> set[Cell] | None:
        placed: set[Cell] = set()
        for _ in range(count):
            for _attempt in range(30):
                route = [c for c in _line_cells(*rng.choice(legs)) if c in free] if legs else []
                if route and rng.random() < on_route:
                    cell = rng.choice(route)
                else:
                    cell = rng.choice(room_a + room_b)
                if cell in reserved or cell in placed or cell not in free:
                    continue
                if _connected(free - placed - {cell}, start_cell, [key, approach, beyond, parcel, drop]):
                    placed.add(cell)
                    break
            else:
                return None
        return placed

    furniture = place(int(settings["known_obstacles"]), [], 0.0)
    if furniture is None:
        return None
    free -= furniture
    legs = [(start_cell, key), (key, approach), (beyond, parcel), (approach, drop)]
    boxes = place(int(settings["unknown_obstacles"]), legs, float(settings["on_route"]))
    if boxes is None:
        return None
    sx, sy = _centre(start_cell)
    start = (sx + rng.uniform(-0.2, 0.2), sy + rng.uniform(-0.2, 0.2), rng.uniform(-math.pi, math.pi))
    layout = Layout(
        width=width,
        height=height,
        walls=frozenset(walls),
        furniture=frozenset(furniture),
        boxes=frozenset(boxes),
        door=door,
        approach=approach,
        beyond=beyond,
        start=start,
        key=key,
        parcel=parcel,
        drop=drop,
    )
    return _mirrored(layout) if rng.random() < 0.5 else layout


def _mirrored(lay: Layout) -> Layout:
    """The same building seen from behind: the start room on the right."""
    w = lay.width

    def m(c: Cell) -> Cell:
        return (w - 1 - c[0], c[1])

    def ms(cells: frozenset[Cell]) -> frozenset[Cell]:
        return frozenset(m(c) for c in cells)

    x, y, h = lay.start
    return replace(
        lay,
        walls=ms(lay.walls),
        furniture=ms(lay.furniture),
        boxes=ms(lay.boxes),
        door=m(lay.door),
        approach=m(lay.approach),
        beyond=m(lay.beyond),
        start=(w - x, y, _wrap(math.pi - h)),
        key=m(lay.key),
        parcel=m(lay.parcel),
        drop=m(lay.drop),
    )


def _arrival_radius(spec: Spec) -> float:
    """Where the spec's target_distance reads "0": the arrival radius the courier hands over at."""
    names = spec.sensor_names
    q = spec.sensor("target_distance").quantization if "target_distance" in names else None
    if q is not None and q.kind == "bins" and q.labels and q.labels[0] == "0" and q.thresholds:
        return q.thresholds[0]
    if q is not None and q.kind == "sign":
        return q.deadband
    raise SimulatorError("the courier's spec needs sensor 'target_distance' with a lowest class '0'")


class Courier(StepRobot):
    """The courier robot (this module's docstring says what it does; examples/courier/README.md)."""

    NAME = "courier"
    SENSORS = (
        "prev_move",
        "tactile",
        "key_held",
        "door_open",
        "parcel_held",
        "delivered",
        "target_reachable",
        "map_updated",
        "target_angle",
        "target_distance",
    )
    ACTIONS = LOW_LEVEL + HIGH_LEVEL
    SETTINGS = SETTINGS
    FAULTS = FAULTS
    STEP_BUDGET = 250
    # A half turn takes 360 steps of 0.5 degrees; a turn that changes nothing (at the target,
    # where the angle always reads 0) gives up after this many.
    MAX_TICKS: ClassVar[int] = 400
    # A drive that gets nowhere for this many steps gives up at once (the motors stall).
    STALL_STEPS: ClassVar[int] = 5

    def __init__(self, spec: Spec, settings: Mapping[str, Any] | None = None):
        resolved = resolve_settings(settings or {})
        super().__init__(spec, resolved)
        extra = [n for n in spec.sensor_names if n not in self.SENSORS]
        unknown = [a for a in spec.action_names if a not in self.ACTIONS]
        if extra or unknown:
            parts = [f"sensor(s) {', '.join(extra)}"] if extra else []
            parts += [f"action(s) {', '.join(unknown)}"] if unknown else []
            raise SimulatorError(f"the courier has no {' and no '.join(parts)}")
        self._names = spec.sensor_names
        self.arrival = _arrival_radius(spec)
        self.radius = float(resolved["radius"])
        self._speed = float(resolved["speed"])
        self._turn = math.radians(float(resolved["turn_step"]))
        self._touch = self.radius + float(resolved["touch_range"])
        self._plan_clearance = self.radius + float(resolved["plan_margin"])
        self._layout: Layout | None = None

    # ---- problems ------------------------------------------------------------------------------

    def new_problem(self, seed: int) -> Layout:
        return draw_layout(seed, self.settings)

    def start(self, problem: Layout) -> dict[str, float]:
        self._layout = problem
        self.x, self.y, self.heading = problem.start
        self.key_held = self.door_open = self.parcel_held = self.delivered = False
        self.subgoal: Point | None = None
        self.written: set[Cell] = set()  # boxes WO wrote onto the map
        self._stalled = 0  # drive steps in a row that did not move the courier
        self.pending: set[Cell] = set()  # boxes touched and not yet written
        self._prev_move = 0
        self._code = 0
        self._stuck = False
        self._map_version = 0
        self._reach_memo: tuple[Point, int] | None = None
        self._reach_cache: tuple[tuple[float, float, Point, int, bool], bool] | None = None
        self._blocked_at: tuple[float, float, float, float] | None = None
        self.trajectory: list[tuple[float, float, float]] = [(self.x, self.y, self.heading)]
        self._update_contacts()
        return self.readings()

    @property
    def layout(self) -> Layout:
        if self._layout is None:
            raise SimulatorError("no problem set up: call reset(new_problem(seed)) first")
        return self._layout

    # ---- the world and the map -----------------------------------------------------------------

    def blocked(self, cell: Cell) -> bool:
        """What the body cannot enter: walls, furniture, boxes and the closed door."""
        lay = self.layout
        if cell == lay.door:
            return not self.door_open
        return cell in lay.walls or cell in lay.furniture or cell in lay.boxes

    def on_map(self, cell: Cell) -> bool:
        """What the map shows as blocked: walls, furniture, the written boxes and the closed door."""
        lay = self.layout
        if cell == lay.door:
            return not self.door_open
        return cell in lay.walls or cell in lay.furniture or cell in self.written

    @property
    def final_target(self) -> Point:
        lay = self.layout
        if not self.key_held:
            return _centre(lay.key)
        if not self.door_open:
            return _centre(lay.approach)
        if not self.parcel_held:
            return _centre(lay.parcel)
        return _centre(lay.drop)

    @property
    def target(self) -> Point:
        """The current target: the waypoint PP set, else the final target."""
        return self.subgoal if self.subgoal is not None else self.final_target

    def _near(self, x: float, y: float, reach: float) -> list[tuple[float, Cell]]:
        """(distance, cell) of every blocked cell within `reach` of the point."""
        out = []
        for i in range(math.floor(x - reach), math.floor(x + reach) + 1):
            for j in range(math.floor(y - reach), math.floor(y + reach) + 1):
                if self.blocked((i, j)):
                    d = _point_cell(x, y, (i, j))
                    if d < reach:
                        out.append((d, (i, j)))
        return out

    def clear(self, a: Point, b: Point, clearance: float) -> bool:
        """Whether the straight route a-b keeps `clearance` from everything on the map. A map
        obstacle nearer to a than that does not count when the route only leads away from it."""
        lo_x, hi_x = min(a[0], b[0]) - clearance, max(a[0], b[0]) + clearance
        lo_y, hi_y = min(a[1], b[1]) - clearance, max(a[1], b[1]) + clearance
        for i in range(math.floor(lo_x), math.floor(hi_x) + 1):
            for j in range(math.floor(lo_y), math.floor(hi_y) + 1):
                cell = (i, j)
                if not self.on_map(cell):
                    continue
                d = _segment_cell(a, b, cell)
                if d >= clearance:
                    continue
                here = _point_cell(a[0], a[1], cell)
                if here >= self.radius and d >= here - 1e-9:
                    continue  # the nearest point of the route to it is where the courier stands
                return False
        return True

    def _reachable(self, target: Point) -> bool:
        """The map test of target_reachable, with hysteresis: once judged reachable, a target
        stays so while the route keeps out of touch range (until the target or the map changes)."""
        memo = (target, self._map_version)
        held = self._reach_memo == memo
        key = (self.x, self.y, target, self._map_version, held)
        if self._reach_cache is not None and self._reach_cache[0] == key:
            return self._reach_cache[1]
        ok = self.clear((self.x, self.y), target, self._touch if held else self._plan_clearance)
        self._reach_memo = memo if ok else None
        self._reach_cache = (key, ok)
        return ok

    # ---- readings ------------------------------------------------------------------------------

    def readings(self) -> dict[str, float]:
        """Raw readings now: ints for the discrete sensors, floats (cells) for angle and distance."""
        tx, ty = self.target
        dx, dy = tx - self.x, ty - self.y
        d = math.hypot(dx, dy)
        theta = _wrap(math.atan2(dy, dx) - self.heading) if d > 0 else 0.0
        # The miss of the heading line (+ target to the left): driving forward keeps it, so a
        # drive that starts facing the target within the dead band arrives.
        angle = d * math.sin(theta) if abs(theta) < math.pi / 2 else math.copysign(d, theta)
        tactile = STUCK if self._stuck else self._code
        stale = 1 if self.pending else 0
        if stale or tactile != 0:
            reachable = 1
            self._reach_memo = None
        else:
            reachable = 0 if self._reachable((tx, ty)) else 1
        values: dict[str, float] = {
            "prev_move": self._prev_move,
            "tactile": tactile,
            "key_held": 0 if self.key_held else 1,
            "door_open": 0 if self.door_open else 1,
            "parcel_held": 0 if self.parcel_held else 1,
            "delivered": 0 if self.delivered else 1,
            "target_reachable": reachable,
            "map_updated": stale,
            "target_angle": float(angle),
            "target_distance": float(d),
        }
        return {name: values[name] for name in self._names}

    @property
    def stage_action(self) -> str:
        """The action that completes the stage the courier is in."""
        if not self.key_held:
            return "PK"
        if not self.door_open:
            return "OD"
        return "PU" if not self.parcel_held else "DL"

    def at_final_target(self) -> bool:
        tx, ty = self.final_target
        return self.subgoal is None and math.hypot(tx - self.x, ty - self.y) < self.arrival

    # ---- actions -------------------------------------------------------------------------------

    # StepRobot's movement, with two differences: a high-level action is one step, and a
    # drive that gets nowhere for STALL_STEPS steps ends then ("time"), not after MAX_TICKS.

    def max_ticks(self, action: str) -> int:
        return self.MAX_TICKS if action in LOW_LEVEL else 1

    def begin(self, action: str) -> None:
        if action not in self.ACTIONS or action not in self.spec.action_names:
            known = ", ".join(self.spec.action_names)
            raise SimulatorError(f"the courier's spec has no action {action!r}; it has {known}")
        self._stalled = 0

    def stuck(self, action: str) -> bool:
        return self._stalled >= self.STALL_STEPS

    def step(self, action: str) -> dict[str, float]:
        at = (self.x, self.y)
        if action in LOW_LEVEL:
            self._prev_move = _MOVE_CODE[action]
            if action in ("TL", "TR"):
                left = (action == "TL") != (self.fault == "swap_turns")
                self.heading = _wrap(self.heading + (self._turn if left else -self._turn))
                self._stuck = False
            else:
                self._translate(self._speed if action == "MF" else -self._speed)
            self._update_contacts()
            if self.subgoal is not None and math.dist((self.x, self.y), self.subgoal) < self.arrival:
                self.subgoal = None  # reached: the target is the final one again
        elif action == "WO":
            self._write_map()
        elif action == "PP":
            self._plan()
        else:
            self._stage_action(action)
        moved = (self.x, self.y) != at
        self._stalled = self._stalled + 1 if action in ("MF", "MB") and not moved else 0
        return self.readings()

    def _fits(self, x: float, y: float) -> bool:
        return not self._near(x, y, self.radius)

    def _translate(self, dist: float) -> None:
        """Move along the heading as far as the body fits, up to `dist`; pushing against what is
        already touched and getting nowhere reads as stuck."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        here = (self.x, self.y, self.heading, dist)
        if self._blocked_at == here:
            fraction = 0.0  # nothing moved since the last try: blocked as before
        elif self._fits(self.x + dist * c, self.y + dist * s):
            fraction = 1.0
        else:
            lo, hi = 0.0, 1.0
            for _ in range(12):
                mid = (lo + hi) / 2
                if self._fits(self.x + mid * dist * c, self.y + mid * dist * s):
                    lo = mid
                else:
                    hi = mid
            fraction = lo
        touching = bool(self._near(self.x, self.y, self._touch))  # felt or not
        if fraction > 0:
            self.x += fraction * dist * c
            self.y += fraction * dist * s
            self.trajectory.append((self.x, self.y, self.heading))
        self._blocked_at = here if fraction < 1e-6 else None
        if fraction >= 0.5:
            self._stuck = False
        elif touching:
            self._stuck = True

    def _update_contacts(self) -> None:
        """Read the touch sensors; a touched box not on the map makes the map stale."""
        felt: dict[int, tuple[float, Cell]] = {}
        for d, cell in self._near(self.x, self.y, self._touch):
            cx = min(max(self.x, cell[0]), cell[0] + 1)
            cy = min(max(self.y, cell[1]), cell[1] + 1)
            a = _wrap(math.atan2(cy - self.y, cx - self.x) - self.heading) if d > 0 else 0.0
            if abs(a) <= math.pi / 4:
                code = FRONT
            elif abs(a) >= 3 * math.pi / 4:
                code = REAR
            else:
                code = LEFT if a > 0 else RIGHT
            if code == FRONT and self.fault == "dead_bumper":
                continue  # never felt, so never noted
            if code not in felt or d < felt[code][0]:
                felt[code] = (d, cell)
            if not self.on_map(cell) and cell not in self.pending:
                self.pending.add(cell)
        if not felt:
            self._code = 0
            return
        if self._code not in felt:
            if self._code == 0:
                # A new touch: the straight route to the waypoint was not free after all.
                self.subgoal = None
            self._code = min(felt.items(), key=lambda kv: kv[1][0])[0]

    def _write_map(self) -> None:
        if not self.pending:
            return
        if self.fault != "forgetful_map":
            self.written |= self.pending
            self._map_version += 1
        self.pending.clear()

    def path(self, start: Cell, goal: Cell) -> list[Cell] | None:
        """A* on the map over 8-neighbours (no corner cutting); start and goal included."""
        if self.on_map(goal):
            return None
        frontier: list[tuple[float, float, Cell]] = [(math.dist(start, goal), 0.0, start)]
        came: dict[Cell, Cell | None] = {start: None}
        cost = {start: 0.0}
        while frontier:
            _, g, cell = heapq.heappop(frontier)
            if cell == goal:
                out = [cell]
                while (prev := came[out[-1]]) is not None:
                    out.append(prev)
                return out[::-1]
            if g > cost[cell]:
                continue
            x, y = cell
            for dx, dy, w in _STEPS:
                n = (x + dx, y + dy)
                if self.on_map(n) or (dx and dy and (self.on_map((x + dx, y)) or self.on_map((x, y + dy)))):
                    continue
                ng = g + w
                if ng < cost.get(n, math.inf):
                    cost[n] = ng
                    came[n] = cell
                    heapq.heappush(frontier, (ng + math.dist(n, goal), ng, n))
        return None

    def _plan(self) -> None:
        """PP: with the map current and nothing touched, when the current target is not reachable
        in a straight line, set as current target the farthest waypoint of a path on the map
        that is (the final target itself when that is)."""
        if self.pending or self._code != 0 or self._stuck:
            return
        if self._reachable(self.target):
            return
        final = self.final_target
        here = (self.x, self.y)
        cells = self.path(_cell_of(here), _cell_of(final))
        if cells is None:
            return
        points = [_centre(c) for c in cells[:-1]] + [final]
        for clearance in (self._plan_clearance, self._touch):
            for point in reversed(points):
                if point != final and math.dist(point, here) < self.arrival + 0.1:
                    continue  # a waypoint reached at once would read as arrival
                if self.clear(here, point, clearance):
                    self.subgoal = None if point == final else point
                    self._reach_memo = (point, self._map_version)
                    self._reach_cache = None
                    return

    def _stage_action(self, action: str) -> None:
        """PK, OD, PU, DL: each works at its final target, in its stage."""
        if not self.at_final_target():
            return
        if action == "PK" and not self.key_held:
            self.key_held = True
        elif action == "OD" and self.key_held and not self.door_open:
            self.door_open = True
            self._map_version += 1
        elif action == "PU" and self.door_open and not self.parcel_held:
            self.parcel_held = True
        elif action == "DL" and self.parcel_held and not self.delivered:
            self.delivered = True
        else:
            return
        self._reach_memo = None

    # ---- the scripted reference ----------------------------------------------------------------

    def reference(self) -> Policy:
        """A hand-written priority policy that looks at the true state: the stage action at the
        final target, then write the map, back off a touch, plan, turn to the target, drive."""
        q = self.spec.sensor("target_angle").quantization if "target_angle" in self._names else None
        band = q.deadband if q is not None and q.kind == "sign" else 0.1

        def policy(readings: Mapping[str, float]) -> str | None:
            if self.delivered:
                return None
            if self.at_final_target():
                return self.stage_action
            if self.pending:
                return "WO"
            if self._code != 0 or self._stuck:
                return self._back_off()
            if readings["target_reachable"] == 1:
                return "PP"
            angle = readings["target_angle"]
            return "TL" if angle > band else "TR" if angle < -band else "MF"

        return policy

    def _back_off(self) -> str:
        """Drive away from the nearest touched thing, or turn until it is ahead or behind."""
        near = self._near(self.x, self.y, self._touch + 0.05)
        if not near:
            return "MB"
        _, cell = min(near)
        cx = min(max(self.x, cell[0]), cell[0] + 1)
        cy = min(max(self.y, cell[1]), cell[1] + 1)
        ahead = (cx - self.x) * math.cos(self.heading) + (cy - self.y) * math.sin(self.heading)
        span = math.hypot(cx - self.x, cy - self.y)
        if ahead > 0.3 * span:
            return "MB"
        if ahead < -0.3 * span:
            return "MF"
        side = -(cx - self.x) * math.sin(self.heading) + (cy - self.y) * math.cos(self.heading)
        return "TL" if side > 0 else "TR"  # bring a side touch round to the front, then back off

    # ---- a picture, for debugging and docs -----------------------------------------------------

    def picture(self) -> str:
        """The building as text: # wall or furniture, b box (B once written), D closed door,
        k key, p parcel, d drop, @ the courier, + its current target."""
        lay = self.layout
        rows = []
        here = _cell_of((self.x, self.y))
        goal = _cell_of(self.target)
        for y in range(lay.height - 1, -1, -1):
            row = ""
            for x in range(lay.width):
                c = (x, y)
                if c == here:
                    ch = "@"
                elif c in lay.known:
                    ch = "#"
                elif c in lay.boxes:
                    ch = "B" if c in self.written else "b"
                elif c == lay.door:
                    ch = "." if self.door_open else "D"
                elif c == goal:
                    ch = "+"
                elif c == lay.key and not self.key_held:
                    ch = "k"
                elif c == lay.parcel and not self.parcel_held:
                    ch = "p"
                elif c == lay.drop:
                    ch = "d"
                else:
                    ch = "."
                row += ch
            rows.append(row)
        return "\n".join(rows)
