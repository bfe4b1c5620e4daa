"""Map geometry and path planning: obstacle shapes, straight-line clearance, tangent graph, potential step.

The rover's map is a list of `Obstacle` shapes (known obstacles plus the touch marks WO wrote).
Everything here is pure geometry on that list: it knows nothing of pymunk or of sensors, so the
simulator's `target_reachable` reading and PP's choice of subgoal use the very same clearance
test (`segment_clear`), which is what makes "PP makes target_reachable 0" hold by construction.
The simulator plans with the clearance the rover needs and falls back to its turning circle
only where the map leaves no wider way (docs/guides/simulator.md); both are `Planner`s here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import networkx as nx
import numpy as np

Point = tuple[float, float]

CIRCLE = "circle"
POLYGON = "polygon"

# Graph edges must clear the test by this much more than the scalar test asks for, so that an
# edge the vectorized build accepts is never refused by `segment_clear` through rounding.
_EDGE_SLACK = 1e-7
# A segment that starts too near an obstacle may still leave it: it is clear when it comes no
# nearer than it starts (up to this tolerance; the vectorized test uses the tighter one).
_AWAY_TOL = 1e-9
_AWAY_TOL_GRAPH = 1e-10


@dataclass(frozen=True)
class Obstacle:
    """A circle (points = (centre,), radius) or a convex polygon (points = vertices, counter-clockwise)."""

    kind: str
    points: tuple[Point, ...]
    radius: float = 0.0
    # Derived once: segment_clear runs every tick and starts with a bounding-circle test.
    centre: Point = field(init=False, compare=False, repr=False)
    bound: float = field(init=False, compare=False, repr=False)
    edges: tuple[tuple[Point, Point], ...] = field(init=False, compare=False, repr=False)  # a polygon's
    # A polygon's edges c -> d as (cx, cy, dx, dy, dx - cx, dy - cy, |d - c|^2): what the distance
    # helpers compute from an edge first, computed once (the same operations, so the same bits).
    terms: tuple[tuple[float, float, float, float, float, float, float], ...] = field(
        init=False, compare=False, repr=False
    )

    def __post_init__(self) -> None:
        if self.kind == CIRCLE:
            centre, bound = self.points[0], self.radius
        elif self.kind == POLYGON:
            n = len(self.points)
            centre = (sum(p[0] for p in self.points) / n, sum(p[1] for p in self.points) / n)
            bound = max(math.hypot(x - centre[0], y - centre[1]) for x, y in self.points)
        else:
            raise ValueError(f"unknown obstacle kind {self.kind!r}")
        object.__setattr__(self, "centre", centre)
        object.__setattr__(self, "bound", bound)
        edges = tuple(_edges(self.points)) if self.kind == POLYGON else ()
        object.__setattr__(self, "edges", edges)
        terms = []
        for (cx, cy), (dx, dy) in edges:
            ex, ey = dx - cx, dy - cy
            terms.append((cx, cy, dx, dy, ex, ey, ex * ex + ey * ey))
        object.__setattr__(self, "terms", tuple(terms))

    @staticmethod
    def circle(x: float, y: float, r: float) -> Obstacle:
        return Obstacle(CIRCLE, ((float(x), float(y)),), float(r))

    @staticmethod
    def polygon(vertices: Sequence[Point]) -> Obstacle:
        pts = [(float(x), float(y)) for x, y in vertices]
        if len(pts) < 3:
            raise ValueError("a polygon needs at least three vertices")
        area2 = sum(
            pts[i][0] * pts[(i + 1) % len(pts)][1] - pts[(i + 1) % len(pts)][0] * pts[i][1]
            for i in range(len(pts))
        )
        if area2 < 0:  # the clearance tests assume counter-clockwise order
            pts.reverse()
        return Obstacle(POLYGON, tuple(pts), 0.0)

    def point_distance(self, p: Point) -> float:
        """Distance from p to the shape; 0 inside."""
        if self.kind == CIRCLE:
            c = self.points[0]
            return max(0.0, math.hypot(p[0] - c[0], p[1] - c[1]) - self.radius)
        return _polygon_point_distance(self.terms, p)

    def segment_distance(self, a: Point, b: Point) -> float:
        """Distance from the segment ab to the shape; 0 when they meet."""
        if self.kind == CIRCLE:
            return max(0.0, _point_segment(self.points[0], a, b) - self.radius)
        return _polygon_segment_distance(self.terms, a, b)

    def nearest_point(self, p: Point) -> Point:
        """The point of the shape's boundary nearest to p (p itself when p is inside a polygon)."""
        if self.kind == CIRCLE:
            (cx, cy), r = self.points[0], self.radius
            dx, dy = p[0] - cx, p[1] - cy
            n = math.hypot(dx, dy) or 1.0
            return (cx + dx / n * r, cy + dy / n * r)
        if _inside_edges(self.edges, p):
            return p
        best, best_d = p, math.inf
        for a, b in self.edges:
            q = _project(p, a, b)
            d = math.hypot(p[0] - q[0], p[1] - q[1])
            if d < best_d:
                best, best_d = q, d
        return best


def _edges(pts: Sequence[Point]) -> list[tuple[Point, Point]]:
    return [(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))]


def _inside_edges(edges: Sequence[tuple[Point, Point]], p: Point) -> bool:
    """Whether p is inside the convex polygon of these (counter-clockwise) edges, or on one."""
    px, py = p
    for (ax, ay), (bx, by) in edges:
        if (bx - ax) * (py - ay) - (by - ay) * (px - ax) < 0:
            return False
    return True


