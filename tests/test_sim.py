"""The rover simulator: sensor semantics, actions, planner, problem generation, determinism, settings."""

from __future__ import annotations

import dataclasses
import math
import random

import numpy as np
import pytest

from reflexc.errors import SimulatorError
from reflexc.robots.rover import (
    SETTINGS,
    Obstacle,
    Planner,
    RoverSim,
    StepResult,
    contact_code,
    generate_problem,
    solvable,
)
from reflexc.robots.rover.planner import inflated_vertices, segment_clear, segments_distances
from reflexc.robots.rover.world import HALF_DIAGONAL, measure_hardness, rover_bounds
from reflexc.spec.model import Sensor
from tests.sim_helpers import box, hand_rover_spec, problem, rover_spec_for_tests, run_designer

SPEC = rover_spec_for_tests()
FRONT = (1, 2)


def state(sim: RoverSim) -> dict[str, object]:
    return dict(zip(SPEC.sensor_names, sim.state()))


def until(sim: RoverSim, action: str, done, limit: int = 10) -> StepResult:  # type: ignore[no-untyped-def]
    """Repeat `action` until `done(quantized state)` holds; fail after `limit` actions."""
    for _ in range(limit):
        result = sim.execute(action)
        if done(state(sim)):
            return result
    raise AssertionError(f"{action} x{limit} never reached the wanted state; now {state(sim)}")


def face(sim: RoverSim) -> None:
    """Turn toward the current target until the angle reads "0"."""
    for _ in range(4):
        s = state(sim)
        if s["target_angle"] == "0":
            return
        sim.execute("TL" if s["target_angle"] == "+" else "TR")
    assert state(sim)["target_angle"] == "0"


# ---- the spec -------------------------------------------------------------------------------------


def test_hand_built_spec_mirrors_rover_rfx() -> None:
    assert hand_rover_spec().sensors_ir() == SPEC.sensors_ir()


def test_readings_are_ints_for_discrete_and_floats_for_continuous() -> None:
    sim = RoverSim(SPEC)
    readings = sim.reset(3)
    assert list(readings) == list(SPEC.sensor_names)
    for s in SPEC.sensors:
        kind = float if s.kind == "continuous" else int
        assert type(readings[s.name]) is kind, s.name
    assert readings["prev_move"] == 0 and readings["tactile"] == 0


# ---- touching known and unknown obstacles -------------------------------------------------------


def test_touching_a_known_obstacle_sets_a_code_but_not_map_updated() -> None:
    prob = problem((1.0, 1.5, 0.0), ball=(2.5, 1.5), goal=(0.5, 0.5), known=(box(1.6, 1.5, 0.3, 0.6),))
    sim = RoverSim.from_problem(SPEC, prob)
    assert state(sim)["target_reachable"] == 1  # the ball is behind a known obstacle
    result = until(sim, "MF", lambda s: s["tactile"] != 0)
    s = state(sim)
    assert s["tactile"] in FRONT
    assert s["rotate_free"] == 1
    assert s["map_updated"] == 0
    assert not result.collided


def test_touching_an_unknown_obstacle_sets_map_updated_and_wo_writes_it() -> None:
    prob = problem((1.0, 1.5, 0.0), ball=(2.5, 1.5), goal=(0.5, 0.5), unknown=(box(1.6, 1.5, 0.3, 0.6),))
    sim = RoverSim.from_problem(SPEC, prob)
    assert state(sim)["target_reachable"] == 0  # the map shows nothing in the way
    result = until(sim, "MF", lambda s: s["tactile"] != 0)
    s = state(sim)
    assert s["tactile"] in FRONT
    assert (s["map_updated"], s["target_reachable"], s["rotate_free"]) == (1, 1, 1)
    assert result.collided
    after = sim.execute("WO").after
    assert after["map_updated"] == 0
    assert [m.kind for m in sim.marks] == ["touch"]
    assert after["target_reachable"] == 1  # still touching; and the mark now blocks the line
    assert sim.execute("WO").after == after  # nothing left to write: nothing changes


def test_touching_a_marked_spot_again_is_not_a_new_collision() -> None:
    prob = problem((1.0, 1.5, 0.0), ball=(2.5, 1.5), goal=(0.5, 0.5), unknown=(box(1.6, 1.5, 0.3, 0.6),))
    sim = RoverSim.from_problem(SPEC, prob)
    until(sim, "MF", lambda s: s["tactile"] != 0)
    sim.execute("WO")
    until(sim, "MB", lambda s: s["tactile"] == 0)
    result = until(sim, "MF", lambda s: s["tactile"] != 0)
    assert not result.collided and state(sim)["map_updated"] == 0


