"""What the speed work must leave as it was: the simulator's logs, the quantized records, the
evaluation figures wherever they run, and the learning loop's try counts."""

from __future__ import annotations

import hashlib
import math
import random
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from reflexc.ir import quantize_readings
from reflexc.logs.jsonl import Quantizer, RawTransition, quantize_transition, transition_line
from reflexc.pipeline import compile_records
from reflexc.robots.collect import collect
from reflexc.robots.executors import Serial, make_executor
from reflexc.robots.rover.planner import Obstacle
from reflexc.runs.evaluate import _BASELINES, EmittedPolicy, RandomPolicy, evaluate
from reflexc.runs.learn import TryCounts
from reflexc.spec import load_spec
from tests.sim_helpers import ROVER_RFX

SPEC = load_spec(ROVER_RFX)

# The first 16 hex digits of the sha256 of 600 random rover transitions, seed 7, as transition lines
# joined by newlines: measured before the simulator was made faster, and again when PP came to plan
# with the clearance the rover needs (random collection takes PP too). A change in the physics,
# the sensors, PP or the problems changes them.
GOLDEN = {
    None: "e3757b54c55a885b",
    "swap_turns": "569ba954bdb11b99",
    "dead_touch": "0514d34d65c79208",
    "slow_motors": "817f92c0b0313662",
    "big_obstacles": "a9a3f8c4d51f1877",
}


def _digest(raw: list[RawTransition]) -> str:
    return hashlib.sha256("\n".join(transition_line(t) for t in raw).encode()).hexdigest()[:16]


@pytest.mark.parametrize("fault", list(GOLDEN))
def test_the_rover_logs_what_it_logged_before(fault: str | None) -> None:
    assert _digest(list(collect(SPEC, 600, 7, fault=fault))) == GOLDEN[fault]


def test_the_quantizer_answers_as_quantize_readings() -> None:
    sensors = SPEC.sensors_ir()
    quantize = Quantizer(sensors)
    raw = list(collect(SPEC, 200, 3))
    for t in raw:
        assert quantize.transition(t) == quantize_transition(sensors, t)
    rng = random.Random(1)
    base = dict(raw[0].before)
    odd: list[object] = [True, False, 1.0, 2.0, -1, 9, 1.5, math.nan, math.inf, "x", None, 10**400, 0]
    for _ in range(300):
        readings: dict[str, object] = dict(base)
        name = rng.choice(list(readings))
        readings[name] = rng.choice(odd)
        if rng.random() < 0.1:
            del readings[name]
        if rng.random() < 0.05:
            readings["bogus"] = 1
        try:
            want: object = quantize_readings(sensors, readings)  # type: ignore[arg-type]
        except (KeyError, ValueError, OverflowError) as exc:
            want = (type(exc), str(exc))
        try:
            got: object = quantize.readings(readings)  # type: ignore[arg-type]
        except (KeyError, ValueError, OverflowError) as exc:
            got = (type(exc), str(exc))
        assert got == want, readings


def test_try_counts_from_the_pair_counts_are_the_counts_per_transition() -> None:
    sensors = SPEC.sensors_ir()
    records = [quantize_transition(sensors, t) for t in collect(SPEC, 800, 2)]
    network = compile_records(SPEC, records).network
    one = TryCounts(SPEC, network)
    for r in records:
        one.add(r.before, r.action)
    pairs = Counter((r.before, r.action) for r in records)
    assert TryCounts(SPEC, network, pairs).counts == one.counts
    assert sum(one.counts.values()) > 0