# The polygon distances run every tick (target_reachable): _inside_edges, _point_segment and
# _segments_cross written out on an edge's precomputed terms, the same operations in the same
# order (min(1.0, v) is `v if v < 1.0 else 1.0` and max(0.0, v) `v if v > 0.0 else 0.0`).
# test_speed.py holds them to the helpers bit for bit.

_Terms = Sequence[tuple[float, float, float, float, float, float, float]]


def _polygon_point_distance(terms: _Terms, p: Point) -> float:
    """A polygon's point_distance: 0 inside, else the least _point_segment(p, c, d) over its edges."""
    px, py = p
    for cx, cy, _, _, ex, ey, _ in terms:
        if ex * (py - cy) - ey * (px - cx) < 0:
            break
    else:
        return 0.0
    best = math.inf
    hypot = math.hypot
    for cx, cy, _, _, ex, ey, en2 in terms:
        if en2 == 0:
            t = 0.0
        else:
            t = ((px - cx) * ex + (py - cy) * ey) / en2
            t = t if t < 1.0 else 1.0
            t = t if t > 0.0 else 0.0
        d = hypot(px - (cx + t * ex), py - (cy + t * ey))
        if d < best:
            best = d
    return best


def _polygon_segment_distance(terms: _Terms, a: Point, b: Point) -> float:
    """A polygon's segment_distance: 0 when ab meets it, else the least of the edge-end distances."""
    ax, ay = a
    bx, by = b
    for cx, cy, _, _, ex, ey, _ in terms:
        if ex * (ay - cy) - ey * (ax - cx) < 0:
            break
    else:
        return 0.0  # a inside
    for cx, cy, _, _, ex, ey, _ in terms:
        if ex * (by - cy) - ey * (bx - cx) < 0:
            break
    else:
        return 0.0  # b inside
    abx, aby = bx - ax, by - ay
    ab2 = abx * abx + aby * aby
    hypot = math.hypot
    best = math.inf
    for cx, cy, dx, dy, ex, ey, en2 in terms:
        o1 = abx * (cy - ay) - aby * (cx - ax)
        o2 = abx * (dy - ay) - aby * (dx - ax)
        o3 = ex * (ay - cy) - ey * (ax - cx)
        o4 = ex * (by - cy) - ey * (bx - cx)
        if (o1 * o2 <= 0) and (o3 * o4 <= 0) and not (o1 == o2 == 0):
            return 0.0
        # _point_segment(c, a, b)
        if ab2 == 0:
            t = 0.0
        else:
            t = ((cx - ax) * abx + (cy - ay) * aby) / ab2
            t = t if t < 1.0 else 1.0
            t = t if t > 0.0 else 0.0
        d = hypot(cx - (ax + t * abx), cy - (ay + t * aby))
        if d < best:
            best = d
        # _point_segment(a, c, d) and _point_segment(b, c, d)
        if en2 == 0:
            t = u = 0.0
        else:
            t = ((ax - cx) * ex + (ay - cy) * ey) / en2
            t = t if t < 1.0 else 1.0
            t = t if t > 0.0 else 0.0
            u = ((bx - cx) * ex + (by - cy) * ey) / en2
            u = u if u < 1.0 else 1.0
            u = u if u > 0.0 else 0.0
        d = hypot(ax - (cx + t * ex), ay - (cy + t * ey))
        if d < best:
            best = d
        d = hypot(bx - (cx + u * ex), by - (cy + u * ey))
        if d < best:
            best = d
    return best


def _project(p: Point, a: Point, b: Point) -> Point:
    dx, dy = b[0] - a[0], b[1] - a[1]
    n2 = dx * dx + dy * dy
    t = 0.0 if n2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / n2))
    return (a[0] + t * dx, a[1] + t * dy)


def _point_segment(p: Point, a: Point, b: Point) -> float:
    q = _project(p, a, b)
    return math.hypot(p[0] - q[0], p[1] - q[1])


def _segments_cross(a: Point, b: Point, c: Point, d: Point) -> bool:
    def orient(p: Point, q: Point, r: Point) -> float:
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    return (o1 * o2 <= 0) and (o3 * o4 <= 0) and not (o1 == o2 == 0)


def segment_clear(
    obstacles: Sequence[Obstacle], a: Point, b: Point, clearance: float, slack: float = 0.0
) -> bool:
    """True when a body of radius `clearance` can move straight from a to b past every obstacle.

    The segment must keep more than `clearance` from each obstacle, except that from a start
    already nearer than that it may move away: it then must come no nearer than it starts.
    Without that exception a rover that has just touched an obstacle (and marked it) could
    never have a reachable target at all. Likewise toward an end nearer than that (a ball or
    goal beside a touch mark, which may reach past the obstacle it stands for): the segment
    must come no nearer than it ends. Subgoals always keep more than `clearance`, so only a
    final target uses this. `slack` loosens these conditions by that much; the
    simulator uses it as hysteresis while the rover drives toward a target it already judged
    reachable, since a real heading misses the exact segment by up to the angle dead band.
    """
    ax, ay = a
    bx, by = b
    dx, dy = bx - ax, by - ay
    n2 = dx * dx + dy * dy
    hypot = math.hypot
    # It runs every tick: the helpers' arithmetic is written out here, the same operations in
    # the same order (min(1.0, v) is `v if v < 1.0 else 1.0`, max(0.0, v) `v if v > 0.0 else 0.0`).
    for obs in obstacles:
        cx, cy = obs.centre
        # Cheap rejection by the bounding circle before the exact test: _point_segment((cx, cy), a, b).
        if n2 == 0:
            t = 0.0
        else:
            t = ((cx - ax) * dx + (cy - ay) * dy) / n2
            t = t if t < 1.0 else 1.0
            t = t if t > 0.0 else 0.0
        h = hypot(cx - (ax + t * dx), cy - (ay + t * dy))
        if h > obs.bound + clearance:
            continue
        if obs.kind == CIRCLE:
            # A circle's segment_distance is that same distance less the radius (its bound).
            r = obs.radius
            d_seg = h - r
            d_seg = d_seg if d_seg > 0.0 else 0.0
            if d_seg > clearance - slack:
                continue
            d_start = hypot(ax - cx, ay - cy) - r
            d_start = d_start if d_start > 0.0 else 0.0
            if d_start <= clearance and d_seg >= d_start - slack - _AWAY_TOL:
                continue
            d_end = hypot(bx - cx, by - cy) - r
            d_end = d_end if d_end > 0.0 else 0.0
            if d_end <= clearance and d_seg >= d_end - slack - _AWAY_TOL:
                continue
            return False
        d_seg = obs.segment_distance(a, b)
        if d_seg > clearance - slack:
            continue
        d_start = obs.point_distance(a)
        if d_start <= clearance and d_seg >= d_start - slack - _AWAY_TOL:
            continue
        d_end = obs.point_distance(b)
        if d_end <= clearance and d_seg >= d_end - slack - _AWAY_TOL:
            continue
        return False
    return True


