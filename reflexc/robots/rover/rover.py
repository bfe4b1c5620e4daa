"""The rover simulator's sensors and actions: `RoverSim`, which turns a world into readings and moves."""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from typing import Callable, Mapping

from reflexc.errors import SimulatorError
from reflexc.ir import Quantization
from reflexc.logs.jsonl import Quantizer
from reflexc.robots.interface import CHANGED, GOAL, TIME, Movement, Setting
from reflexc.robots.rover.planner import Obstacle, Plan, Planner, Point, TangentGraph
from reflexc.robots.rover.world import (
    HALF_DIAGONAL,
    HALF_WIDTH,
    Contact,
    GenerationParams,
    Physics,
    Problem,
    generate_problem,
    rover_bounds,
)
from reflexc.spec.model import Spec

# Every setting the simulator takes: name -> (default, description). Documented in docs/guides/simulator.md.
SETTINGS: Mapping[str, tuple[object, str]] = {
    "field": (3.0, "side of the square walled field, m"),
    "known_obstacles": (2, "obstacles on the rover's map"),
    "unknown_obstacles": (2, "obstacles not on the map (the walls are not on it either)"),
    "tick_cap": (300, "most ticks one low-level action runs when no quantized state changes"),
    "step_budget": (
        200,
        "actions a collector spends on one problem before drawing the next (not used by RoverSim)",
    ),
    "dt": (0.02, "physics tick, s"),
    "speed": (0.3, "forward and backward speed, m/s"),
    "turn_rate": (90.0, "turning speed in place, deg/s"),
    "mark_radius": (0.1, "radius of a touch mark WO writes onto the map, m"),
    "plan_margin": (
        0.05,
        "room beyond PP's clearance that planned subgoals keep from map obstacles and walls, m",
    ),
    "potential_step": (0.3, "length of a potential-field step near obstacles, m"),
    "reach_hysteresis": (
        0.05,
        "how much nearer to map obstacles a target judged reachable may come before it reads unreachable, m",
    ),
    "rotate_margin": (0.02, "room beyond the half-diagonal that rotate_free asks for, m"),
    "touch_range": (0.005, "how near an obstacle a touch sensor fires, m"),
    "stall_ticks": (10, "ticks of (almost) no progress after which a movement counts as impossible"),
    "on_route": (0.8, "probability that a generated obstacle is centred near a straight leg of the route"),
    "min_leg": (1.2, "least straight distance start -> ball and ball -> goal in generated problems, m"),
}
# Faults the simulated robot can be given mid-run (reflexc learn --fault NAME --fault-at N), to
# show that knowledge checking notices a changed robot or world and learning recovers.
FAULTS: Mapping[str, str] = {
    "swap_turns": "TL and TR wired the wrong way round",
    "dead_touch": "the front-left touch sensor (contact codes 1 and 2) reports nothing",
    "slow_motors": "drive and turn at half speed",
    "big_obstacles": "new problems have obstacles 1.6 times as large",
}
_FAULT_SCALE = 1.6  # big_obstacles
_DEAD_CODES = (1, 2)  # dead_touch

_INT_SETTINGS = ("known_obstacles", "unknown_obstacles", "tick_cap", "step_budget", "stall_ticks")

# The sensors this simulator provides (specs/rover.rfx), and the values each discrete one can take.
SENSOR_VALUES: Mapping[str, tuple[int, ...] | None] = {
    "prev_move": (0, 1, 2, 3, 4),
    "tactile": tuple(range(-1, 9)),
    "ball_carried": (0, 1),
    "target_reachable": (0, 1),
    "map_updated": (0, 1),
    "target_angle": None,
    "target_distance": None,
    "rotate_free": (0, 1),
    "at_goal": (0, 1),
}
LOW_LEVEL = ("TL", "TR", "MF", "MB")
ACTIONS = LOW_LEVEL + ("WO", "PP", "PB")
_MOVE_CODE = {"TL": 1, "TR": 2, "MF": 3, "MB": 4}
# The order in which the per-tick stop test reads the sensors: the cheap ones first.
_STOP_ORDER = (
    "tactile",
    "map_updated",
    "ball_carried",
    "at_goal",
    "target_distance",
    "target_angle",
    "rotate_free",
    "target_reachable",
)

