"""The courier robot (reflexc/robots/courier.py) against its spec (specs/courier.rfx): problems from
the seed alone, numeric readings, known transitions that hold, a stale map, faults, and movements
that end where a quantized sensor changes."""

from __future__ import annotations

import copy
import math
import random
from pathlib import Path

import pytest

from reflexc.cli.main import main as reflexc_main
from reflexc.errors import SimulatorError
from reflexc.ir import ANY, UNCHANGED, State, quantize_readings
from reflexc.robots import CHANGED, GOAL, TIME, Movement, StepRobot
from reflexc.robots.collect import EVAL_STREAM, TRAIN_STREAM, problem_seed
from reflexc.robots.courier import Courier, Layout
from reflexc.spec import load_spec
from reflexc.spec.model import HIGH, KnownTransition, Spec

ROOT = Path(__file__).resolve().parent.parent
SPEC_PATH = ROOT / "specs" / "courier.rfx"


@pytest.fixture(scope="module")
def spec() -> Spec:
    return load_spec(SPEC_PATH)


def robot(spec: Spec, **settings: object) -> Courier:
    return Courier(spec, {**(spec.simulator.settings if spec.simulator else {}), **settings})


def layout_from(picture: str, heading: float = 0.0) -> Layout:
    """A hand-made problem: # wall, f furniture, b box (not on the map), D door in a wall that
    runs north-south, @ start, k key, p parcel, d drop; the first row is the top. The door's
    approach cell is on the start's side."""
    rows = picture.strip().splitlines()
    height, width = len(rows), len(rows[0])
    cells: dict[str, set[tuple[int, int]]] = {}
    for r, row in enumerate(rows):
        for x, ch in enumerate(row):
            cells.setdefault(ch, set()).add((x, height - 1 - r))
    (door,) = cells["D"]
    (start,) = cells["@"]
    side = -1 if start[0] < door[0] else 1
    return Layout(
        width=width,
        height=height,
        walls=frozenset(cells["#"]),
        furniture=frozenset(cells.get("f", set())),
        boxes=frozenset(cells.get("b", set())),
        door=door,
        approach=(door[0] + side, door[1]),
        beyond=(door[0] - side, door[1]),
        start=(start[0] + 0.5, start[1] + 0.5, heading),
        key=next(iter(cells["k"])),
        parcel=next(iter(cells["p"])),
        drop=next(iter(cells["d"])),
    )


# A box right ahead of the courier (facing east), the key behind it; the door below the key.
BOX_AHEAD = """
############
#........#.#
#@.b....k#p#
#....d...D.#
############
"""
BOX = (3, 2)


def state(spec: Spec, readings: dict[str, float]) -> State:
    return quantize_readings(spec.sensors_ir(), readings)


def random_walk(spec: Spec, moves: int, seed: int, fault: str | None = None) -> list[Movement]:
    """Uniform random movements over the spec's actions, a new problem every 60 movements."""
    r = robot(spec)
    r.set_fault(fault)
    rng = random.Random(seed)
    out = []
    for n in range(moves):
        if n % 60 == 0 or r.solved:
            r.reset(r.new_problem(problem_seed(TRAIN_STREAM, seed, n)))
        out.append(r.execute(rng.choice(spec.action_names)))
    return out


def known_transition_holds(spec: Spec, known: KnownTransition, before: State, after: State) -> bool:
    """Whether a movement from `before` to `after` (quantized) is what a known transition says:
    its pre held, named post literals hold (`*`: anything), every other sensor is unchanged."""
    names = spec.sensor_names
    if not known.pre.holds(names, before):
        return False
    for k, name in enumerate(names):
        lit = known.post.get(name)
        if lit is None or lit.op == UNCHANGED:
            if not spec.sensors[k].history and before[k] != after[k]:
                return False
        elif lit.op != ANY and not lit.holds(after[k]):
            return False
    return True


# ---- the class and its declarations -----------------------------------------------------------


def test_declarations_match_the_spec(spec: Spec) -> None:
    assert issubclass(Courier, StepRobot)
    assert Courier.NAME == "courier" == spec.name == spec.simulator.name  # type: ignore[union-attr]
    assert Courier.SENSORS == spec.sensor_names
    assert Courier.ACTIONS == spec.action_names
    assert "step_budget" in Courier.SETTINGS and len(Courier.FAULTS) >= 2
    assert set(spec.simulator.settings) <= set(Courier.SETTINGS)  # type: ignore[union-attr]
    assert robot(spec).step_budget == 250 and Courier.STEP_BUDGET == 250


def test_the_spec_passes_check(capsys: pytest.CaptureFixture[str]) -> None:
    assert reflexc_main(["check", str(SPEC_PATH)]) == 0
    assert "courier.rfx: ok" in capsys.readouterr().out


def test_unknown_setting_and_fault_are_refused(spec: Spec) -> None:
    with pytest.raises(SimulatorError, match="unknown courier setting 'radus'"):
        robot(spec, radus=0.3)
    with pytest.raises(SimulatorError, match="must be a whole number"):
        robot(spec, unknown_obstacles=2.5)
    with pytest.raises(SimulatorError, match="no fault 'flat_tyre'"):
        robot(spec).set_fault("flat_tyre")