def point_clearance(obstacles: Sequence[Obstacle], p: Point) -> float:
    """Distance from p to the nearest obstacle (inf when there is none)."""
    return min((obs.point_distance(p) for obs in obstacles), default=math.inf)


# ---- vectorized distances, for building the visibility graph in one go ------------------------


# Arguments are arrays or scalars (numpy broadcasts them); Any keeps mypy out of that.
def _np_point_segment(px: Any, py: Any, ax: Any, ay: Any, bx: Any, by: Any) -> np.ndarray:
    dx, dy = bx - ax, by - ay
    n2 = dx * dx + dy * dy
    some = n2 > 0
    # Nothing here divides by zero (a zero n2 divides 0 by 1), so no floating-point state to
    # guard; maximum then minimum is clip(t, 0, 1) (up to the sign of a zero t, which t * dx
    # added to ax cannot show).
    t = np.where(some, ((px - ax) * dx + (py - ay) * dy) / np.where(some, n2, 1.0), 0.0)
    t = np.minimum(np.maximum(t, 0.0), 1.0)
    return np.hypot(px - (ax + t * dx), py - (ay + t * dy))


def _np_point_edge(px: Any, py: Any, cx: Any, cy: Any, ex: Any, ey: Any, en2: Any) -> np.ndarray:
    """_np_point_segment(px, py, cx, cy, cx + ex, cy + ey) for edges of a length, their vector
    and squared length given: the same operations on the same numbers, without the guards."""
    t = ((px - cx) * ex + (py - cy) * ey) / en2
    t = np.minimum(np.maximum(t, 0.0), 1.0)
    return np.hypot(px - (cx + t * ex), py - (cy + t * ey))


def _np_orient(px: Any, py: Any, qx: Any, qy: Any, rx: Any, ry: Any) -> Any:
    return (qx - px) * (ry - py) - (qy - py) * (rx - px)


@dataclass(frozen=True)
class _Geometry:
    """A map's shapes as arrays (one row, a column per circle or polygon edge), built once per map."""

    circles: np.ndarray  # column of each circle among the obstacles
    cx: np.ndarray  # (1, C) centres and radii
    cy: np.ndarray
    r: np.ndarray
    polygons: np.ndarray  # column of each polygon among the obstacles
    starts: np.ndarray  # (P,) each polygon's first edge among the edge columns
    ex0: np.ndarray  # (1, E) edge starts and ends, polygon after polygon
    ey0: np.ndarray
    ex1: np.ndarray
    ey1: np.ndarray
    # Each edge's vector and squared length (ex1 - ex0, ey1 - ey0, ...), which the distances
    # from points to the edges start with; every edge has a length in a convex polygon.
    ex: np.ndarray
    ey: np.ndarray
    en2: np.ndarray


_GEOMETRY: dict[tuple[Obstacle, ...], _Geometry] = {}


def _geometry(obstacles: tuple[Obstacle, ...]) -> _Geometry:
    geo = _GEOMETRY.get(obstacles)
    if geo is not None:
        return geo
    circles = [j for j, obs in enumerate(obstacles) if obs.kind == CIRCLE]
    polygons = [j for j, obs in enumerate(obstacles) if obs.kind != CIRCLE]
    edges = [e for j in polygons for e in _edges(obstacles[j].points)]
    starts, n = [], 0
    for j in polygons:
        starts.append(n)
        n += len(obstacles[j].points)

    def row(values: list[float]) -> np.ndarray:
        return np.array(values, dtype=float).reshape(1, -1)

    x0, y0 = row([c[0] for c, _ in edges]), row([c[1] for c, _ in edges])
    x1, y1 = row([d[0] for _, d in edges]), row([d[1] for _, d in edges])
    ex, ey = x1 - x0, y1 - y0
    geo = _Geometry(
        np.array(circles, dtype=np.intp),
        row([obstacles[j].points[0][0] for j in circles]),
        row([obstacles[j].points[0][1] for j in circles]),
        row([obstacles[j].radius for j in circles]),
        np.array(polygons, dtype=np.intp),
        np.array(starts, dtype=np.intp),
        x0,
        y0,
        x1,
        y1,
        ex,
        ey,
        ex * ex + ey * ey,
    )
    if len(_GEOMETRY) >= 64:  # a collection goes through many maps; keep the recent ones
        _GEOMETRY.clear()
    _GEOMETRY[obstacles] = geo
    return geo