def test_a_blocked_movement_reads_minus_one_until_a_movement_makes_progress() -> None:
    prob = problem((2.7, 1.5, 0.0), ball=(1.0, 1.0), goal=(0.5, 0.5))  # facing the right wall
    sim = RoverSim.from_problem(SPEC, prob)
    first = until(sim, "MF", lambda s: s["tactile"] != 0)
    assert first.collided and state(sim)["map_updated"] == 1  # walls are not on the map
    stalled = sim.execute("MF")
    assert stalled.after["tactile"] == -1
    assert stalled.ticks <= 2 * int(SETTINGS["stall_ticks"][0])  # type: ignore[call-overload]
    again = sim.execute("MF")  # still impossible: ends when it stalls, state unchanged
    assert again.after["tactile"] == -1
    assert sim.execute("WO").after["tactile"] == -1  # high-level actions do not clear it
    back = sim.execute("MB")
    assert back.after["tactile"] != -1


@pytest.mark.parametrize(
    ("lx", "ly", "normal", "code"),
    [
        (0.15, 0.05, (1, 0), 1),
        (0.15, -0.05, (1, 0), 2),
        (0.08, -0.1, (0, -1), 3),
        (-0.08, -0.1, (0, -1), 4),
        (-0.15, -0.05, (-1, 0), 5),
        (-0.15, 0.05, (-1, 0), 6),
        (-0.08, 0.1, (0, 1), 7),
        (0.08, 0.1, (0, 1), 8),
        (0.15, -0.1, (0.6, -0.8), 3),  # a corner pressed more from the side than from the front
    ],
)
def test_contact_codes_go_clockwise_from_front_left(
    lx: float, ly: float, normal: tuple[int, int], code: int
) -> None:
    assert contact_code(lx, ly, *normal) == code


# ---- targets, angle, distance ---------------------------------------------------------------------


def test_target_angle_is_the_signed_miss_distance() -> None:
    prob = problem((1.0, 1.0, 0.0), ball=(2.0, 1.5), goal=(0.5, 2.5))
    r = RoverSim.from_problem(SPEC, prob).readings()
    assert r["target_angle"] == pytest.approx(0.5)  # d * sin(theta): the lateral offset, left +
    behind = problem((1.0, 1.0, 0.0), ball=(0.2, 0.6), goal=(0.5, 2.5))
    r = RoverSim.from_problem(SPEC, behind).readings()
    assert r["target_angle"] == pytest.approx(-math.hypot(0.8, 0.4))  # behind, to the right: -d


def test_angle_dead_band_is_inside_the_arrival_radius() -> None:
    angle_q = SPEC.sensor("target_angle").quantization
    sim = RoverSim(SPEC)
    assert angle_q is not None and angle_q.deadband < sim.arrival


@pytest.mark.parametrize("heading", [0.0, 1.2, 2.5, -2.0, -0.7, 3.1])
def test_facing_then_driving_forward_arrives_without_leaving_angle_zero(heading: float) -> None:
    prob = problem((0.8, 0.8, heading), ball=(2.2, 2.0), goal=(0.5, 2.5))
    sim = RoverSim.from_problem(SPEC, prob)
    turn = sim.execute("TL" if state(sim)["target_angle"] == "+" else "TR")
    assert turn.ticks > 0 and state(sim)["target_angle"] == "0"  # one turn brings it into the band
    sim.execute("MF")  # one action: it ends when a class changes; it must be the distance
    s = state(sim)
    assert (s["target_angle"], s["target_distance"]) == ("0", "0")


def test_pp_sets_a_reachable_subgoal_and_reaching_it_hands_the_target_back() -> None:
    prob = problem((0.6, 1.5, 0.0), ball=(2.4, 1.5), goal=(0.5, 0.5), known=(box(1.5, 1.5, 0.4, 0.8),))
    sim = RoverSim.from_problem(SPEC, prob)
    assert state(sim)["target_reachable"] == 1
    after = sim.execute("PP").after
    assert after["target_reachable"] == 0 and sim.subgoal is not None
    assert sim.marks[-1].kind == "subgoal" and sim.marks[-1].method == "tangent"
    face(sim)
    result = until(sim, "MF", lambda s: sim.subgoal is None or s["tactile"] != 0, limit=4)
    assert state(sim)["tactile"] == 0 and sim.subgoal is None  # handed back: the ball is the target again
    assert result.after["target_distance"] == pytest.approx(math.dist(sim.pose[:2], prob.ball))


def test_pp_with_the_ball_in_sight_targets_the_ball() -> None:
    prob = problem((0.6, 1.5, 0.0), ball=(2.4, 1.5), goal=(0.5, 0.5))
    sim = RoverSim.from_problem(SPEC, prob)
    before = sim.readings()
    assert sim.execute("PP").after == before and sim.subgoal is None


