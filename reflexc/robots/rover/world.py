"""The rover's world: the `Problem` description, random problem generation, and its pymunk physics."""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from typing import Iterable, Sequence

import pymunk

from reflexc.errors import SimulatorError
from reflexc.robots.rover.planner import Obstacle, Planner, Point, segment_clear

# The rover body (Sec. 3.1, Fig. 4): a 0.30 m x 0.20 m rectangle, x forward, y to the left.
ROVER_LENGTH = 0.30
ROVER_WIDTH = 0.20
HALF_LENGTH = ROVER_LENGTH / 2
HALF_WIDTH = ROVER_WIDTH / 2
HALF_DIAGONAL = math.hypot(HALF_LENGTH, HALF_WIDTH)  # what a straight move must keep clear on the map

# The setters behind `body.velocity = v` and `body.angular_velocity = w`, called directly: a
# pymunk Body routes every attribute assignment through a Python __setattr__ first, which cost
# more than the step's contact solving when nothing touches.
_SET_VELOCITY = pymunk.Body.velocity.fset  # type: ignore[attr-defined]
_SET_ANGULAR_VELOCITY = pymunk.Body.angular_velocity.fset  # type: ignore[attr-defined]
# And pymunk's C library, called as its Space.step and Body.position/angle call it, without the
# Python around them (Space.step's bookkeeping of shapes added or removed during a step and of
# post-step callbacks, of which this space has none; the Vec2d a position read builds). None
# where this pymunk keeps it elsewhere: then the public calls are used.
try:
    from pymunk.space import lib as _chipmunk
except ImportError:  # pragma: no cover - depends on the pymunk release
    _chipmunk = None

_ROUNDING = 1e-9  # how far pymunk's distances may differ from the map geometry's, with room to spare
_ROVER_GROUP = 1  # pymunk filter group: the rover's own shapes never query each other
_WALL_THICKNESS = 0.1


@dataclass(frozen=True)
class Problem:
    """One problem (the paper's "setting"): the field, the rover's start, the ball, the goal, the obstacles.

    `known` obstacles are on the rover's map; `unknown` ones (and the walls) are not.
    """

    field: float
    start: tuple[float, float, float]  # x, y, heading (radians, 0 = +x, counter-clockwise)
    ball: Point
    goal: Point
    known: tuple[Obstacle, ...] = ()
    unknown: tuple[Obstacle, ...] = ()
    seed: int | None = None

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        return self.known + self.unknown


def rover_bounds(field_size: float, extra: float = 0.0) -> tuple[float, float, float, float]:
    """Where the rover's centre may be so that it can turn in place without touching a wall."""
    r = HALF_DIAGONAL + extra
    return (r, r, field_size - r, field_size - r)


# ---- random problems ---------------------------------------------------------------------------


@dataclass(frozen=True)
class GenerationParams:
    field: float = 3.0
    known_obstacles: int = 2
    unknown_obstacles: int = 2
    on_route: float = 0.8  # probability an obstacle is centred near the straight route
    min_leg: float = 1.2  # least straight distance start -> ball and ball -> goal
    plan_margin: float = 0.05
    arrival: float = 0.15
    obstacle_scale: float = 1.0  # the "big_obstacles" fault draws larger ones


def _random_obstacle(rng: random.Random, cx: float, cy: float, scale: float = 1.0) -> Obstacle:
    """A circle or a convex polygon a few tenths of a metre across (times `scale`), centred at (cx, cy)."""
    if rng.random() < 0.4:
        return Obstacle.circle(cx, cy, scale * rng.uniform(0.12, 0.25))
    # A cyclic polygon (all vertices on one circle) is convex whatever the angles are.
    n = rng.randint(3, 6)
    r = scale * rng.uniform(0.15, 0.32)
    gaps = [rng.uniform(0.5, 1.0) for _ in range(n)]
    total = sum(gaps)
    a = rng.uniform(0, 2 * math.pi)
    pts = []
    for g in gaps:
        pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
        a += 2 * math.pi * g / total
    return Obstacle.polygon(pts)