def segments_distances(obstacles: Sequence[Obstacle], a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of each segment a[i]-b[i] (arrays of shape (K, 2)) to each obstacle: shape (K, M).

    Every circle, and every polygon edge, is a column of one array operation: the arithmetic
    of each element is what a loop over the obstacles and their edges would do, in its order.
    """
    k = a.shape[0]
    out = np.empty((k, len(obstacles)))
    geo = _geometry(tuple(obstacles))
    ax, ay, bx, by = a[:, 0:1], a[:, 1:2], b[:, 0:1], b[:, 1:2]
    if len(geo.circles):
        d = _np_point_segment(geo.cx, geo.cy, ax, ay, bx, by)
        out[:, geo.circles] = np.maximum(0.0, d - geo.r)
    if len(geo.polygons):
        cx, cy, dx, dy = geo.ex0, geo.ey0, geo.ex1, geo.ey1
        ex, ey = geo.ex, geo.ey
        o1 = _np_orient(ax, ay, bx, by, cx, cy)
        o2 = _np_orient(ax, ay, bx, by, dx, dy)
        o3 = ex * (ay - cy) - ey * (ax - cx)  # _np_orient(cx, cy, dx, dy, ax, ay)
        o4 = ex * (by - cy) - ey * (bx - cx)
        crossed = (o1 * o2 <= 0) & (o3 * o4 <= 0) & ~((o1 == 0) & (o2 == 0))
        if (geo.en2 > 0).all():
            to_a = _np_point_edge(ax, ay, cx, cy, ex, ey, geo.en2)
            to_b = _np_point_edge(bx, by, cx, cy, ex, ey, geo.en2)
        else:  # a polygon given a repeated vertex
            to_a = _np_point_segment(ax, ay, cx, cy, dx, dy)
            to_b = _np_point_segment(bx, by, cx, cy, dx, dy)
        best = np.minimum(np.minimum(_np_point_segment(cx, cy, ax, ay, bx, by), to_a), to_b)
        starts = geo.starts
        touch = (
            np.logical_or.reduceat(crossed, starts, axis=1)
            | np.logical_and.reduceat(o3 >= 0, starts, axis=1)
            | np.logical_and.reduceat(o4 >= 0, starts, axis=1)
        )
        out[:, geo.polygons] = np.where(touch, 0.0, np.minimum.reduceat(best, starts, axis=1))
    return out


def points_distances(obstacles: Sequence[Obstacle], p: np.ndarray) -> np.ndarray:
    """Distance of each point p[i] (shape (K, 2)) to each obstacle: shape (K, M)."""
    return segments_distances(obstacles, p, p)


# ---- the tangent (visibility) graph ------------------------------------------------------------


def inflated_vertices(obs: Obstacle, offset: float, max_step: float = math.pi / 4) -> list[Point]:
    """Vertices of a polygon that encloses the obstacle grown by `offset` (its edges stay outside).

    A corner is rounded by a fan of points at offset / cos(step / 2) (steps of at most
    `max_step`), so each chord between neighbouring points keeps at least `offset` from it.
    """
    if obs.kind == CIRCLE:
        n = 8
        (cx, cy), r = obs.points[0], obs.radius
        big = (r + offset) / math.cos(math.pi / n)
        return [
            (cx + big * math.cos(2 * math.pi * i / n), cy + big * math.sin(2 * math.pi * i / n))
            for i in range(n)
        ]
    pts = obs.points
    n = len(pts)
    out: list[Point] = []
    for i in range(n):
        prev, cur, nxt = pts[i - 1], pts[i], pts[(i + 1) % n]
        # Outward normals of the edges meeting at `cur` (polygon is counter-clockwise).
        a0 = math.atan2(-(cur[0] - prev[0]), cur[1] - prev[1])
        a1 = math.atan2(-(nxt[0] - cur[0]), nxt[1] - cur[1])
        turn = (a1 - a0) % (2 * math.pi)
        steps = max(1, math.ceil(turn / max_step))
        step = turn / steps
        big = offset / math.cos(step / 2)
        # Every fan point at `big`, the end ones too: the line joining two corners' fans is then
        # parallel to the edge at distance `big`, and every chord within a fan keeps `offset`.
        for s in range(steps + 1):
            ang = a0 + s * step
            out.append((cur[0] + big * math.cos(ang), cur[1] + big * math.sin(ang)))
    return out


@dataclass
class TangentGraph:
    """The visibility graph over the inflated vertices of one map version (built once, reused)."""

    nodes: np.ndarray  # (N, 2) vertex positions
    graph: nx.Graph
    # The same positions as float pairs, for the search's Python arithmetic (same values).
    points: list[Point] = field(init=False, repr=False)
    # What a graph of the same map with obstacles added reuses (build_graph's `base`): the
    # obstacles and settings it was built for, the candidate vertices inside the bounds, each
    # one's least distance to the obstacles, which candidate each node is, and the least
    # distance of the segment between nodes i < j to the obstacles (row i, column j).
    built_for: tuple[tuple[Obstacle, ...], tuple[float, ...]] = field(default=((), ()), repr=False)
    candidates: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    candidate_gap: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    kept: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.intp), repr=False)
    pair_gap: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)

    def __post_init__(self) -> None:
        self.points = [(x, y) for x, y in self.nodes.tolist()]


def _least(obstacles: Sequence[Obstacle], a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Each segment's least distance to the obstacles (inf where there are none)."""
    if not obstacles or not len(a):
        return np.full(len(a), np.inf)
    return segments_distances(obstacles, a, b).min(axis=1)


def _candidates(
    obstacles: Sequence[Obstacle], offset: float, bounds: tuple[float, float, float, float]
) -> np.ndarray:
    """The obstacles' vertices inflated by `offset` that lie inside the bounds: shape (K, 2)."""
    cand = [v for obs in obstacles for v in inflated_vertices(obs, offset)]
    x0, y0, x1, y1 = bounds
    cand = [v for v in cand if x0 <= v[0] <= x1 and y0 <= v[1] <= y1]
    return np.array(cand, dtype=float).reshape(-1, 2)


def _free(obstacles: Sequence[Obstacle], gap: np.ndarray, clearance: float) -> np.ndarray:
    """Which candidates (their least distances to the obstacles given) are graph vertices."""
    return np.flatnonzero(gap > clearance + _EDGE_SLACK) if obstacles else np.arange(len(gap))


def _in_sight(pair_gap: np.ndarray, clearance: float, edge_room: float) -> np.ndarray:
    """Which segments between vertices (their least distances to the obstacles given) are graph edges."""
    return np.asarray(pair_gap > clearance + edge_room + _EDGE_SLACK)


def graph_vertices(
    obstacles: Sequence[Obstacle], clearance: float, margin: float, bounds: tuple[float, float, float, float]
) -> np.ndarray:
    """build_graph's nodes without its edges: the same candidates, distances and test."""
    obstacles = tuple(obstacles)
    candidates = _candidates(obstacles, clearance + margin, bounds)
    return candidates[_free(obstacles, _least(obstacles, candidates, candidates), clearance)]


def build_graph(
    obstacles: Sequence[Obstacle],
    clearance: float,
    margin: float,
    bounds: tuple[float, float, float, float],
    edge_room: float = 0.0,
    base: TangentGraph | None = None,
) -> TangentGraph:
    """Graph nodes: obstacle vertices inflated by clearance + margin, free and inside bounds; edges: clear
    sight that keeps clearance + edge_room from every obstacle.

    With `base`, the graph of the same settings on the first of these obstacles (the map before
    WO wrote marks), its distances to those obstacles are taken from it: each distance is the
    same number whichever call computes it, and the least of them the same in any order.
    """
    obstacles = tuple(obstacles)
    settings = (clearance, margin, *bounds, edge_room)
    n_old = len(base.built_for[0]) if base is not None else 0
    if base is None or base.built_for != (obstacles[:n_old], settings):
        base, n_old = None, 0
    added = obstacles[n_old:]
    fresh = _candidates(added, clearance + margin, bounds)
    if base is not None:
        candidates = np.concatenate([base.candidates, fresh])
        old = len(base.candidates)
        gap = np.concatenate(
            [
                np.minimum(base.candidate_gap, _least(added, base.candidates, base.candidates)),
                _least(obstacles, fresh, fresh),
            ]
        )
    else:
        candidates, old = fresh, 0
        gap = _least(obstacles, fresh, fresh)
    kept = _free(obstacles, gap, clearance)
    nodes = candidates[kept]
    g: nx.Graph = nx.Graph()
    g.add_nodes_from(range(len(nodes)))
    pair_gap = np.zeros((len(nodes), len(nodes)))
    if len(nodes) > 1:
        ii, jj = np.triu_indices(len(nodes), k=1)
        a, b = nodes[ii], nodes[jj]
        if base is not None:
            # A pair of nodes both among the old candidates was a pair of the old graph's nodes
            # (a candidate free of more obstacles was free of fewer).
            both = (kept[ii] < old) & (kept[jj] < old)
            oi = np.searchsorted(base.kept, kept[ii[both]])
            oj = np.searchsorted(base.kept, kept[jj[both]])
            pair = np.empty(len(ii))
            pair[both] = np.minimum(base.pair_gap[oi, oj], _least(added, a[both], b[both]))
            rest = ~both
            pair[rest] = _least(obstacles, a[rest], b[rest])
        else:
            pair = _least(obstacles, a, b)
        pair_gap[ii, jj] = pair
        ok = _in_sight(pair, clearance, edge_room)
        lengths = np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1])
        # tolist() gives the same ints and floats as int() and float() of each element.
        g.add_weighted_edges_from(zip(ii[ok].tolist(), jj[ok].tolist(), lengths[ok].tolist()))
    return TangentGraph(nodes, g, (obstacles, settings), candidates, gap, kept, pair_gap)