def test_evaluate_gives_the_same_figures_on_a_pool_as_in_one_process() -> None:
    sensors = SPEC.sensors_ir()
    records = [quantize_transition(sensors, t) for t in collect(SPEC, 600, 1)]
    from reflexc.emit import emit_python

    policies = {
        "learned": EmittedPolicy(emit_python(compile_records(SPEC, records).network)),
        "random": RandomPolicy(SPEC, 3),
    }
    serial = evaluate(SPEC, policies, 4, 5, executor=Serial(), reference="scripted")
    _BASELINES.clear()  # the baselines are reused within a process: run them again
    pool = make_executor("local", 2)
    try:
        pooled = evaluate(SPEC, policies, 4, 5, executor=pool, reference="scripted")
    finally:
        pool.close()
    assert pooled == serial
    assert [s.name for s in serial] == ["learned", "random", "scripted"]
    assert len(_BASELINES) == 2  # random and scripted, kept for the next evaluation of these problems
    # The random controller's episode depends on its problem alone, not on the problems before it.
    _BASELINES.clear()
    alone = evaluate(SPEC, {"random": RandomPolicy(SPEC, 3)}, 4, 5)[0]
    assert alone.episodes == serial[1].episodes


def test_an_unknown_executor_or_a_stray_address_says_what_is_right() -> None:
    from reflexc.errors import ReflexcError

    with pytest.raises(ReflexcError, match="unknown executor 'spark'; one of local, ray, serial"):
        make_executor("spark")
    with pytest.raises(ReflexcError, match="--address applies to --executor ray"):
        make_executor("local", 2, "auto")


def test_a_ray_address_where_nothing_answers_is_refused_at_once() -> None:
    """ray.init waits minutes on an address where nothing listens; the probe says so in seconds."""
    import socket
    import time

    from reflexc.errors import ReflexcError
    from reflexc.robots.executors import check_ray_address

    for address in (None, "auto", "local"):
        check_ray_address(address)  # Ray's to resolve: no host to ask
    for bad in ("6379", "head-node", "host:port", "host:99999", "ray://", ":6379"):
        with pytest.raises(ReflexcError, match="is not a Ray address: give the head's host:port"):
            check_ray_address(bad)
    with socket.socket() as server:  # a port that answers
        server.bind(("127.0.0.1", 0))
        server.listen()
        port = server.getsockname()[1]
        check_ray_address(f"127.0.0.1:{port}")
        check_ray_address(f"ray://127.0.0.1:{port}")
    # the same port, closed now: nothing answers there
    start = time.monotonic()
    with pytest.raises(ReflexcError, match=f"nothing answers at 127.0.0.1:{port} within 1 s"):
        check_ray_address(f"127.0.0.1:{port}", timeout=1.0)
    assert time.monotonic() - start < 1.5


def test_collection_on_an_executor_is_the_parallel_collection() -> None:
    from reflexc.robots.parallel import collect_on, collect_parallel

    pool = make_executor("local", 2)
    try:
        shipped = collect_on(pool, SPEC, 120, 4, 2)
    finally:
        pool.close()
    assert shipped == collect_parallel(SPEC, 120, 4, 2)
    assert collect_on(Serial(), SPEC, 60, 4, 1) == list(collect(SPEC, 60, 4))


def test_ray_gives_what_the_local_run_gives() -> None:
    pytest.importorskip("ray")  # the optional extra `ray`; not installed by `.[dev]`
    from reflexc.robots.parallel import collect_on, collect_parallel

    ray = make_executor("ray", 2)
    assert collect_on(ray, SPEC, 100, 4, 2) == collect_parallel(SPEC, 100, 4, 2)
    policies = {"random": RandomPolicy(SPEC, 2)}
    _BASELINES.clear()
    shipped = evaluate(SPEC, policies, 3, 1, executor=ray, reference="scripted")
    _BASELINES.clear()
    assert shipped == evaluate(SPEC, policies, 3, 1, executor=Serial(), reference="scripted")