def _gap(a: Obstacle, b: Obstacle) -> float:
    """A lower bound of the distance between two shapes (exact enough for spacing them)."""
    if a.kind == "circle" and b.kind == "circle":
        return math.dist(a.centre, b.centre) - a.radius - b.radius
    pts = b.points if b.kind != "circle" else ()
    d = min((a.point_distance(p) for p in pts), default=math.inf)
    pa = a.points if a.kind != "circle" else ()
    d = min(d, min((b.point_distance(p) for p in pa), default=math.inf))
    if a.kind == "circle":
        d = min(d, b.point_distance(a.centre) - a.radius)
    if b.kind == "circle":
        d = min(d, a.point_distance(b.centre) - b.radius)
    return d


# The spacing tests below ask a bounding circle first, and take its answer only when it clears
# the threshold by this much: the shapes' computed distances differ from the distances the
# circles bound by rounding alone (some 1e-15 m), so the answer is the exact test's.
_SPACING_ROOM = 1e-9


def _within(obs: Obstacle, p: Point, d: float) -> bool:
    """obs.point_distance(p) <= d. The shape lies inside its bounding circle, so a point farther
    than d beyond the circle is farther than d from the shape."""
    if math.hypot(p[0] - obs.centre[0], p[1] - obs.centre[1]) - obs.bound > d + _SPACING_ROOM:
        return False
    return obs.point_distance(p) <= d


def _too_near(a: Obstacle, b: Obstacle, d: float) -> bool:
    """_gap(a, b) < d. Every distance _gap takes the least of is at least the gap between the
    bounding circles, so circles farther than d apart answer no."""
    if math.dist(a.centre, b.centre) - a.bound - b.bound > d + _SPACING_ROOM:
        return False
    return _gap(a, b) < d


def solvable(problem: Problem, margin: float = 0.05, arrival: float = 0.15) -> bool:
    """True when a planner that sees every obstacle and the walls finds start -> ball -> goal."""
    planner = Planner(problem.obstacles, HALF_DIAGONAL, margin, rover_bounds(problem.field), arrival)
    start = (problem.start[0], problem.start[1])
    return planner.reaches((start, problem.ball, problem.goal))


def generate_problem(seed: int, params: GenerationParams = GenerationParams()) -> Problem:
    """A random, solvable problem from `seed`, biased to be hard.

    Rover, ball and goal are placed with legs of at least `min_leg`; each obstacle is, with
    probability `on_route`, centred near a random point of a straight leg (the first unknown
    obstacle on the start -> ball leg, the second on ball -> goal, known ones on either), so
    neither the ball nor the goal is usually reachable in a straight line. Drafts that are not
    solvable by a planner seeing everything are drawn again from the same generator.
    """
    rng = random.Random(seed)
    f = params.field
    lo, hi = HALF_DIAGONAL + 0.15, f - HALF_DIAGONAL - 0.15
    if hi - lo < params.min_leg:
        raise SimulatorError(
            f"field {f} m is too small for the rover (need more than {2 * lo + params.min_leg} m)"
        )
    for _ in range(2000):
        start = (rng.uniform(lo, hi), rng.uniform(lo, hi), rng.uniform(-math.pi, math.pi))
        s = (start[0], start[1])
        ball = (rng.uniform(lo, hi), rng.uniform(lo, hi))
        goal = (rng.uniform(lo, hi), rng.uniform(lo, hi))
        if math.dist(s, ball) < params.min_leg or math.dist(ball, goal) < params.min_leg:
            continue
        legs = [(s, ball), (ball, goal)]
        placed: list[Obstacle] = []
        ok = True
        n_known, n_unknown = params.known_obstacles, params.unknown_obstacles
        for i in range(n_known + n_unknown):
            obs = _place(rng, params, legs, i - n_known if i >= n_known else None, placed, (s, ball, goal))
            if obs is None:
                ok = False
                break
            placed.append(obs)
        if not ok:
            continue
        problem = Problem(f, start, ball, goal, tuple(placed[:n_known]), tuple(placed[n_known:]), seed)
        if solvable(problem, params.plan_margin, params.arrival):
            return problem
    raise SimulatorError(
        f"could not generate a solvable problem for seed {seed} with {params.known_obstacles} known and "
        f"{params.unknown_obstacles} unknown obstacles in a {f} m field"
    )