def _visible_from(
    obstacles: Sequence[Obstacle], nodes: np.ndarray, p: Point, clearance: float, relaxed: bool
) -> np.ndarray:
    """Mask of the nodes a straight move from p reaches, or that reach p (the vectorized `segment_clear`)."""
    if not len(nodes):
        return np.zeros(0, dtype=bool)
    if not obstacles:
        return np.ones(len(nodes), dtype=bool)
    d_all = segments_distances(obstacles, *_sight_segments(p, nodes, relaxed))
    return _sight_of(d_all, nodes, clearance, relaxed)


def _sight_segments(p: Point, ends: np.ndarray, relaxed: bool) -> tuple[np.ndarray, np.ndarray]:
    """The segments _visible_from measures: from p to each end, then (relaxed) one from p to p,
    which gives p's own distances (points_distances(p)) in the same call."""
    start = np.repeat(np.array([p], dtype=float), len(ends) + relaxed, axis=0)
    return start, np.concatenate([ends, start[:1]]) if relaxed else ends


def _sight_of(
    d_all: np.ndarray, ends: np.ndarray, clearance: float, relaxed: bool, some: Any = slice(None)
) -> np.ndarray:
    """_visible_from's mask from the distances of _sight_segments(p, ends, relaxed) (of the ends
    `some` picks)."""
    d_seg = d_all[: len(ends)][some]
    ok = d_seg > clearance + _EDGE_SLACK
    if relaxed:
        d_start = d_all[len(ends)]
        ok |= (d_start <= clearance) & (d_seg >= d_start - _AWAY_TOL_GRAPH)
    return np.asarray(ok.all(axis=1))