# A movement stalls when over `stall_ticks` it makes less than this share of the commanded progress,
# and a stall ends with the first tick that makes at least _UNSTALL of it.
_STALL = 0.25
_UNSTALL = 0.5


@dataclass(frozen=True)
class StepResult(Movement):
    """One executed action as the robot interface reports it, and whether it bumped into something."""

    collided: bool = False


@dataclass(frozen=True)
class MapMark:
    """Something drawn on the rover's map, for pictures.

    kind "touch": a touch mark WO wrote (the obstacle circle at `point`, `radius`; `touch` is
    where the rover touched). kind "subgoal": a subgoal PP set (`point`), the path it planned
    and the method ("direct", "tangent", "potential").
    """

    kind: str
    point: Point
    radius: float = 0.0
    touch: Point | None = None
    path: tuple[Point, ...] = ()
    method: str = ""


def contact_code(lx: float, ly: float, nx: float, ny: float) -> int:
    """The touch code of a contact at (lx, ly) with normal (nx, ny) toward the obstacle, rover frame.

    The rover frame has x forward and y to the left. Four corner sensors each feel their end
    face and their side: the normal says which face is pressed (end face when it points more
    along x than y, else side), the point says which half of that face, hence which corner.
    Numbered clockwise seen from above, starting front-left:
    1 front face/left half, 2 front face/right half, 3 right side/front half, 4 right side/rear
    half, 5 rear face/right half, 6 rear face/left half, 7 left side/rear half, 8 left side/front half.
    """
    if abs(nx) >= abs(ny):
        if nx > 0:
            return 1 if ly >= 0 else 2
        return 5 if ly < 0 else 6
    if ny < 0:
        return 3 if lx >= 0 else 4
    return 7 if lx < 0 else 8


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _zero_radius(q: Quantization | None) -> float:
    """The distance below which the spec's target_distance reads "0": the arrival radius."""
    if q is not None and q.kind == "bins" and q.labels and q.labels[0] == "0" and q.thresholds:
        return q.thresholds[0]
    if q is not None and q.kind == "sign":
        return q.deadband
    raise SimulatorError("sensor 'target_distance' needs a quantization whose lowest class is '0'")


def _classifier(q: Quantization) -> Callable[[float], str]:
    """`q.classify`, giving the same class for every reading: bins by bisection (the label after
    the thresholds not above x, which is the first threshold above it), when they are in order."""
    thresholds, labels = q.thresholds, q.labels
    if q.kind == "bins" and len(labels) == len(thresholds) + 1 and list(thresholds) == sorted(thresholds):
        return lambda x: labels[bisect_right(thresholds, x)]
    return q.classify


def _heading_miss(q: Quantization | None) -> float:
    """How far the heading line may miss a target whose angle reads "0": the spec's dead band."""
    return q.deadband if q is not None and q.kind == "sign" else 0.0


def resolve_settings(spec: Spec, settings: Mapping[str, object] | None) -> dict[str, object]:
    """Defaults, then the spec's `simulator rover` block, then `settings`; unknown names are errors."""
    out: dict[str, object] = {name: default for name, (default, _) in SETTINGS.items()}
    layers: list[Mapping[str, object]] = []
    if spec.simulator is not None and spec.simulator.name == "rover":
        layers.append(spec.simulator.settings)
    if settings is not None:
        layers.append(settings)
    for layer in layers:
        for name, value in layer.items():
            if name not in SETTINGS:
                raise SimulatorError(
                    f"unknown simulator setting {name!r}; the rover simulator takes: {', '.join(SETTINGS)}"
                )
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise SimulatorError(f"simulator setting {name!r} must be a number, not {value!r}")
            if name in _INT_SETTINGS and (not isinstance(value, int) or value < 0):
                raise SimulatorError(f"simulator setting {name!r} must be a whole number >= 0, not {value!r}")
            if name not in _INT_SETTINGS and not value > 0 and name != "on_route":
                raise SimulatorError(f"simulator setting {name!r} must be positive, not {value!r}")
            out[name] = value
    if not 0.0 <= float(out["on_route"]) <= 1.0:  # type: ignore[arg-type]
        raise SimulatorError(f"simulator setting 'on_route' must lie in [0, 1], not {out['on_route']!r}")
    if int(out["tick_cap"]) < 1 or int(out["stall_ticks"]) < 1:  # type: ignore[call-overload]
        raise SimulatorError("simulator settings 'tick_cap' and 'stall_ticks' must be at least 1")
    return out