# ---- problems and readings ----------------------------------------------------------------------


def test_problems_come_from_the_seed_alone(spec: Spec) -> None:
    a, b = robot(spec), robot(spec)
    seeds = [problem_seed(EVAL_STREAM, 4, i) for i in range(20)]
    assert [a.new_problem(s) for s in seeds] == [b.new_problem(s) for s in reversed(seeds)][::-1]
    layouts = {a.new_problem(s) for s in seeds}
    assert len(layouts) == 20  # and they differ
    for lay in layouts:
        assert len(lay.boxes) == 5 and len(lay.furniture) == 3
        assert not lay.boxes & {lay.key, lay.parcel, lay.drop, lay.approach, lay.beyond, lay.door}


def test_the_same_seed_and_actions_give_the_same_readings(spec: Spec) -> None:
    one, two = random_walk(spec, 150, seed=5), random_walk(spec, 150, seed=5)
    assert [(m.before, m.after, m.ticks, m.ended) for m in one] == [
        (m.before, m.after, m.ticks, m.ended) for m in two
    ]


def test_every_reading_is_a_number_of_its_kind(spec: Spec) -> None:
    continuous = {s.name for s in spec.sensors if s.quantization is not None}
    domains = {s.name: s.domain for s in spec.sensors}
    for m in random_walk(spec, 300, seed=6):
        for readings in (m.before, m.after):
            assert set(readings) == set(Courier.SENSORS)
            for name, value in readings.items():
                if name in continuous:
                    assert type(value) is float and math.isfinite(value)
                else:
                    assert type(value) is int and value in domains[name], (name, value)


# ---- known transitions, the stale map and the plan action ---------------------------------------


def test_high_level_actions_do_what_their_known_transitions_say(spec: Spec) -> None:
    known = {a.name: a.transition for a in spec.actions if a.level == HIGH and a.transition is not None}
    collision = spec.events[0].transition
    checked: dict[str, int] = {}
    for m in random_walk(spec, 1500, seed=7):
        if m.action not in known:
            if m.before["map_updated"] == 0 and m.after["map_updated"] == 1 and m.before["tactile"] == 0:
                # A box not on the map touched: the known collision event.
                assert collision.post.holds(spec.sensor_names, state(spec, m.after))
                checked["collision"] = checked.get("collision", 0) + 1
            continue
        before, after = state(spec, m.before), state(spec, m.after)
        if not known[m.action].pre.holds(spec.sensor_names, before):
            assert before[1:] == after[1:], f"{m.action} changed something though its pre does not hold"
            continue
        assert known_transition_holds(spec, known[m.action], before, after), (m.action, before, after)
        checked[m.action] = checked.get(m.action, 0) + 1
    assert checked.get("WO", 0) >= 5 and checked.get("PP", 0) >= 20 and checked.get("collision", 0) >= 5


def test_touching_a_box_makes_the_map_stale_and_plan_refreshes_the_route(spec: Spec) -> None:
    r = robot(spec)
    names = spec.sensor_names
    collision = spec.events[0].transition
    wo, pp = spec.action("WO").transition, spec.action("PP").transition
    assert wo is not None and pp is not None
    start = r.reset(layout_from(BOX_AHEAD))
    assert start["tactile"] == 0 and start["map_updated"] == 0 and start["target_reachable"] == 0

    bump = r.execute("MF")  # drives into the box ahead, which is not on the map
    before, after = state(spec, bump.before), state(spec, bump.after)
    assert bump.ended == CHANGED and bump.after["tactile"] == 1
    assert collision.pre.holds(names, before) and collision.post.holds(names, after)
    assert bump.after["map_updated"] == 1 and bump.after["target_reachable"] == 1
    assert r.pending == {BOX} and not r.on_map(BOX)

    write = r.execute("WO")
    assert known_transition_holds(spec, wo, state(spec, write.before), state(spec, write.after))
    assert write.after["map_updated"] == 0 and r.on_map(BOX) and not r.pending

    back = r.execute("MB")
    assert back.after["tactile"] == 0 and back.after["target_reachable"] == 1  # the box is in the way
    plan = r.execute("PP")
    assert known_transition_holds(spec, pp, state(spec, plan.before), state(spec, plan.after))
    assert plan.after["target_reachable"] == 0 and r.subgoal is not None  # a waypoint round the box
    assert plan.after["target_angle"] != plan.before["target_angle"]


def test_touching_a_wall_on_the_map_leaves_the_map_current(spec: Spec) -> None:
    r = robot(spec)
    r.reset(layout_from(BOX_AHEAD, heading=math.pi))  # facing the west wall
    bump = r.execute("MF")
    assert bump.after["tactile"] == 1 and bump.after["map_updated"] == 0
    assert bump.after["target_reachable"] == 1  # touching something: no straight route claimed
    assert r.execute("MF").after["tactile"] == -1  # pushing on gets nowhere