@dataclass(frozen=True)
class Plan:
    """What PP decided: the subgoal (None: no path), the path planned, and which method gave it."""

    subgoal: Point | None
    path: tuple[Point, ...] = ()
    method: str = "none"  # "direct", "tangent", "potential" or "none"


@dataclass
class Planner:
    """Plans on one map version; caches its tangent graph until the map changes."""

    obstacles: tuple[Obstacle, ...]
    clearance: float  # what a straight move must keep from obstacles (docs/guides/simulator.md)
    margin: float  # extra room for graph vertices and potential-field subgoals
    bounds: tuple[float, float, float, float]  # where the rover's centre may go (the field, shrunk)
    arrival: float  # a subgoal nearer than this counts as reached, so PP never picks one
    # What graph edges keep beyond the clearance: room for a rover that stands off the vertex it
    # set out from (up to the arrival radius short of it, or aside by its heading miss).
    edge_room: float = 0.0
    _graph: TangentGraph | None = field(default=None, repr=False)
    # The graph of an earlier version of this map, to extend rather than build afresh (build_graph).
    base: TangentGraph | None = field(default=None, repr=False, compare=False)
    # clear()'s last arguments and answer: target_reachable asks it every tick, and a turn in
    # place asks the same question again (the test is a pure function of them and the map).
    _last_clear: tuple[Point, Point, float, bool] | None = field(default=None, repr=False)
    # The graph nodes seen from a point (relaxed), by point: one PP call asks for the rover's
    # and the target's up to three times, and the next PP call on this map for the target's again.
    _seen: dict[Point, np.ndarray] = field(default_factory=dict, repr=False)
    # For `reaches`, before the graph is built: its vertices, and which pairs of them see each
    # other (1 an edge, 0 none, -1 not yet tested), filled in as its searches test them.
    _vertices: np.ndarray | None = field(default=None, repr=False, compare=False)
    _sight: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def graph(self) -> TangentGraph:
        if self._graph is None:
            self._graph = build_graph(
                self.obstacles, self.clearance, self.margin, self.bounds, self.edge_room, self.base
            )
            self.base = None
        return self._graph

    @property
    def nodes(self) -> np.ndarray:
        """The graph's vertices; computed alone (graph_vertices) while the graph is not built."""
        if self._graph is not None or self.base is not None:
            return self.graph.nodes
        if self._vertices is None:
            self._vertices = graph_vertices(self.obstacles, self.clearance, self.margin, self.bounds)
        return self._vertices

    @property
    def built_graph(self) -> TangentGraph | None:
        """The graph if it has been built, else None (without building it)."""
        return self._graph

    def clear(self, a: Point, b: Point, slack: float = 0.0) -> bool:
        last = self._last_clear
        if last is not None and last[0] == a and last[1] == b and last[2] == slack:
            return last[3]
        clear = segment_clear(self.obstacles, a, b, self.clearance, slack)
        self._last_clear = (a, b, slack, clear)
        return clear

    def _inside(self, p: Point) -> bool:
        x0, y0, x1, y1 = self.bounds
        return x0 <= p[0] <= x1 and y0 <= p[1] <= y1

    def shortest_path(
        self, start: Point, target: Point, first_at_least: float | None = None
    ) -> list[Point] | None:
        """Shortest tangent-graph path start -> target (both included), or None.

        The first vertex must lie `first_at_least` (default: the arrival radius) from start, so
        that it does not count as reached the moment it is set.
        """
        if self.clear(start, target):
            return [start, target]

        def search(g: nx.Graph, s: int, t: int) -> list[int] | None:
            try:
                ids: list[int] = nx.astar_path(
                    g, s, t, heuristic=lambda u, v: self._heuristic(u, v, start, target), weight="weight"
                )
            except nx.NetworkXNoPath:
                return None
            return ids

        ids = self._with_ends(start, target, first_at_least, search)
        if ids is None:
            return None
        points = self.graph.points
        return [start] + [points[i] for i in ids[1:-1]] + [target]

    def connected(self, start: Point, target: Point, first_at_least: float | None = None) -> bool:
        """Whether shortest_path(start, target, first_at_least) finds a path, without finding the
        shortest (a breadth-first search; A* finds a path exactly when there is one)."""
        if self.clear(start, target):
            return True
        # A path start -> vertices -> target exists when a vertex the start reaches leads, along
        # graph edges, to one that sees the target: a breadth-first walk from the start's vertices.
        adjacency = self.graph.graph.adj
        from_start, to_target = self._ends(start, target, first_at_least)
        frontier = np.flatnonzero(from_start).tolist()
        seen = set(frontier)
        sees_target = to_target.tolist()
        while frontier:
            nearer = []
            for u in frontier:
                if sees_target[u]:
                    return True
                for v in adjacency[u]:
                    if v not in seen:
                        seen.add(v)
                        nearer.append(v)
            frontier = nearer
        return False

    def reaches(self, points: Sequence[Point], first_at_least: float | None = None) -> bool:
        """Whether connected(a, b, first_at_least) holds for every leg a -> b of `points`, without
        building the whole graph: sight between two vertices is tested only where a search needs
        it, and kept for the next leg.

        Each pair is tested as build_graph tests it (the segment from the lower-numbered vertex,
        the same distances and threshold) and each leg is walked as connected walks it, so the
        answers are connected's; the distances are computed together where they can be (the
        vertices and what the points see, then every leg's first pairs). Once the graph is
        built, this is connected.
        """
        legs = list(zip(points, points[1:]))
        if self._graph is not None or self.base is not None:
            return all(self.connected(a, b, first_at_least) for a, b in legs)
        legs = [(a, b) for a, b in legs if not self.clear(a, b)]
        if not legs:
            return True
        self.look_from(points)
        ends = [self._ends(a, b, first_at_least) for a, b in legs]
        ends = [(s, t) for s, t in ends if not (s & t).any()]
        # A vertex the start reaches seeing one that sees the target is the commonest way round
        # one obstacle: those pairs of every leg first, in one pass (the walks find them kept).
        firsts = [np.meshgrid(np.flatnonzero(s), np.flatnonzero(t), indexing="ij") for s, t in ends]
        sight = self._sees(
            np.concatenate([i.ravel() for i, _ in firsts] + [np.zeros(0, dtype=np.intp)]),
            np.concatenate([j.ravel() for _, j in firsts] + [np.zeros(0, dtype=np.intp)]),
        )
        cuts = np.cumsum([0] + [i.size for i, _ in firsts])
        return all(sight[lo:hi].any() or self._walk(s, t) for (s, t), lo, hi in zip(ends, cuts, cuts[1:]))

    def _walk(self, from_start: np.ndarray, to_target: np.ndarray) -> bool:
        """Whether a vertex of `from_start` leads along graph edges to one of `to_target`: connected's
        walk, from both sides in turn (the graph is undirected), a layer at a time.

        The side with the smaller frontier takes the next layer, the vertices its frontier sees
        that it has not reached. The sides meeting is a path; a side with no new vertex holds
        every vertex joined to it, and none of the other side's, so there is none.
        """
        reached = [from_start.copy(), to_target.copy()]
        if (from_start & to_target).any():
            return True
        frontier = [np.flatnonzero(from_start), np.flatnonzero(to_target)]
        while len(frontier[0]) and len(frontier[1]):
            side = 0 if len(frontier[0]) <= len(frontier[1]) else 1
            mine, here = reached[side], frontier[side]
            unseen = np.flatnonzero(~mine)
            sees = self._sees(np.repeat(here, len(unseen)), np.tile(unseen, len(here)))
            frontier[side] = unseen[sees.reshape(len(here), len(unseen)).any(axis=0)]
            if reached[1 - side][frontier[side]].any():
                return True
            mine[frontier[side]] = True
        return False

    def _sees(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Whether vertex i[k] and vertex j[k] (never the same) are joined by a graph edge; each
        pair tested once."""
        nodes = self.nodes
        if self._sight is None:
            self._sight = np.full((len(nodes), len(nodes)), -1, dtype=np.int8)
        known = self._sight[i, j]
        new = np.flatnonzero(known < 0)
        if len(new):
            lo, hi = np.minimum(i[new], j[new]), np.maximum(i[new], j[new])
            sight = _in_sight(_least(self.obstacles, nodes[lo], nodes[hi]), self.clearance, self.edge_room)
            self._sight[lo, hi] = self._sight[hi, lo] = sight
            known[new] = sight
        return known > 0

    def _ends(
        self, start: Point, target: Point, first_at_least: float | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Masks of the graph vertices a path may leave start for (straight-line reachable,
        `first_at_least` from it) and may reach target from."""
        nodes = self.nodes
        from_start = self._visible(start)
        if len(nodes):
            least = self.arrival if first_at_least is None else first_at_least
            far = np.hypot(nodes[:, 0] - start[0], nodes[:, 1] - start[1]) >= least
            from_start = from_start & far
        # Relaxed at the target too: a leg toward a target nearer than the clearance to an
        # obstacle may come as near as the target is (segment_clear's rule for ends).
        return from_start, self._visible(target)

    def _with_ends(
        self,
        start: Point,
        target: Point,
        first_at_least: float | None,
        search: Callable[[nx.Graph, int, int], Any],
    ) -> Any:
        """search(graph, -1, -2) on the tangent graph with start (-1) and target (-2) joined to the
        vertices they see (the first vertex `first_at_least` from start), then the graph as it was."""
        tg = self.graph
        from_start, to_target = self._ends(start, target, first_at_least)
        g = tg.graph
        s, t = -1, -2
        g.add_node(s)
        g.add_node(t)
        points = tg.points
        try:
            dist = math.dist
            g.add_weighted_edges_from(
                (s, i, dist(start, points[i])) for i in np.flatnonzero(from_start).tolist()
            )
            g.add_weighted_edges_from(
                (t, i, dist(target, points[i])) for i in np.flatnonzero(to_target).tolist()
            )
            return search(g, s, t)
        finally:
            g.remove_node(s)
            g.remove_node(t)

    def _heuristic(self, u: int, v: int, start: Point, target: Point) -> float:
        points = self.graph.points
        pu = start if u == -1 else target if u == -2 else points[u]
        pv = start if v == -1 else target if v == -2 else points[v]
        return math.dist(pu, pv)

    def potential_step(self, p: Point, target: Point, step: float) -> Point | None:
        """A subgoal pushed away from the obstacles around p and pulled toward the target.

        Repulsion from each obstacle nearer than clearance + margin + step, growing as it
        nears; attraction toward the target, weaker. The first direction (the resultant,
        then turning away from it in 20-degree steps) whose point `step` away is free,
        inside the bounds and straight-line reachable is the subgoal.
        """
        reach = self.clearance + self.margin + step
        fx, fy = 0.0, 0.0
        for obs in self.obstacles:
            d = obs.point_distance(p)
            if d >= reach:
                continue
            q = obs.nearest_point(p)
            dx, dy = p[0] - q[0], p[1] - q[1]
            n = math.hypot(dx, dy)
            if n < 1e-9:  # inside the shape: push away from its centre
                cx, cy = obs.centre
                dx, dy = p[0] - cx, p[1] - cy
                n = math.hypot(dx, dy) or 1.0
            w = (reach - d) / reach
            fx += w * dx / n
            fy += w * dy / n
        tx, ty = target[0] - p[0], target[1] - p[1]
        tn = math.hypot(tx, ty) or 1.0
        fx += 0.5 * tx / tn
        fy += 0.5 * ty / tn
        base = math.atan2(fy, fx)
        for k in range(19):
            turn = math.radians(20 * ((k + 1) // 2)) * (1 if k % 2 else -1)
            for length in (step, 1.5 * step):
                ang = base + turn
                cand = (p[0] + length * math.cos(ang), p[1] + length * math.sin(ang))
                if not self._inside(cand):
                    continue
                if point_clearance(self.obstacles, cand) <= self.clearance + self.margin / 2:
                    continue
                if self.clear(p, cand):
                    return cand
        return None

    def farthest_reachable(self, p: Point, path: Sequence[Point]) -> Point | None:
        """The vertex farthest along `path` that p reaches in a straight line, not within arrival of p.

        The first vertex qualifies by construction (the graph search only starts along clear
        segments to vertices beyond the arrival radius); a later one shortcuts the path.
        Points between vertices were tried as subgoals and measured worse (docs/guides/simulator.md).
        """
        for q in reversed(path[1:]):
            if math.dist(p, q) >= self.arrival and self.clear(p, q):
                return q
        return None

    def past(self, p: Point, q: Point) -> Point:
        """The subgoal that makes a rover driving from p arrive at vertex q: q moved on by the arrival radius.

        The rover counts a subgoal as reached within the arrival radius of it, so aimed at q it
        stops that far short, where the next leg of the path (planned from q) is often not in
        sight: it then set subgoals among the vertices around q without end. The point past q
        is used when it is inside the bounds, free and straight-line reachable; else q.
        """
        d = math.dist(p, q)
        k = self.arrival / d if d > 0 else 0.0
        beyond = (q[0] + k * (q[0] - p[0]), q[1] + k * (q[1] - p[1]))
        if (
            self._inside(beyond)
            and point_clearance(self.obstacles, beyond) > self.clearance
            and self.clear(p, beyond)
        ):
            return beyond
        return q

    def plan(self, p: Point, target: Point, step: float = 0.3) -> Plan:
        """PP: the final target when it is straight-line reachable, else a reachable subgoal toward it.

        Otherwise the tangent graph gives the path, and the subgoal is the vertex farthest along it
        that the rover reaches in a straight line, moved on by the arrival radius (`past`). Near
        an obstacle (within clearance + margin, where graph edges start badly or, inside the
        clearance, only by moving away) a potential-field step comes first; it is also the
        fallback when the graph gives nothing.
        """
        if self.clear(p, target):
            return Plan(target, (p, target), "direct")
        if not self.connected(p, target, first_at_least=0.0) and self._sees_a_vertex(p):
            return Plan(None, (), "none")  # no path on the map at all: PP changes nothing
        near = point_clearance(self.obstacles, p) <= self.clearance + self.margin
        if near:
            sub = self.potential_step(p, target, step)
            if sub is not None:
                return Plan(sub, (p, sub), "potential")
        path = self.shortest_path(p, target)
        if path is not None:
            sub = self.farthest_reachable(p, path)
            if sub is not None:
                return Plan(sub if sub == path[-1] else self.past(p, sub), tuple(path), "tangent")
        if not near:
            # Graph edges could not leave from here (e.g. every visible vertex is too close to
            # count as a subgoal): a potential-field step gets the rover somewhere they can.
            sub = self.potential_step(p, target, step)
            if sub is not None:
                return Plan(sub, (p, sub), "potential")
        return Plan(None, tuple(path or ()), "none")

    def _sees_a_vertex(self, p: Point) -> bool:
        return bool(self._visible(p).any())

    def _visible(self, p: Point) -> np.ndarray:
        """_visible_from(p, relaxed) on this map's graph, read-only, computed once per point."""
        seen = self._seen.get(p)
        if seen is None:
            seen = _visible_from(self.obstacles, self.nodes, p, self.clearance, relaxed=True)
            self._keep_seen(p, seen)
        return seen

    def _keep_seen(self, p: Point, seen: np.ndarray) -> None:
        seen.flags.writeable = False
        if len(self._seen) >= 32:
            self._seen.clear()
        self._seen[p] = seen

    def look_from(self, points: Sequence[Point]) -> None:
        """Compute the graph's vertices and what each point sees of them (`_visible`) in one array
        pass, while the graph is not built: the distances of the same segments, taken together.

        The vertices are the candidates that keep their distance; each point's segments are
        measured to every candidate and those to the vertices kept (every distance is the same
        number in any call, elementwise). For a search that will ask about all of these points.
        """
        if self._graph is not None or self.base is not None or self._vertices is not None:
            return
        obstacles = self.obstacles
        candidates = _candidates(obstacles, self.clearance + self.margin, self.bounds)
        if not obstacles or not len(candidates):
            return
        k = len(candidates)
        starts, ends = [candidates], [candidates]
        for p in points:
            a, b = _sight_segments(p, candidates, relaxed=True)
            starts.append(a)
            ends.append(b)
        d = segments_distances(obstacles, np.concatenate(starts), np.concatenate(ends))
        kept = _free(obstacles, d[:k].min(axis=1), self.clearance)  # _least of the candidates
        self._vertices = candidates[kept]
        for i, p in enumerate(points):
            rows = d[k + i * (k + 1) : k + (i + 1) * (k + 1)]
            self._keep_seen(p, _sight_of(rows, candidates, self.clearance, True, kept))