def test_the_curve_refuses_an_executor_it_would_not_use(tmp_path: Path) -> None:
    import argparse

    from reflexc.cli.evaluate import add_commands
    from reflexc.errors import ReflexcError

    parser = argparse.ArgumentParser()
    add_commands(parser.add_subparsers())
    for extra in (["--executor", "ray"], ["--address", "auto"]):
        args = parser.parse_args(["evaluate", str(ROVER_RFX), "--out", str(tmp_path), *extra])
        with pytest.raises(ReflexcError, match="apply to one controller"):
            args.func(args)
    assert list(tmp_path.iterdir()) == []


def _distances_by_obstacle(obstacles, a, b):  # type: ignore[no-untyped-def]
    """segments_distances as it was first written: a loop over the obstacles and their edges."""
    import numpy as np

    from reflexc.robots.rover.planner import CIRCLE, _edges, _np_orient

    def _np_point_segment(px, py, ax, ay, bx, by):  # type: ignore[no-untyped-def]
        dx, dy = bx - ax, by - ay
        n2 = dx * dx + dy * dy
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(n2 > 0, ((px - ax) * dx + (py - ay) * dy) / np.where(n2 > 0, n2, 1.0), 0.0)
        t = np.clip(t, 0.0, 1.0)
        return np.hypot(px - (ax + t * dx), py - (ay + t * dy))

    k = a.shape[0]
    out = np.empty((k, len(obstacles)))
    ax, ay, bx, by = a[:, 0], a[:, 1], b[:, 0], b[:, 1]
    for j, obs in enumerate(obstacles):
        if obs.kind == CIRCLE:
            (cx, cy), r = obs.points[0], obs.radius
            out[:, j] = np.maximum(0.0, _np_point_segment(np.float64(cx), np.float64(cy), ax, ay, bx, by) - r)
            continue
        best = np.full(k, np.inf)
        crossed = np.zeros(k, dtype=bool)
        inside_a = np.ones(k, dtype=bool)
        inside_b = np.ones(k, dtype=bool)
        for (cx, cy), (dx, dy) in _edges(obs.points):
            o1 = _np_orient(ax, ay, bx, by, cx, cy)
            o2 = _np_orient(ax, ay, bx, by, dx, dy)
            o3 = _np_orient(cx, cy, dx, dy, ax, ay)
            o4 = _np_orient(cx, cy, dx, dy, bx, by)
            crossed |= (o1 * o2 <= 0) & (o3 * o4 <= 0) & ~((o1 == 0) & (o2 == 0))
            inside_a &= o3 >= 0
            inside_b &= o4 >= 0
            best = np.minimum(best, _np_point_segment(np.float64(cx), np.float64(cy), ax, ay, bx, by))
            best = np.minimum(best, _np_point_segment(ax, ay, cx, cy, dx, dy))
            best = np.minimum(best, _np_point_segment(bx, by, cx, cy, dx, dy))
        out[:, j] = np.where(crossed | inside_a | inside_b, 0.0, best)
    return out


def test_the_one_pass_distances_are_the_loop_over_obstacles_bit_for_bit() -> None:
    import numpy as np

    from reflexc.robots.rover import RoverSim
    from reflexc.robots.rover.planner import segments_distances

    sim = RoverSim(SPEC)
    rng = random.Random(5)
    for seed in range(12):
        obstacles = sim.new_problem(seed).obstacles
        a = np.array([(rng.uniform(0, 3), rng.uniform(0, 3)) for _ in range(200)])
        b = np.array([(rng.uniform(0, 3), rng.uniform(0, 3)) for _ in range(200)])
        b[:20] = a[:20]  # points: the segments of points_distances
        for pick in (obstacles, obstacles[:1], obstacles[-1:], ()):
            want = _distances_by_obstacle(pick, a, b)
            got = segments_distances(pick, a, b)
            assert got.shape == want.shape
            assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize("fault", [None, "dead_touch", "slow_motors"])