def _place(
    rng: random.Random,
    params: GenerationParams,
    legs: Sequence[tuple[Point, Point]],
    unknown_index: int | None,
    placed: Sequence[Obstacle],
    keep_clear: Sequence[Point],
) -> Obstacle | None:
    f = params.field
    for _ in range(50):
        if rng.random() < params.on_route:
            if unknown_index is not None and unknown_index < len(legs):
                a, b = legs[unknown_index]
            else:
                a, b = legs[rng.randrange(len(legs))]
            t = rng.uniform(0.3, 0.7)
            off = rng.uniform(-0.08, 0.08)
            dx, dy = b[0] - a[0], b[1] - a[1]
            n = math.hypot(dx, dy)
            cx = a[0] + t * dx - dy / n * off
            cy = a[1] + t * dy + dx / n * off
        else:
            cx, cy = rng.uniform(0.3, f - 0.3), rng.uniform(0.3, f - 0.3)
        obs = _random_obstacle(rng, cx, cy, params.obstacle_scale)
        if obs.bound > min(cx, cy, f - cx, f - cy):
            continue  # stays inside the walls
        # Start, ball and goal keep room for the rover to turn there.
        if any(_within(obs, p, HALF_DIAGONAL + params.plan_margin + 0.02) for p in keep_clear):
            continue
        if any(_too_near(obs, other, 0.05) for other in placed):
            continue
        return obs
    return None


def route_blocked(a: Point, b: Point, obstacles: Iterable[Obstacle]) -> bool:
    """Whether the rover (as its turning circle) cannot drive straight from a to b past these obstacles."""
    return not segment_clear(tuple(obstacles), a, b, HALF_DIAGONAL)


def hardness(problems: Sequence[Problem]) -> dict[str, float]:
    """Fractions of problems that are hard the paper's way (see docs/guides/simulator.md).

    - ball_blocked: the ball is not straight-line reachable from the start (all obstacles).
    - goal_blocked: the goal is not straight-line reachable from the ball (all obstacles).
    - ball_blocked_on_map / goal_blocked_on_map: the same on the rover's map (known only).
    - unknown_on_route: an unknown obstacle blocks one of the two straight legs.
    - both_blocked: ball_blocked and goal_blocked.
    """
    counts = dict.fromkeys(
        (
            "ball_blocked",
            "goal_blocked",
            "both_blocked",
            "ball_blocked_on_map",
            "goal_blocked_on_map",
            "unknown_on_route",
        ),
        0,
    )
    for p in problems:
        s = (p.start[0], p.start[1])
        bb = route_blocked(s, p.ball, p.obstacles)
        gb = route_blocked(p.ball, p.goal, p.obstacles)
        counts["ball_blocked"] += bb
        counts["goal_blocked"] += gb
        counts["both_blocked"] += bb and gb
        counts["ball_blocked_on_map"] += route_blocked(s, p.ball, p.known)
        counts["goal_blocked_on_map"] += route_blocked(p.ball, p.goal, p.known)
        counts["unknown_on_route"] += route_blocked(s, p.ball, p.unknown) or route_blocked(
            p.ball, p.goal, p.unknown
        )
    n = max(len(problems), 1)
    return {k: v / n for k, v in counts.items()}


def measure_hardness(seeds: Iterable[int], params: GenerationParams = GenerationParams()) -> dict[str, float]:
    """`hardness` over the problems generated from `seeds`."""
    return hardness([generate_problem(s, params) for s in seeds])


# ---- physics -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Contact:
    """One touch: where on the obstacle (world frame), the normal from rover to obstacle, what was touched."""

    point: Point
    normal: Point
    what: str  # "known", "unknown" or "wall"
    index: int  # obstacle index in problem.known / problem.unknown; wall 0-3