def test_reaching_a_waypoint_hands_the_target_back(spec: Spec) -> None:
    r = robot(spec)
    policy = r.reference()
    readings = r.reset(layout_from(BOX_AHEAD))
    handed = 0
    for _ in range(60):
        had = r.subgoal
        m = r.execute(policy(readings) or "MF")
        readings = m.after
        if had is not None and r.subgoal is None and m.action in ("MF", "MB") and m.after["tactile"] == 0:
            handed += 1
            assert m.after["target_distance"] >= r.arrival  # "0" is kept for the final target
        if r.key_held:
            break
    assert r.key_held and handed >= 1


# ---- movements ----------------------------------------------------------------------------------


def test_movements_end_when_a_quantized_sensor_changes(spec: Spec) -> None:
    sensors = spec.sensors_ir()
    watched = [k for k, s in enumerate(sensors) if not s.history]
    r = robot(spec)
    rng = random.Random(8)
    r.reset(r.new_problem(problem_seed(TRAIN_STREAM, 8, 0)))
    replayed = 0
    for _ in range(120):
        action = rng.choice(("TL", "TR", "MF", "MB", "PP", "WO"))
        twin = copy.deepcopy(r)
        m = r.execute(action)
        before, after = state(spec, m.before), state(spec, m.after)
        changed = any(before[k] != after[k] for k in watched)
        assert changed == (m.ended in (CHANGED, GOAL))
        if m.ended == CHANGED and m.action in ("TL", "TR", "MF", "MB") and m.ticks > 1:
            # One step fewer changes nothing yet: the movement ended at the first change.
            for _ in range(m.ticks - 1):
                mid = twin.step(action)
            assert all(before[k] == state(spec, mid)[k] for k in watched)
            replayed += 1
        if m.ended == TIME and m.action in ("MF", "MB"):
            assert m.ticks <= Courier.MAX_TICKS
    assert replayed >= 20


def test_a_turn_reaches_the_dead_band_and_a_drive_from_it_arrives(spec: Spec) -> None:
    r = robot(spec)
    open_room = BOX_AHEAD.replace("b", ".")
    readings = r.reset(layout_from(open_room, heading=2.0))
    turn = r.execute("TR")
    assert turn.ended == CHANGED and abs(turn.after["target_angle"]) <= 0.1
    drive = r.execute("MF")
    assert drive.after["target_distance"] < r.arrival and drive.ended == CHANGED
    assert r.execute("PK").after["key_held"] == 0 and readings["key_held"] == 1


# ---- the reference policy and the faults --------------------------------------------------------


def solve(r: Courier, seed: int, budget: int = 400) -> int:
    """Commands the reference took (budget + 1: not solved)."""
    readings = r.reset(r.new_problem(problem_seed(EVAL_STREAM, 9, seed)))
    policy = r.reference()
    for n in range(budget):
        action = policy(readings)
        if action is None:
            return n
        m = r.execute(action)
        readings = m.after
        if m.solved:
            return n + 1
    return budget + 1


def test_the_reference_solves_nearly_every_problem(spec: Spec) -> None:
    r = robot(spec)
    commands = [solve(r, i) for i in range(12)]
    assert sum(c <= 400 for c in commands) >= 11


def test_swapped_turns_turn_the_other_way(spec: Spec) -> None:
    r = robot(spec)
    r.reset(layout_from(BOX_AHEAD))
    r.execute("TL")
    healthy = r.heading
    r.set_fault("swap_turns")
    r.reset(layout_from(BOX_AHEAD))
    r.execute("TL")
    assert healthy > 0 > r.heading


def test_a_dead_bumper_feels_no_box_ahead(spec: Spec) -> None:
    r = robot(spec)
    r.set_fault("dead_bumper")
    r.reset(layout_from(BOX_AHEAD))
    bump = r.execute("MF")  # drives up to the box unaware, then pushes against it
    assert bump.after["tactile"] == -1 and bump.after["map_updated"] == 0 and not r.pending
    healthy = robot(spec)
    healthy.reset(layout_from(BOX_AHEAD))
    assert healthy.execute("MF").after["tactile"] == 1 and healthy.pending == {BOX}


def test_a_forgetful_map_lets_the_courier_bump_the_same_box_again(spec: Spec) -> None:
    bumps = {}
    for fault in (None, "forgetful_map"):
        r = robot(spec)
        r.set_fault(fault)
        readings = r.reset(layout_from(BOX_AHEAD))
        policy = r.reference()
        n = 0
        for _ in range(40):
            m = r.execute(policy(readings) or "MF")
            n += m.before["map_updated"] == 0 and m.after["map_updated"] == 1
            readings = m.after
        bumps[fault] = n
    assert bumps[None] == 1 and bumps["forgetful_map"] >= 3


def test_each_fault_changes_what_random_movements_see(spec: Spec) -> None:
    healthy = [(m.before, m.after) for m in random_walk(spec, 400, seed=10)]
    for fault in Courier.FAULTS:
        faulty = [(m.before, m.after) for m in random_walk(spec, 400, seed=10, fault=fault)]
        assert faulty != healthy, fault