def test_the_lazy_stop_test_answers_as_the_full_readings(
    fault: str | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    from reflexc.robots.rover import RoverSim

    lazy = RoverSim._changed
    asked = Counter()

    def both(self: RoverSim, pose: tuple[float, float, float], start: tuple[object, ...]) -> bool:
        memo = self._reach_memo
        full = self._watch(self._readings(pose)) != start
        self._reach_memo = memo  # the full readings' only effect: undo it before the lazy test
        got = lazy(self, pose, start)
        assert got == full
        asked[got] += 1
        return got

    monkeypatch.setattr(RoverSim, "_changed", both)
    list(collect(SPEC, 300, 11, fault=fault))
    assert asked[True] > 50 and asked[False] > 500


def _clear_as_first_written(obstacles, a, b, clearance, slack=0.0):  # type: ignore[no-untyped-def]
    """segment_clear before its helpers were written out into it."""
    from reflexc.robots.rover.planner import _AWAY_TOL

    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    n2 = dx * dx + dy * dy
    for obs in obstacles:
        cx, cy = obs.centre
        t = 0.0 if n2 == 0 else max(0.0, min(1.0, ((cx - ax) * dx + (cy - ay) * dy) / n2))
        if math.hypot(cx - (ax + t * dx), cy - (ay + t * dy)) > obs.bound + clearance:
            continue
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


def test_the_written_out_clearance_test_answers_as_the_first() -> None:
    from reflexc.robots.rover import RoverSim
    from reflexc.robots.rover.planner import Obstacle, segment_clear

    sim = RoverSim(SPEC)
    rng = random.Random(6)
    answers = Counter()
    for seed in range(20):
        problem = sim.new_problem(seed)
        # Touch marks: small circles beside the obstacles, as WO writes them.
        marks = tuple(Obstacle.circle(o.centre[0] + o.bound, o.centre[1], 0.1) for o in problem.obstacles)
        obstacles = problem.obstacles + marks
        for _ in range(300):
            o = rng.choice(obstacles)
            # Starts and ends near an obstacle, where the exceptions for moving away decide.
            a = (o.centre[0] + rng.uniform(-0.6, 0.6), o.centre[1] + rng.uniform(-0.6, 0.6))
            b = a if rng.random() < 0.05 else (rng.uniform(0, 3), rng.uniform(0, 3))
            for clearance, slack in ((0.18, 0.0), (0.18, 0.05), (0.25, 0.0)):
                want = _clear_as_first_written(obstacles, a, b, clearance, slack)
                assert segment_clear(obstacles, a, b, clearance, slack) == want
                answers[want] += 1
    assert answers[True] > 1000 and answers[False] > 1000


def test_contacts_and_rotate_free_answer_as_the_pymunk_queries(monkeypatch: pytest.MonkeyPatch) -> None:
    from reflexc.robots.rover.world import Physics

    near, bounded, free = Physics.nothing_near, Physics.contacts, Physics.rotate_free
    found = Counter()

    def queried(self: Physics) -> tuple[list, bool]:  # type: ignore[type-arg]
        kept = self._open, self._near_at, self._free_at
        self._open = (math.inf, math.inf, -math.inf, -math.inf)  # never nothing near: always query
        self._near_at = self._free_at = (None, False)
        full = bounded(self)
        x, y, _ = self.pose
        full_free = not self.space.point_query((x, y), self._turn_radius, self._own)  # pymunk alone
        self._open, self._near_at, self._free_at = kept
        return full, full_free

    def checked_near(self: Physics) -> bool:
        got = near(self)
        if got:
            full, full_free = queried(self)
            assert full == [] and full_free
            found["nothing near"] += 1
        return got

    def checked(self: Physics) -> list:  # type: ignore[type-arg]
        got, got_free = bounded(self), free(self)
        full, full_free = queried(self)
        assert got == full and got_free == full_free
        found[bool(full), full_free] += 1
        return got

    monkeypatch.setattr(Physics, "nothing_near", checked_near)
    monkeypatch.setattr(Physics, "contacts", checked)
    list(collect(SPEC, 300, 12, fault="big_obstacles"))
    assert found[True, False] > 100 and found[False, False] > 100 and found[False, True] > 300
    assert found["nothing near"] > 1000


def test_the_written_out_polygon_distances_are_the_helpers_bit_for_bit() -> None:
    from reflexc.robots.rover import RoverSim
    from reflexc.robots.rover.planner import _inside_edges, _point_segment, _segments_cross

    def point_distance(obs, p):  # type: ignore[no-untyped-def]
        if _inside_edges(obs.edges, p):
            return 0.0
        return min(_point_segment(p, a, b) for a, b in obs.edges)

    def segment_distance(obs, a, b):  # type: ignore[no-untyped-def]
        if _inside_edges(obs.edges, a) or _inside_edges(obs.edges, b):
            return 0.0
        best = math.inf
        for c, d in obs.edges:
            if _segments_cross(a, b, c, d):
                return 0.0
            best = min(best, _point_segment(c, a, b), _point_segment(a, c, d), _point_segment(b, c, d))
        return best

    sim = RoverSim(SPEC)
    rng = random.Random(8)
    zeros = 0
    for seed in range(30):
        for obs in sim.new_problem(seed).obstacles:
            if obs.kind == "circle":
                continue
            for _ in range(100):
                a = (obs.centre[0] + rng.uniform(-0.5, 0.5), obs.centre[1] + rng.uniform(-0.5, 0.5))
                b = a if rng.random() < 0.05 else (rng.uniform(0, 3), rng.uniform(0, 3))
                assert obs.point_distance(a).hex() == point_distance(obs, a).hex()
                got = obs.segment_distance(a, b)
                assert got.hex() == segment_distance(obs, a, b).hex()
                zeros += got == 0.0
    assert zeros > 100


def test_the_public_pymunk_calls_log_what_the_direct_ones_log(monkeypatch: pytest.MonkeyPatch) -> None:
    from reflexc.robots.rover import world

    monkeypatch.setattr(world, "_chipmunk", None)  # as with a pymunk that keeps its library elsewhere
    assert _digest(list(collect(SPEC, 600, 7))) == GOLDEN[None]


def test_the_stop_test_classifies_as_the_quantization() -> None:
    from reflexc.ir import Quantization
    from reflexc.robots.rover.rover import _classifier

    rng = random.Random(9)
    quantizations = [s.quantization for s in SPEC.sensors_ir() if s.quantization is not None] + [
        Quantization("bins", thresholds=(0.15, 0.5, 1.0), labels=("0", "near", "mid", "far")),
        Quantization("sign", deadband=0.05),
    ]
    for q in quantizations:
        classify = _classifier(q)
        edges = [*q.thresholds, q.deadband, -q.deadband]
        values = (
            [rng.uniform(-3, 3) for _ in range(2000)] + edges + [math.nextafter(e, math.inf) for e in edges]
        )
        values += [math.nextafter(e, -math.inf) for e in edges] + [0.0, -0.0, math.inf, -math.inf, math.nan]
        assert [classify(x) for x in values] == [q.classify(x) for x in values]


def test_a_graph_extended_by_marks_is_the_graph_built_afresh() -> None:
    from reflexc.robots.rover import RoverSim
    from reflexc.robots.rover.planner import Obstacle, build_graph

    sim = RoverSim(SPEC)
    rng = random.Random(10)
    extended = 0
    for seed in range(8):
        obstacles = sim.new_problem(seed).known
        settings = (sim.clearance, 0.05, (0.25, 0.25, 2.75, 2.75), 0.025)
        base = build_graph(obstacles, *settings)
        for _ in range(6):
            marks = tuple(
                Obstacle.circle(rng.uniform(0.3, 2.7), rng.uniform(0.3, 2.7), 0.1)
                for _ in range(rng.randint(0, 2))
            )
            obstacles = obstacles + marks
            got = build_graph(obstacles, *settings, base=base)
            want = build_graph(obstacles, *settings)
            assert got.nodes.tobytes() == want.nodes.tobytes()
            # The same edges and weights in the same order (the search's ties follow it).
            assert [(n, list(e.items())) for n, e in got.graph.adjacency()] == [
                (n, list(e.items())) for n, e in want.graph.adjacency()
            ]
            assert got.pair_gap.tobytes() == want.pair_gap.tobytes()
            extended += got.graph.number_of_edges() > 0
            base = got
    assert extended > 20


def test_connected_says_whether_the_shortest_path_exists() -> None:
    from reflexc.robots.rover import RoverSim
    from reflexc.robots.rover.planner import Planner
    from reflexc.robots.rover.world import HALF_DIAGONAL, rover_bounds

    sim = RoverSim(SPEC)
    rng = random.Random(11)
    answers = Counter()
    for seed in range(15):
        problem = sim.new_problem(seed)
        planner = Planner(problem.obstacles, HALF_DIAGONAL + 0.1, 0.05, rover_bounds(3.0, 0.1), 0.15)
        for _ in range(20):
            a, b = (
                (rng.uniform(0.3, 2.7), rng.uniform(0.3, 2.7)),
                (rng.uniform(0.3, 2.7), rng.uniform(0.3, 2.7)),
            )
            for least in (None, 0.0, 0.5):
                want = planner.shortest_path(a, b, least) is not None
                assert planner.connected(a, b, least) == want
                answers[want] += 1
    assert answers[True] > 100 and answers[False] > 20


# The sha256 of the reprs of the problems of seeds 0..199 (0..39 for the dense set, where about a
# third of the drafts are refused), joined by newlines: measured before the solvability test
# searched the graph lazily and the spacing tests asked the bounding circles first. A draft judged
# otherwise, or any other change in generation, changes them.
PROBLEMS_GOLDEN = {
    "default": (200, {}, "815791adab6297265e832390e257709e27b9fa9a0ea06c1a235fbd9a6b4dcea7"),
    "dense": (
        40,
        {"known_obstacles": 3, "unknown_obstacles": 3, "obstacle_scale": 1.6},
        "c0dbbfe6872b0b2866af0140242b6c70ffabf17a3fa53c4d86159fd9087e34e9",
    ),
}


@pytest.mark.parametrize("name", list(PROBLEMS_GOLDEN))
def test_the_rover_generates_the_problems_it_generated_before(name: str) -> None:
    from reflexc.robots.rover.world import GenerationParams, generate_problem

    seeds, params, want = PROBLEMS_GOLDEN[name]
    text = "\n".join(repr(generate_problem(seed, GenerationParams(**params))) for seed in range(seeds))
    assert hashlib.sha256(text.encode()).hexdigest() == want


def _pocket(x: float, y: float) -> tuple[Obstacle, ...]:
    """Four squares around (x, y), corner to corner 0.07 m apart: the rover cannot pass between them."""
    h = 0.2
    return tuple(
        Obstacle.polygon([(cx - h, cy - h), (cx + h, cy - h), (cx + h, cy + h), (cx - h, cy + h)])
        for cx, cy in ((x - 0.45, y), (x + 0.45, y), (x, y - 0.45), (x, y + 0.45))
    )


def test_the_lazy_search_answers_as_the_whole_graph() -> None:
    from reflexc.robots.rover.planner import Planner, _visible_from
    from reflexc.robots.rover.world import HALF_DIAGONAL, GenerationParams, generate_problem, rover_bounds

    rng = random.Random(12)
    maps = [generate_problem(seed).obstacles for seed in range(6)]
    dense = GenerationParams(known_obstacles=3, unknown_obstacles=3, obstacle_scale=1.6)
    maps += [generate_problem(seed, dense).obstacles for seed in range(6)]
    maps += [(), (Obstacle.circle(1.5, 1.5, 0.3),), _pocket(1.0, 1.0), _pocket(2.0, 2.0) + _pocket(1.0, 1.0)]
    answers = Counter()
    for k, obstacles in enumerate(maps):
        # The solvability test's settings, and on every other map PP's (more clearance, edge room).
        settings = (
            (obstacles, HALF_DIAGONAL, 0.05, rover_bounds(3.0), 0.15)
            if k % 2 == 0
            else (obstacles, HALF_DIAGONAL + 0.02, 0.05, rover_bounds(3.0, 0.07), 0.15, 0.025)
        )
        whole = Planner(*settings)
        lazy = Planner(*settings)  # asked again and again: its vertices and pairs are kept
        points = [(rng.uniform(0.3, 2.7), rng.uniform(0.3, 2.7)) for _ in range(30)]
        points += [(1.0, 1.0), (2.0, 2.0), (1.5, 1.5 + 0.3 + HALF_DIAGONAL)]  # in pockets, at the clearance
        # Nearer an obstacle than the clearance (the relaxed ends), on it and inside it.
        for obs in obstacles[:4]:
            q = obs.nearest_point((1.5, 1.5))
            points += [q, obs.centre, (q[0] + 0.05, q[1]), (q[0], q[1] + HALF_DIAGONAL)]
        routes = [rng.sample(points, rng.choice((2, 2, 3))) for _ in range(25)]
        routes += [[rng.choice(points), (1.0, 1.0)] for _ in range(5)]  # into a pocket, on its maps
        for route in routes:
            least = rng.choice((None, 0.0, 0.5))
            want = all(whole.connected(a, b, least) for a, b in zip(route, route[1:]))
            assert lazy.reaches(route, least) == want
            assert Planner(*settings).reaches(route, least) == want  # a first search
            answers[want] += 1
        # Every pair the searches tested is tested as the graph tested it, and every mask is the graph's.
        graph = whole.graph
        assert lazy.built_graph is None
        if lazy._vertices is not None:  # not on a map where every leg is a straight one
            assert lazy._vertices.tobytes() == graph.nodes.tobytes()
            answers["vertices"] += 1
        if lazy._sight is not None:
            i, j = np.nonzero(lazy._sight >= 0)
            assert [bool(lazy._sight[a, b]) for a, b in zip(i, j)] == [
                graph.graph.has_edge(a, b) for a, b in zip(i.tolist(), j.tolist())
            ]
            answers["pairs"] += len(i)
        for p, seen in lazy._seen.items():
            assert seen.tobytes() == _visible_from(obstacles, graph.nodes, p, settings[1], True).tobytes()
    assert answers[True] > 300 and answers[False] > 60
    assert answers["vertices"] >= 14 and answers["pairs"] > 8000


def test_the_spacing_tests_answer_as_the_exact_distances() -> None:
    from reflexc.robots.rover.world import _gap, _random_obstacle, _too_near, _within

    rng = random.Random(13)
    shapes = [_random_obstacle(rng, rng.uniform(0.5, 2.5), rng.uniform(0.5, 2.5)) for _ in range(60)]
    near = Counter()
    for a in shapes:
        for d in (0.05, 0.25):
            # Points around the shape, from inside it to beyond its bounding circle by d and more.
            for _ in range(20):
                angle, reach = rng.uniform(0, 2 * math.pi), a.bound + rng.uniform(-0.1, 1.5) * d
                p = (a.centre[0] + reach * math.cos(angle), a.centre[1] + reach * math.sin(angle))
                assert _within(a, p, d) == (a.point_distance(p) <= d)
                near[_within(a, p, d)] += 1
        for b in rng.sample(shapes, 10):
            assert _too_near(a, b, 0.05) == (_gap(a, b) < 0.05)
            near["pair", _too_near(a, b, 0.05)] += 1
    assert min(near.values()) > 50
