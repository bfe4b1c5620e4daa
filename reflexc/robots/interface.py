"""The robot interface (docs/reference/interfaces.md section 3): what a robot gives reflexc.

A robot is a class. Its class attributes declare it, so `reflexc check` can validate a spec
against it without building one; an instance runs problems:

    class Gripper(StepRobot):
        NAME = "gripper"
        SENSORS = ("holding", "jaw", ...)      # the readings it gives, by name
        ACTIONS = ("open", "close", ...)       # the actions it takes
        SETTINGS = {"slip": Setting(0.05, "chance per move that a held block slips")}
        FAULTS = {"weak_grip": "the jaw closes on nothing half the time"}   # optional

        def new_problem(self, seed): ...       # a problem, drawn from the seed alone
        def start(self, problem): ...          # set it up; the readings
        def step(self, action): ...            # one primitive step of an action; the readings

reflexc builds it as `Robot(spec, settings)`, with the spec it learns for and the spec's
`simulator` settings (defaults filled in). A movement runs from the moment an action is
chosen until a quantized sensor that is not a history sensor changes, the goal holds, or the
robot's own time limit; reflexc does the quantizing (the spec says how), so StepRobot repeats
`step` and stops on `moved`. A robot that runs whole movements itself (the rover) implements
`execute` directly and reports how each ended.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

from reflexc.errors import ReflexcError, SimulatorError
from reflexc.ir import SensorIR, quantize_readings
from reflexc.spec.model import Spec

INTERFACE_VERSION = 1

# How a movement ended.
CHANGED = "changed"  # a quantized sensor (not a history one) changed
TIME = "time"  # the robot's own limit on one movement ran out first
GOAL = "goal"  # the task is done
ENDINGS = (CHANGED, TIME, GOAL)

Readings = Mapping[str, float]
Policy = Callable[[Readings], "str | None"]


@dataclass(frozen=True)
class Setting:
    """One key a spec's `simulator NAME { key = value }` block may set: its default and meaning."""

    default: int | float | bool | str
    doc: str


@dataclass(frozen=True)
class Movement:
    """One action, run until it ended: the readings before and after, and how it ended."""

    before: dict[str, float]
    after: dict[str, float]
    action: str
    ticks: int  # primitive steps (or simulator ticks) it ran
    ended: str  # one of ENDINGS

    @property
    def solved(self) -> bool:
        return self.ended == GOAL


class Drivable(Protocol):
    """What a run needs of a robot: problems, a reset, movements and whether the task is done."""

    @property
    def solved(self) -> bool: ...

    def new_problem(self, seed: int) -> Any: ...

    def reset(self, problem: Any) -> Mapping[str, float]: ...

    def execute(self, action: str) -> Movement: ...


class Robot:
    """The interface every robot offers reflexc; subclass StepRobot rather than this for a new one."""

    NAME: ClassVar[str] = "robot"
    SENSORS: ClassVar[tuple[str, ...]] = ()
    ACTIONS: ClassVar[tuple[str, ...]] = ()
    SETTINGS: ClassVar[Mapping[str, Setting]] = {}
    FAULTS: ClassVar[Mapping[str, str]] = {}
    # Movements per problem before reflexc gives the problem up and draws the next.
    STEP_BUDGET: ClassVar[int] = 200

    def __init__(self, spec: Spec, settings: Mapping[str, Any]):
        self.spec = spec
        self.settings = dict(settings)
        self.fault: str | None = None
        self.solved = False

    @property
    def step_budget(self) -> int:
        return int(self.settings.get("step_budget", self.STEP_BUDGET))

    @classmethod
    def resolve_settings(cls, settings: Mapping[str, Any]) -> dict[str, Any]:
        """SETTINGS' defaults, overridden by `settings`; a name it does not declare is an error."""
        unknown = sorted(set(settings) - set(cls.SETTINGS))
        if unknown:
            raise SimulatorError(
                f"robot {cls.NAME} has no setting {unknown[0]!r}; its settings: {', '.join(cls.SETTINGS)}"
            )
        resolved: dict[str, Any] = {name: s.default for name, s in cls.SETTINGS.items()}
        resolved.update(settings)
        return resolved

    def new_problem(self, seed: int) -> Any:
        """A problem drawn from `seed` alone: the same seed, the same problem."""
        raise NotImplementedError

    def reset(self, problem: Any) -> dict[str, float]:
        """Set the problem up; the readings at its start."""
        raise NotImplementedError

    def execute(self, action: str) -> Movement:
        """Run `action` as one movement; what it did."""
        raise NotImplementedError

    def set_fault(self, name: str | None) -> None:
        """Give the robot one of FAULTS from now on (None: healthy again)."""
        if name is not None and name not in self.FAULTS:
            known = ", ".join(self.FAULTS) or "none"
            raise SimulatorError(f"robot {self.NAME} has no fault {name!r}; its faults: {known}")
        self.fault = name

    def reference(self) -> Policy | None:
        """A scripted policy that may look at the true state (the ceiling of what the robot's
        actions achieve), or None when the robot has none."""
        return None