def test_pp_near_an_obstacle_steps_away_by_potential_field() -> None:
    prob = problem((1.0, 1.5, 0.0), ball=(2.5, 1.5), goal=(0.5, 0.5), unknown=(box(1.6, 1.5, 0.3, 0.6),))
    sim = RoverSim.from_problem(SPEC, prob)
    until(sim, "MF", lambda s: s["tactile"] != 0)
    sim.execute("WO")
    until(sim, "MB", lambda s: s["tactile"] == 0)
    assert sim.execute("PP").after["target_reachable"] == 0
    assert sim.last_plan is not None and sim.last_plan.method == "potential"


def test_a_collision_drops_the_subgoal() -> None:
    prob = problem(
        (0.6, 1.5, 0.0),
        ball=(2.4, 1.5),
        goal=(0.5, 0.5),
        known=(box(1.5, 1.5, 0.4, 0.8),),
        unknown=(Obstacle.circle(1.0, 1.9, 0.12), Obstacle.circle(1.0, 1.1, 0.12)),
    )
    sim = RoverSim.from_problem(SPEC, prob)
    sim.execute("PP")
    assert sim.subgoal is not None
    face(sim)
    result = until(sim, "MF", lambda s: s["tactile"] != 0)
    assert result.collided and sim.subgoal is None


# ---- the goal sensors, each changed by one action or a short movement -----------------------------


def test_pb_at_the_ball_carries_it_and_mf_toward_the_goal_reaches_it() -> None:
    prob = problem((1.0, 1.0, 0.0), ball=(1.08, 1.02), goal=(2.3, 1.05))
    sim = RoverSim.from_problem(SPEC, prob)
    assert state(sim)["target_distance"] == "0"
    after = sim.execute("PB").after
    assert after["ball_carried"] == 0 and after["at_goal"] == 1
    assert state(sim)["target_angle"] == "0"  # the goal is straight ahead
    result = sim.execute("MF")
    assert result.after["at_goal"] == 0 and result.solved and sim.solved


def test_pb_away_from_the_ball_changes_nothing() -> None:
    prob = problem((1.0, 1.0, 0.0), ball=(2.0, 1.0), goal=(2.3, 2.0))
    sim = RoverSim.from_problem(SPEC, prob)
    before = sim.readings()
    assert sim.execute("PB").after == before


def test_prev_move_records_low_level_moves_only() -> None:
    sim = RoverSim(SPEC)
    sim.reset(4)
    assert sim.execute("TR").after["prev_move"] == 2
    assert sim.execute("PP").after["prev_move"] == 2
    assert sim.execute("MB").after["prev_move"] == 4


def test_a_designer_network_solves_most_problems() -> None:
    sim = RoverSim(SPEC)
    solved = 0
    for seed in range(10):
        sim.reset(seed)
        solved += run_designer(sim, 300)[0]
    assert solved >= 8


@pytest.mark.slow
def test_a_designer_network_solves_nearly_all_problems() -> None:
    sim = RoverSim(SPEC)
    solved = 0
    for seed in range(200):
        sim.reset(seed)
        solved += run_designer(sim, 300)[0]
    assert solved >= 190


# ---- planner --------------------------------------------------------------------------------------


def _planner(obstacles: tuple[Obstacle, ...]) -> Planner:
    return Planner(obstacles, HALF_DIAGONAL, 0.05, rover_bounds(3.0), 0.15)


def test_planner_goes_around_an_obstacle_and_its_first_vertex_is_reachable() -> None:
    obstacles = (box(1.5, 1.5, 0.4, 1.2), Obstacle.circle(2.2, 2.2, 0.2))
    pl = _planner(obstacles)
    p, t = (0.5, 1.5), (2.5, 1.4)
    path = pl.shortest_path(p, t)
    assert path is not None and path[0] == p and path[-1] == t and len(path) > 2
    assert all(segment_clear(obstacles, a, b, HALF_DIAGONAL) for a, b in zip(path[:-1], path[1:]))
    assert segment_clear(obstacles, p, path[1], HALF_DIAGONAL)
    plan = pl.plan(p, t)
    assert plan.method == "tangent" and plan.subgoal is not None and pl.clear(p, plan.subgoal)


def test_planner_finds_no_path_to_an_enclosed_target() -> None:
    walls = (
        box(2.0, 2.5, 1.0, 0.1),
        box(2.0, 1.5, 1.0, 0.1),
        box(1.5, 2.0, 0.1, 1.0),
        box(2.5, 2.0, 0.1, 1.0),
    )
    pl = _planner(walls)
    assert pl.shortest_path((0.5, 0.5), (2.0, 2.0)) is None
    assert pl.plan((0.5, 0.5), (2.0, 2.0)).subgoal is None