class Physics:
    """The pymunk space of one problem: static obstacles and walls, the rover as a dynamic body.

    The rover is driven by setting its velocity and angular velocity before every step
    (a caterpillar drive does not coast), so the solver's contact impulses are what stop it.
    Ball and goal are points and have no shape.
    """

    def __init__(self, problem: Problem, touch_range: float, rotate_margin: float):
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        # pymunk's default slop (0.1) is meant for pixels; in metres it would let the rover sink 10 cm.
        space.collision_slop = 0.0005
        space.iterations = 20
        self.space = space
        self._what: dict[pymunk.Shape, tuple[str, int]] = {}
        body = space.static_body
        for kind, group in (("known", problem.known), ("unknown", problem.unknown)):
            for i, obs in enumerate(group):
                shape: pymunk.Shape
                if obs.kind == "circle":
                    shape = pymunk.Circle(body, obs.radius, obs.points[0])
                else:
                    shape = pymunk.Poly(body, list(obs.points))
                shape.friction = 0.5
                space.add(shape)
                self._what[shape] = (kind, i)
        f, t = problem.field, _WALL_THICKNESS
        walls = [
            [(-t, -t), (f + t, -t), (f + t, 0), (-t, 0)],
            [(f, -t), (f + t, -t), (f + t, f + t), (f, f + t)],
            [(-t, f), (f + t, f), (f + t, f + t), (-t, f + t)],
            [(-t, -t), (0, -t), (0, f + t), (-t, f + t)],
        ]
        for i, pts in enumerate(walls):
            wall = pymunk.Poly(body, pts)
            wall.friction = 0.5
            space.add(wall)
            self._what[wall] = ("wall", i)
        mass = 5.0
        self.rover = pymunk.Body(mass, pymunk.moment_for_box(mass, (ROVER_LENGTH, ROVER_WIDTH)))
        x, y, h = problem.start
        self.rover.position = (x, y)
        self.rover.angle = h
        hull = pymunk.Poly.create_box(self.rover, (ROVER_LENGTH, ROVER_WIDTH))
        hull.friction = 0.5
        hull.filter = pymunk.ShapeFilter(group=_ROVER_GROUP)
        space.add(self.rover, hull)
        # The touch sensors: the hull grown by `touch_range`, never added to the space, only queried.
        self._feeler = pymunk.Poly(self.rover, hull.get_vertices(), radius=touch_range)
        self._feeler.filter = pymunk.ShapeFilter(group=_ROVER_GROUP)
        self._own = pymunk.ShapeFilter(group=_ROVER_GROUP)
        self._turn_radius = HALF_DIAGONAL + rotate_margin
        # Most ticks find nothing near: where no shape comes within `room` of the rover's centre
        # (the feeler lies within HALF_DIAGONAL + touch_range of it; a centimetre to spare),
        # contacts() and rotate_free() need no query. Each obstacle lies within its bound of its centre.
        room = max(HALF_DIAGONAL + touch_range, self._turn_radius) + 0.01
        self._open = (room, room, f - room, f - room)
        self._near = tuple(
            (obs.centre[0], obs.centre[1], (obs.bound + room) ** 2) for obs in problem.obstacles
        )
        self._near_at: tuple[tuple[float, float] | None, bool] = (None, False)
        self._obstacles = problem.obstacles
        self._field = f
        self._c_space = self._c_body = None
        if _chipmunk is not None and not space.threaded:
            c_space, c_body = getattr(space, "_space", None), getattr(self.rover, "_body", None)
            if c_space is not None and c_body is not None:
                self._c_space, self._c_body = c_space, c_body
        # rotate_free's answer at the last position it was asked about: the space's other shapes
        # are static, so the same position gives the same answer (a turn in place keeps it).
        self._free_at: tuple[tuple[float, float] | None, bool] = (None, False)
        # The pose as the last step left it, read from pymunk once: a tick asks for it from the
        # stop test, the touch sensors and rotate_free. Only step() moves the rover.
        self._pose = self._read_pose()

    def _read_pose(self) -> tuple[float, float, float]:
        if self._c_body is not None:
            p = _chipmunk.cpBodyGetPosition(self._c_body)
            return (float(p.x), float(p.y), float(_chipmunk.cpBodyGetAngle(self._c_body)))
        q = self.rover.position
        return (float(q.x), float(q.y), float(self.rover.angle))

    @property
    def pose(self) -> tuple[float, float, float]:
        return self._pose

    def step(self, speed: float, turn: float, dt: float) -> tuple[float, float, float]:
        """One tick with the tracks commanded to `speed` (m/s, forward +) and `turn` (rad/s, left +);
        the pose it leaves."""
        h = self._pose[2]
        velocity = (speed * math.cos(h), speed * math.sin(h))
        body = self._c_body
        if body is not None:  # what the Body setters, Space.step and the Body getters call
            _chipmunk.cpBodySetVelocity(body, velocity)
            _chipmunk.cpBodySetAngularVelocity(body, turn)
            _chipmunk.cpSpaceStep(self._c_space, dt)
            p = _chipmunk.cpBodyGetPosition(body)
            pose = (float(p.x), float(p.y), float(_chipmunk.cpBodyGetAngle(body)))
        else:
            _SET_VELOCITY(self.rover, velocity)
            _SET_ANGULAR_VELOCITY(self.rover, turn)
            self.space.step(dt)
            pose = self._read_pose()
        self._pose = pose
        return pose

    def stop(self) -> None:
        self.rover.velocity = (0.0, 0.0)
        self.rover.angular_velocity = 0.0

    def nothing_near(self) -> bool:
        """Whether no shape comes within `room` of the rover's centre (a turn in place keeps the answer)."""
        x, y, _ = self._pose
        at, alone = self._near_at
        if at is None or x != at[0] or y != at[1]:
            x0, y0, x1, y1 = self._open
            alone = x0 < x < x1 and y0 < y < y1
            if alone:
                for cx, cy, reach2 in self._near:
                    dx, dy = x - cx, y - cy
                    if dx * dx + dy * dy <= reach2:
                        alone = False
                        break
            self._near_at = ((x, y), alone)
        return alone

    def contacts(self) -> list[Contact]:
        if self.nothing_near():
            return []
        out = []
        for info in self.space.shape_query(self._feeler):
            what, index = self._what[info.shape]
            cps = info.contact_point_set
            if not cps.points:
                continue
            # Face against face gives two points (the ends of the overlap): take their middle.
            qx = sum(float(pt.point_b.x) for pt in cps.points) / len(cps.points)
            qy = sum(float(pt.point_b.y) for pt in cps.points) / len(cps.points)
            out.append(Contact((qx, qy), (float(cps.normal.x), float(cps.normal.y)), what, index))
        return out

    def rotate_free(self) -> bool:
        """No obstacle or wall within the rover's half-diagonal (plus margin) of its centre."""
        x, y, _ = self._pose
        at, free = self._free_at
        if at is None or x != at[0] or y != at[1]:
            if self.nothing_near():
                free = True
            else:
                decided = self._free_by_geometry(x, y)
                if decided is None:
                    decided = not self.space.point_query((x, y), self._turn_radius, self._own)
                free = decided
            self._free_at = ((x, y), free)
        return free

    def _free_by_geometry(self, x: float, y: float) -> bool | None:
        """rotate_free from the shapes' own geometry where it decides with room for rounding, else None.

        pymunk counts a shape within the turn radius when its distance is less than that; the
        shapes are the problem's obstacles and the walls just outside the field. A distance
        within `_ROUNDING` of the radius is left to pymunk's own arithmetic.
        """
        lo, hi = self._turn_radius - _ROUNDING, self._turn_radius + _ROUNDING
        f = self._field
        ambiguous = False
        for d in (x, y, f - x, f - y):  # the walls (inside a wall the distance is negative)
            if d < lo:
                return False
            ambiguous |= d <= hi
        p = (x, y)
        for obs in self._obstacles:
            cx, cy = obs.centre
            if math.hypot(x - cx, y - cy) - obs.bound > hi:
                continue
            d = obs.point_distance(p)
            if d < lo:
                return False
            ambiguous |= d <= hi
        return None if ambiguous else True