def check_readings(robot: str, sensors: Sequence[SensorIR], raw: Any, call: str) -> dict[str, float]:
    """The readings of `sensors` in `raw`, in the robot's own order (a log's bytes follow it),
    once each is a finite number its sensor's quantization accepts; else a SimulatorError that
    names the robot, the call and the sensor."""
    where = f"robot {robot}: {call}"
    if not isinstance(raw, Mapping):
        raise SimulatorError(f"{where} returned {type(raw).__name__}, not readings {{sensor: number}}")
    for s in sensors:
        if s.name not in raw:
            raise SimulatorError(f"{where} gave no reading for sensor {s.name!r}")
        value = raw[s.name]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise SimulatorError(f"{where}: sensor {s.name!r} read {value!r}, not a finite number")
    names = {s.name for s in sensors}
    out = {key: raw[key] for key in raw if key in names}
    try:
        quantize_readings(sensors, out)
    except (KeyError, ValueError) as exc:
        raise SimulatorError(f"{where}: {exc.args[0] if exc.args else exc}") from None
    return out


def quantized_change(spec: Spec) -> Callable[[Readings, Readings], bool]:
    """Whether a sensor that is not a history sensor reads differently once quantized."""
    sensors = spec.sensors_ir()
    watched = [i for i, s in enumerate(sensors) if not s.history]

    def moved(before: Readings, after: Readings) -> bool:
        a, b = quantize_readings(sensors, before), quantize_readings(sensors, after)
        return any(a[i] != b[i] for i in watched)

    return moved


def goal_test(spec: Spec) -> Callable[[Readings], bool]:
    """Whether the spec's goal holds at these readings."""
    sensors = spec.sensors_ir()
    names = spec.sensor_names

    def done(readings: Readings) -> bool:
        return spec.goal.holds(names, quantize_readings(sensors, readings))

    return done


class StepRobot(Robot):
    """A robot given by one primitive step; reflexc runs the movement loop.

    Implement `new_problem(seed)`, `start(problem)` and `step(action)`; `execute` repeats `step`
    until a quantized sensor that is not a history sensor changes (`ended` "changed"), the
    goal holds ("goal"; `at_goal` says, by default the spec's goal), or `max_ticks(action)`
    steps ran ("time"; MAX_TICKS unless the robot says otherwise, and earlier when `stuck`
    says the movement gets nowhere). A history sensor (say, the last action) may change at the first step without
    ending the movement.
    """

    MAX_TICKS: ClassVar[int] = 50

    def __init__(self, spec: Spec, settings: Mapping[str, Any]):
        super().__init__(spec, settings)
        self._moved = quantized_change(spec)
        self._goal = goal_test(spec)
        self._sensors = spec.sensors_ir()
        self._readings: dict[str, float] = {}

    def _checked(self, call: str, run: Callable[[], Any]) -> dict[str, float]:
        """What `run` returns, checked as readings; an exception names the robot and the call."""
        try:
            raw = run()
        except ReflexcError:
            raise
        except Exception as exc:  # the robot's own code may raise anything
            raise SimulatorError(f"robot {self.NAME}: {call} raised {type(exc).__name__}: {exc}") from None
        return check_readings(self.NAME, self._sensors, raw, call)

    def start(self, problem: Any) -> Readings:
        raise NotImplementedError

    def step(self, action: str) -> Readings:
        raise NotImplementedError

    def at_goal(self, readings: Readings) -> bool:
        return self._goal(readings)

    def max_ticks(self, action: str) -> int:
        """The most steps one movement by `action` runs: MAX_TICKS (a one-step routine says 1)."""
        return self.MAX_TICKS

    def begin(self, action: str) -> None:
        """Called as a movement by `action` starts; nothing by default."""

    def stuck(self, action: str) -> bool:
        """Called after each step that changed nothing quantized: whether the movement gets
        nowhere and ends now ("time") rather than after max_ticks steps; no by default."""
        return False

    def reset(self, problem: Any) -> dict[str, float]:
        self._readings = self._checked("start()", lambda: self.start(problem))
        self.solved = self.at_goal(self._readings)
        return dict(self._readings)

    def execute(self, action: str) -> Movement:
        before = dict(self._readings)
        after = before
        ended = TIME
        ticks = 0
        self.begin(action)
        limit = self.max_ticks(action)
        while ticks < limit:
            after = self._checked(f"step({action!r})", lambda: self.step(action))
            ticks += 1
            if self.at_goal(after):
                ended = GOAL
                break
            if self._moved(before, after):
                ended = CHANGED
                break
            if self.stuck(action):
                break
        self._readings = after
        self.solved = ended == GOAL
        return Movement(before, after, action, ticks, ended)