def test_vectorized_distances_match_the_scalar_ones() -> None:
    rng = random.Random(1)
    obstacles = (
        box(1.0, 1.0, 0.4, 0.3),
        Obstacle.circle(2.0, 1.0, 0.25),
        Obstacle.polygon([(1, 2), (2, 2), (1.5, 2.6)]),
    )
    a = np.array([(rng.uniform(0, 3), rng.uniform(0, 3)) for _ in range(300)])
    b = np.array([(rng.uniform(0, 3), rng.uniform(0, 3)) for _ in range(300)])
    fast = segments_distances(obstacles, a, b)
    for i in range(len(a)):
        for j, obs in enumerate(obstacles):
            assert fast[i, j] == pytest.approx(obs.segment_distance(tuple(a[i]), tuple(b[i])), abs=1e-9)


@pytest.mark.parametrize("obs", [box(1.0, 1.0, 0.4, 0.3), Obstacle.circle(1.0, 1.0, 0.2)])
def test_inflated_vertices_and_their_chords_keep_the_offset(obs: Obstacle) -> None:
    pts = inflated_vertices(obs, 0.23)
    for a, b in zip(pts, pts[1:] + pts[:1]):
        assert obs.point_distance(a) >= 0.23 - 1e-9
        assert obs.segment_distance(a, b) >= 0.23 - 1e-9


def test_a_segment_leaving_an_obstacle_counts_as_clear() -> None:
    obs = (Obstacle.circle(1.0, 1.0, 0.1),)
    assert segment_clear(obs, (1.2, 1.0), (1.8, 1.0), HALF_DIAGONAL)  # starts too near, moves away
    assert not segment_clear(obs, (1.2, 1.0), (0.4, 1.0), HALF_DIAGONAL)  # comes nearer


# ---- problems -------------------------------------------------------------------------------------


def test_generated_problems_are_solvable_and_keep_start_ball_goal_clear() -> None:
    for seed in range(50):
        p = generate_problem(seed)
        assert solvable(p)
        assert len(p.known) == 2 and len(p.unknown) == 2
        for point in ((p.start[0], p.start[1]), p.ball, p.goal):
            assert min(o.point_distance(point) for o in p.obstacles) > HALF_DIAGONAL
    assert generate_problem(7) == generate_problem(7)


def test_generated_problems_are_hard_the_papers_way() -> None:
    fractions = measure_hardness(range(100))
    assert fractions["ball_blocked"] > 0.5
    assert fractions["goal_blocked"] > 0.5
    assert fractions["unknown_on_route"] > 0.5


def test_obstacle_counts_follow_the_settings() -> None:
    sim = RoverSim(SPEC, {"known_obstacles": 1, "unknown_obstacles": 3})
    sim.reset(2)
    assert (len(sim.problem.known), len(sim.problem.unknown)) == (1, 3)


def test_same_seed_and_actions_give_the_same_readings() -> None:
    def run() -> list[dict[str, float]]:
        sim = RoverSim(SPEC)
        out = [sim.reset(11)]
        rng = random.Random(5)
        for _ in range(80):
            out.append(sim.execute(rng.choice(SPEC.action_names)).after)
        return out

    assert run() == run()


# ---- errors ---------------------------------------------------------------------------------------


def test_an_unknown_setting_is_an_error_naming_it() -> None:
    with pytest.raises(SimulatorError, match="'gravity'"):
        RoverSim(SPEC, {"gravity": 9.8})
    with pytest.raises(SimulatorError, match="'tick_cap'"):
        RoverSim(SPEC, {"tick_cap": "lots"})
    with pytest.raises(SimulatorError, match="'known_obstacles'"):
        RoverSim(SPEC, {"known_obstacles": 1.5})


def test_sensor_mismatch_is_an_error_naming_the_sensors() -> None:
    fewer = dataclasses.replace(SPEC, sensors=SPEC.sensors[:-1])
    with pytest.raises(SimulatorError, match="at_goal"):
        RoverSim(fewer)
    more = dataclasses.replace(SPEC, sensors=SPEC.sensors + (Sensor("sonar", "bool", (0, 1)),))
    with pytest.raises(SimulatorError, match="sonar"):
        RoverSim(more)


def test_an_unknown_action_is_an_error() -> None:
    sim = RoverSim(SPEC)
    sim.reset(0)
    with pytest.raises(SimulatorError, match="'JUMP'"):
        sim.execute("JUMP")


def test_readings_before_any_problem_is_an_error() -> None:
    with pytest.raises(SimulatorError, match="reset"):
        RoverSim(SPEC).readings()