def check_spec(spec: Spec) -> None:
    """The spec's sensors must be exactly this simulator's, with domains holding every value it reads."""
    names = set(spec.sensor_names)
    missing = [n for n in SENSOR_VALUES if n not in names]
    extra = [n for n in spec.sensor_names if n not in SENSOR_VALUES]
    if missing or extra:
        parts = []
        if missing:
            parts.append(f"the spec lacks sensor(s) {', '.join(missing)}")
        if extra:
            parts.append(f"the rover simulator cannot provide sensor(s) {', '.join(extra)}")
        raise SimulatorError("; ".join(parts))
    for s in spec.sensors:
        values = SENSOR_VALUES[s.name]
        if values is None:
            if s.quantization is None:
                raise SimulatorError(
                    f"sensor {s.name!r} is continuous in the rover simulator; give it a quantization"
                )
            continue
        if s.quantization is not None:
            raise SimulatorError(
                f"sensor {s.name!r} is discrete in the rover simulator; it takes no quantization"
            )
        lacking = [v for v in values if v not in s.domain]
        if lacking:
            raise SimulatorError(f"sensor {s.name!r}: the simulator reads {lacking}, which its domain lacks")
    unsupported = [a for a in spec.action_names if a not in ACTIONS]
    if unsupported:
        raise SimulatorError(f"the rover simulator has no action(s) {', '.join(unsupported)}")


class RoverSim:
    """The bundled rover simulator (Sec. 3.1 of the paper); see docs/guides/simulator.md for every decision.

    A robot of the robot interface (reflexc.robots.interface) that runs whole movements itself:
    `new_problem(seed)` draws a problem, `reset(problem)` (or `reset(seed)`) starts it,
    `execute(action)` runs one action until a quantized sensor changes, `readings()` gives the
    raw sensor readings. Everything random comes from the seed, so the same spec, settings,
    seed and action sequence give the same readings.
    """

    NAME = "rover"
    SENSORS = tuple(SENSOR_VALUES)
    ACTIONS = ACTIONS
    SETTINGS = {name: Setting(default, doc) for name, (default, doc) in SETTINGS.items()}  # type: ignore[arg-type]
    FAULTS = FAULTS
    STEP_BUDGET = 200
    DRAWS_EPISODES = True  # reflexc render-run draws its episodes (reflexc.runs.render)

    def __init__(self, spec: Spec, settings: Mapping[str, object] | None = None):
        check_spec(spec)
        self.spec = spec
        self.settings = resolve_settings(spec, settings)
        self._sensors = spec.sensors_ir()
        self._names = spec.sensor_names
        # prev_move (history=True) changes the moment an action starts, so it never ends one.
        self._watched = tuple(i for i, s in enumerate(self._sensors) if not s.history)
        self._quantize = Quantizer(self._sensors).readings
        # The stop test's view of the watched state: for each sensor it reads, in the order it
        # reads them, its place in the watched tuple (None: not watched); and the classifiers.
        place = {self._sensors[i].name: k for k, i in enumerate(self._watched)}
        self._stop_places = tuple(place.get(name) for name in _STOP_ORDER)
        quantized = {s.name: s.quantization for s in self._sensors if s.quantization is not None}
        self._classify_distance = _classifier(quantized["target_distance"])
        self._classify_angle = _classifier(quantized["target_angle"])
        self._dist_q = spec.sensor("target_distance").quantization
        self.arrival = _zero_radius(self._dist_q)
        # What a straight move planned by PP keeps from map obstacles: the rover drives with its
        # heading line up to the angle dead band off the target, so its sides sweep half its
        # width beyond that; and it turns in place where it stops, which takes the half-diagonal.
        self.clearance = max(
            HALF_DIAGONAL, HALF_WIDTH + _heading_miss(spec.sensor("target_angle").quantization)
        )
        st = self.settings
        self._dt = float(st["dt"])  # type: ignore[arg-type]
        self.fault: str | None = None
        self._speed = float(st["speed"])  # type: ignore[arg-type]
        self._turn = math.radians(float(st["turn_rate"]))  # type: ignore[arg-type]
        self._tick_cap = int(st["tick_cap"])  # type: ignore[call-overload]
        self._stall_ticks = int(st["stall_ticks"])  # type: ignore[call-overload]
        self._mark_radius = float(st["mark_radius"])  # type: ignore[arg-type]
        self._margin = float(st["plan_margin"])  # type: ignore[arg-type]
        self._pf_step = float(st["potential_step"])  # type: ignore[arg-type]
        self._hysteresis = float(st["reach_hysteresis"])  # type: ignore[arg-type]
        self._problem: Problem | None = None

    # ---- problems ----------------------------------------------------------------------------

    @classmethod
    def from_problem(
        cls, spec: Spec, problem: Problem, settings: Mapping[str, object] | None = None
    ) -> RoverSim:
        """A simulator set up on a given (e.g. hand-built) problem."""
        sim = cls(spec, settings)
        sim.load(problem)
        return sim

    def set_fault(self, name: str | None) -> None:
        """Give the robot a fault from FAULTS (None: healthy again); it applies from now on."""
        if name is not None and name not in FAULTS:
            raise SimulatorError(f"unknown fault {name!r}; the rover simulator has {', '.join(FAULTS)}")
        self.fault = name

    def generation_params(self) -> GenerationParams:
        st = self.settings
        return GenerationParams(
            obstacle_scale=_FAULT_SCALE if self.fault == "big_obstacles" else 1.0,
            field=float(st["field"]),  # type: ignore[arg-type]
            known_obstacles=int(st["known_obstacles"]),  # type: ignore[call-overload]
            unknown_obstacles=int(st["unknown_obstacles"]),  # type: ignore[call-overload]
            on_route=float(st["on_route"]),  # type: ignore[arg-type]
            min_leg=float(st["min_leg"]),  # type: ignore[arg-type]
            plan_margin=self._margin,
            arrival=self.arrival,
        )

    def new_problem(self, seed: int) -> Problem:
        """The problem of this seed (with big_obstacles, under the fault as it is now)."""
        return generate_problem(seed, self.generation_params())

    def reset(self, problem: int | Problem) -> dict[str, float]:
        """Start a problem, or the problem of a seed; the raw readings at its start."""
        self.load(self.new_problem(problem) if isinstance(problem, int) else problem)
        return self.readings()

    def reference(self) -> Callable[[Mapping[str, float]], str | None]:
        """The scripted rover that sees the true state (reflexc.robots.rover.reference)."""
        from reflexc.robots.rover.reference import oracle_policy

        return oracle_policy(self.spec, self)

    @property
    def step_budget(self) -> int:
        return int(self.settings["step_budget"])  # type: ignore[call-overload]

    def load(self, problem: Problem) -> dict[str, float]:
        """Start `problem` afresh: rover at its start, ball not carried, map = known obstacles."""
        self._problem = problem
        self._physics = Physics(
            problem,
            float(self.settings["touch_range"]),  # type: ignore[arg-type]
            float(self.settings["rotate_margin"]),  # type: ignore[arg-type]
        )
        self._carried = False
        self._subgoal: Point | None = None
        self._prev_move = 0
        self._code = 0
        self._stuck = False
        self._written: list[Point] = []  # touch points already on the map
        self._pending: list[tuple[Point, Point]] = []  # (touch point, normal) not yet written
        self._mark_shapes: list[Obstacle] = []
        self._planner: Planner | None = None
        self._tight_planner: Planner | None = None
        self._bases: tuple[TangentGraph | None, ...] = (None, None)  # of planner, tight_planner
        # The target PP could reach only with the tight planner, and the map it did so on: until
        # either changes, target_reachable judges it with the tight clearance too.
        self._tight: tuple[Point, int] | None = None
        # Hysteresis of target_reachable: the target last judged reachable by the full test, and
        # the map it was judged on. Any change of target or map needs the full test again.
        self._reach_memo: tuple[Point, int] | None = None
        self._map_version = 0
        self.trajectory: list[tuple[float, float, float]] = [self._physics.pose]
        self.marks: list[MapMark] = []
        self.last_plan: Plan | None = None
        # The readings after the last action, and their watched state.
        self._after: tuple[dict[str, float], tuple[object, ...]] | None = None
        self._update_contacts(collide=False)
        return self.readings()

    @property
    def problem(self) -> Problem:
        if self._problem is None:
            raise SimulatorError("no problem loaded: call reset(seed) or from_problem(spec, problem) first")
        return self._problem

    # ---- what the rover knows ----------------------------------------------------------------

    @property
    def pose(self) -> tuple[float, float, float]:
        return self._physics.pose

    @property
    def map_obstacles(self) -> tuple[Obstacle, ...]:
        """The rover's map: the known obstacles and the touch marks WO wrote."""
        return self.problem.known + tuple(self._mark_shapes)

    @property
    def planner(self) -> Planner:
        """PP's planner on the map: the clearance the rover needs, from obstacles and walls alike."""
        if self._planner is None:
            room = self.clearance + self._margin  # what graph vertices keep from obstacles
            self._planner = Planner(
                self.map_obstacles,
                self.clearance,
                self._margin,
                rover_bounds(self.problem.field, room - HALF_DIAGONAL),
                self.arrival,
                edge_room=self._margin / 2,  # as potential-field subgoals keep
                base=self._bases[0],
            )
        return self._planner

    @property
    def tight_planner(self) -> Planner:
        """PP's fallback where `planner` finds no way: the rover's turning circle, vertices up to it from walls."""
        if self._tight_planner is None:
            self._tight_planner = Planner(
                self.map_obstacles,
                HALF_DIAGONAL,
                self._margin,
                rover_bounds(self.problem.field),
                self.arrival,
                base=self._bases[1],
            )
        return self._tight_planner

    @property
    def final_target(self) -> Point:
        return self.problem.goal if self._carried else self.problem.ball

    @property
    def current_target(self) -> Point:
        """The subgoal PP set, else the final target (the ball before pickup, the goal after)."""
        return self._subgoal if self._subgoal is not None else self.final_target

    @property
    def subgoal(self) -> Point | None:
        return self._subgoal

    @property
    def ball_position(self) -> Point:
        if self._carried:
            x, y, _ = self.pose
            return (x, y)
        return self.problem.ball

    @property
    def solved(self) -> bool:
        """The goal state: the ball carried and the rover at the goal."""
        x, y, _ = self.pose
        return self._carried and self._arrived((x, y), self.problem.goal)

    def _arrived(self, p: Point, q: Point) -> bool:
        d = math.dist(p, q)
        return self._classify_distance(d) == "0" if self._dist_q is not None else d < self.arrival

    def readings(self) -> dict[str, float]:
        """Raw readings now: ints for discrete sensors, floats (metres) for continuous ones."""
        self.problem  # noqa: B018 - no problem loaded is the error to raise, before the physics is read
        return self._readings(self._physics.pose)

    def _readings(self, pose: tuple[float, float, float]) -> dict[str, float]:
        """readings() at the physics' pose now, `pose`, when the caller has just read it."""
        problem = self.problem
        x, y, h = pose
        p = (x, y)
        tx, ty = self.current_target
        d = math.hypot(tx - x, ty - y)
        theta = _wrap(math.atan2(ty - y, tx - x) - h) if d > 0 else 0.0
        # Cross-track miss of the heading line; a forward move keeps it constant (docs/guides/simulator.md).
        angle = d * math.sin(theta) if abs(theta) < math.pi / 2 else math.copysign(d, theta)
        tactile = -1 if self._stuck else self._code
        pending = 1 if self._pending else 0
        if pending or tactile != 0:
            reachable, self._reach_memo = 1, None
        else:
            reachable = 0 if self._clear_to((tx, ty), p) else 1
        values: dict[str, float] = {
            "prev_move": self._prev_move,
            "tactile": tactile,
            "ball_carried": 0 if self._carried else 1,
            "target_reachable": reachable,
            "map_updated": pending,
            "target_angle": float(angle),
            "target_distance": float(d),
            "rotate_free": 0 if self._physics.rotate_free() else 1,
            "at_goal": 0 if self._arrived(p, problem.goal) else 1,
        }
        return {name: values[name] for name in self._names}

    def _clear_to(self, target: Point, p: Point) -> bool:
        """The map test of target_reachable, with hysteresis for a target already judged reachable."""
        memo = (target, self._map_version)
        slack = self._hysteresis if self._reach_memo == memo else 0.0
        planner = self.tight_planner if self._tight == memo else self.planner
        clear = planner.clear(p, target, slack)
        self._reach_memo = memo if clear else None
        return clear

    def state(self) -> tuple[object, ...]:
        """The quantized state now, in spec order."""
        return self._quantize(self.readings())

    # ---- actions -----------------------------------------------------------------------------

    def execute(self, action: str) -> StepResult:
        """Run one action and report it (see docs/guides/simulator.md for what each action does)."""
        if action not in ACTIONS:
            raise SimulatorError(f"unknown action {action!r}; the rover simulator has {', '.join(ACTIONS)}")
        # Only execute() and load() change what the readings read: after the last action they
        # are what it reported (reading again would give the same, hysteresis memo included).
        if self._after is not None:
            before, start = dict(self._after[0]), self._after[1]
        else:
            before = self.readings()
            start = self._watch(before)
        ticks, collided = 0, False
        if action in LOW_LEVEL:
            ticks, collided = self._move(action, start)
        elif action == "WO":
            self._write_obstacles()
        elif action == "PP":
            self._plan_path()
        else:
            self._pick_ball()
        after = self.readings()
        end = self._watch(after)
        self._after = (dict(after), end)
        if self.solved:
            ended = GOAL
        elif start != end:
            ended = CHANGED
        else:
            ended = TIME  # the tick cap, a stall, or a high-level action that changed nothing
        return StepResult(before, after, action, ticks, ended, collided)

    def _watch(self, readings: Mapping[str, float]) -> tuple[object, ...]:
        state = self._quantize(readings)
        return tuple([state[i] for i in self._watched])

    def _move(self, action: str, start: tuple[object, ...]) -> tuple[int, bool]:
        """Tick until a quantized state (other than prev_move) changes from `start` (the watched
        state before), a subgoal is reached, or the cap."""
        speed = {"MF": self._speed, "MB": -self._speed}.get(action, 0.0)
        turn = {"TL": self._turn, "TR": -self._turn}.get(action, 0.0)
        if self.fault == "swap_turns":
            turn = -turn
        elif self.fault == "slow_motors":
            speed, turn = speed / 2, turn / 2
        commanded = abs(speed) * self._dt if speed else abs(turn) * self._dt
        direction = 1.0 if (speed > 0 or turn > 0) else -1.0
        self._prev_move = _MOVE_CODE[action]
        self._goal, self._final = self.problem.goal, self.final_target  # for _changed
        # What the position readings of the last tick that read as at the start read (position,
        # target, touches), and its target distance: see _changed.
        self._steady: tuple[tuple[float, ...], float] | None = None
        window: list[float] = []  # the stall detector's last `stall_ticks` progress figures
        n, unstall, stall = self._stall_ticks, _UNSTALL * commanded, _STALL * commanded * self._stall_ticks
        collided = False
        physics = self._physics
        step, dt, changed, classify = physics.step, self._dt, self._changed, self._classify_distance
        pi, tau, dist = math.pi, 2 * math.pi, math.dist
        ticks = 0
        x1, y1, h1 = physics.pose  # nothing but physics.step() moves the rover within the loop
        while ticks < self._tick_cap:
            ticks += 1
            x0, y0, h0 = x1, y1, h1
            x1, y1, h1 = step(speed, turn, dt)
            if speed:
                done = ((x1 - x0) * math.cos(h0) + (y1 - y0) * math.sin(h0)) * direction
            else:
                done = ((h1 - h0 + pi) % tau - pi) * direction  # _wrap(h1 - h0)
            # The stall detector: a movement that makes less than _STALL of the commanded progress
            # over `stall_ticks` ticks has stalled; a stall ends with a tick that makes _UNSTALL of it.
            if self._stuck and done >= unstall:
                self._stuck = False
            window.append(done)
            if len(window) > n:
                window.pop(0)
            stalled = len(window) == n and sum(window) < stall
            if stalled:
                self._stuck = True
            if physics.nothing_near():  # no touch: what _update_contacts makes of no contacts
                self._code = 0
            else:
                collided |= self._update_contacts(collide=True)
            handed_over = False
            # self._arrived((x1, y1), self._subgoal), written out
            if self._subgoal is not None and classify(dist((x1, y1), self._subgoal)) == "0":
                # Reaching a subgoal hands the target back to the final target; that is an event
                # the record must show, so it ends the action even if no class changed.
                self._subgoal = None
                handed_over = True
            if handed_over or stalled or changed((x1, y1, h1), start):
                break
        physics.stop()
        self.trajectory.append(physics.pose)
        return ticks, collided

    def _changed(self, pose: tuple[float, float, float], start: tuple[object, ...]) -> bool:
        """`self._watch(self._readings(pose)) != start`, the cheap readings first.

        Each reading is what `_readings` gives, by the same arithmetic; the first watched one
        whose class differs from `start` decides, so the costly ones (rotate_free, then
        target_reachable's map test) run only on a tick that changes no cheaper one. Skipping
        target_reachable on the tick that ends the movement leaves the same record: its only
        effect is the hysteresis memo, and `execute` reads the same pose again right after, with
        the memo as it stood (the test is monotone in its slack, so the answer is the same).
        """
        kt, km, kb, kg, kd, ka, kf, kr = self._stop_places
        tactile = -1 if self._stuck else self._code
        if kt is not None and tactile != start[kt]:
            return True
        pending = 1 if self._pending else 0
        if km is not None and pending != start[km]:
            return True
        if kb is not None and (0 if self._carried else 1) != start[kb]:
            return True
        x, y, h = pose
        p = (x, y)
        # current_target, read without its properties (the ball or goal is fixed within a movement).
        tx, ty = self._subgoal if self._subgoal is not None else self._final
        # The readings of the position alone (at_goal, target_distance, rotate_free and
        # target_reachable, which also reads the touches) are those of the last tick that read
        # them all as at the start, when all they read is the same: a turn in place.
        key = (x, y, tx, ty, pending, tactile)
        steady = self._steady
        again = steady is not None and steady[0] == key
        if again:
            d = steady[1]  # type: ignore[index]
        else:
            classify = self._classify_distance
            if kg is not None and (0 if classify(math.dist(p, self._goal)) == "0" else 1) != start[kg]:
                return True
            d = math.hypot(tx - x, ty - y)
            if d != d:  # NaN: the full quantizer says what it makes of it
                return self._watch(self._readings(pose)) != start
            if kd is not None and classify(d) != start[kd]:
                return True
        if ka is not None:
            # _wrap(atan2(...) - h), written out
            theta = (math.atan2(ty - y, tx - x) - h + math.pi) % (2 * math.pi) - math.pi if d > 0 else 0.0
            angle = d * math.sin(theta) if abs(theta) < math.pi / 2 else math.copysign(d, theta)
            if angle != angle:
                return self._watch(self._readings(pose)) != start
            if self._classify_angle(angle) != start[ka]:
                return True
        if again:
            return False
        if kf is not None and (0 if self._physics.rotate_free() else 1) != start[kf]:
            return True
        if pending or tactile != 0:
            reachable, self._reach_memo = 1, None
        else:
            # Asked again at the same position, target and memo, the map test answers the same
            # and leaves the memo as it is; so a turn in place need not ask it again.
            reachable = 0 if self._clear_to((tx, ty), p) else 1
        if kr is not None and reachable != start[kr]:
            return True
        self._steady = (key, d)
        return False

    def _update_contacts(self, collide: bool) -> bool:
        """Read the touch sensors; note touches of unmapped things. True when a new one was noted."""
        contacts = self._physics.contacts()
        if not contacts:  # most ticks
            self._code = 0
            return False
        body = self._physics.rover
        codes: list[int] = []
        new_touch = False
        h = self._physics.pose[2]
        cos_h, sin_h = math.cos(h), math.sin(h)
        for c in contacts:
            local = body.world_to_local(c.point)
            nx_, ny_ = c.normal
            code = contact_code(
                float(local.x), float(local.y), nx_ * cos_h + ny_ * sin_h, -nx_ * sin_h + ny_ * cos_h
            )
            if self.fault == "dead_touch" and code in _DEAD_CODES:
                continue  # the robot never learns of this touch
            codes.append(code)
            if c.what != "known" and not self._on_map(c):
                self._pending.append((c.point, c.normal))
                new_touch = True
        if not codes:
            self._code = 0
        elif self._code not in codes:
            if self._code == 0 and collide:
                # A new contact means the straight route to the subgoal was not free after all.
                self._subgoal = None
            self._code = min(codes)
        return new_touch

    def _on_map(self, c: Contact) -> bool:
        """A touch point within one mark radius of a written or pending touch point is already noted."""
        r, point, dist = self._mark_radius, c.point, math.dist
        for q in self._written:
            if dist(point, q) < r:
                return True
        for q, _ in self._pending:
            if dist(point, q) < r:
                return True
        return False

    def _write_obstacles(self) -> None:
        """WO: a circular mark for each touch not yet on the map; the map changes (new planner)."""
        if not self._pending:
            return
        r = self._mark_radius
        for (qx, qy), (nx_, ny_) in self._pending:
            # The circle lies beyond the touch point (along the contact normal, away from the rover),
            # so the mark stands for the obstacle and never covers the rover that touched it.
            centre = (qx + nx_ * r, qy + ny_ * r)
            self._mark_shapes.append(Obstacle.circle(centre[0], centre[1], r))
            self._written.append((qx, qy))
            self.marks.append(MapMark("touch", centre, r, touch=(qx, qy)))
        self._pending.clear()
        # The graphs of the map before these marks: the next planners extend them.
        self._bases = tuple(
            (p.built_graph if p is not None else None) or base
            for p, base in zip((self._planner, self._tight_planner), self._bases)
        )
        self._planner = None
        self._tight_planner = None
        self._map_version += 1

    def _plan_path(self) -> None:
        """PP: the final target when straight-line reachable on the map, else a reachable subgoal.

        With the clearance the rover needs first; where that leaves no way, with the tight one.
        """
        x, y, _ = self.pose
        plan = self.planner.plan((x, y), self.final_target, self._pf_step)
        tight = False
        if plan.subgoal is None:
            fallback = self.tight_planner.plan((x, y), self.final_target, self._pf_step)
            if fallback.subgoal is not None:
                plan, tight = fallback, True
        self.last_plan = plan
        if plan.subgoal is None:
            return
        self._subgoal = None if plan.method == "direct" else plan.subgoal
        self._tight = (self.current_target, self._map_version) if tight else None
        self.marks.append(MapMark("subgoal", plan.subgoal, path=plan.path, method=plan.method))

    def _pick_ball(self) -> None:
        """PB: only with the ball as current target and its distance reading "0"."""
        if self._carried or self._subgoal is not None:
            return
        x, y, _ = self.pose
        if self._arrived((x, y), self.problem.ball):
            self._carried = True
