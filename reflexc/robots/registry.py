"""Which robot a spec runs on: the registry of robot classes, and the checked robot every run drives.

A spec's `simulator NAME { key = value }` names a registered robot: a bundled one (BUNDLED),
or one a pip-installed package adds under the entry-point group `reflexc.robots`. It may
instead name a class directly, `simulator "path/to/robot.py:MyRobot" {}` (a path relative to
the spec's folder) or `simulator "package.module:MyRobot" {}`; `--robot` on the command line
overrides the spec either way. `check_robot` validates the name, every setting and the
sensors and actions against what the robot declares; `open_robot` builds it wrapped in
CheckedRobot, which turns whatever a robot does wrong into one clear error naming the robot,
the call and the sensor or action.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Mapping
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from reflexc.errors import Position, ReflexcError, SimulatorError
from reflexc.logs.jsonl import Quantizer
from reflexc.robots.interface import ENDINGS, Movement, Policy, check_readings
from reflexc.spec.model import Spec

ENTRY_POINTS = "reflexc.robots"
BUNDLED: Mapping[str, str] = {
    "rover": "reflexc.robots.rover:RoverSim",
    "gripper": "reflexc.robots.gripper:Gripper",
    "thermostat": "reflexc.robots.thermostat:Thermostat",
    "courier": "reflexc.robots.courier:Courier",
    "doorkey": "reflexc.robots.doorkey:DoorKey",
}
DECLARED = ("NAME", "SENSORS", "ACTIONS", "SETTINGS")


def registered() -> dict[str, str]:
    """Every robot name a spec may give, and the class it stands for ("module:Class")."""
    found = dict(BUNDLED)
    for point in entry_points(group=ENTRY_POINTS):
        found.setdefault(point.name, point.value)
    return found


def _suggest(name: str, names: list[str]) -> str:
    close = difflib.get_close_matches(name, names, n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _import_target(target: str, spec: Spec, where: Position | None) -> Any:
    """The object "module:Name" or "path/to/file.py:Name" names."""
    module_name, sep, attr = target.rpartition(":")
    if not sep or not module_name or not attr:
        raise ReflexcError(
            f"robot {target!r}: give a registered name, or FILE.py:Class or module:Class", where
        )
    try:
        if module_name.endswith(".py"):
            path = Path(module_name)
            if not path.is_absolute():
                base = Path(spec.source_path).parent if spec.source_path != "<spec>" else Path.cwd()
                path = base / path if (base / path).exists() else Path.cwd() / path
            if not path.is_file():
                raise ReflexcError(f"robot {target!r}: no such file {path}", where)
            # One module name per file, the same in every process (str hashes are salted per run).
            name = "reflexc_robot_" + hashlib.sha256(str(path.resolve()).encode()).hexdigest()[:16]
            loader_spec = importlib.util.spec_from_file_location(name, path)
            assert loader_spec is not None and loader_spec.loader is not None
            module = importlib.util.module_from_spec(loader_spec)
            sys.modules[name] = module  # dataclasses and pickling look the module up by name
            loader_spec.loader.exec_module(module)
        else:
            module = importlib.import_module(module_name)
    except ReflexcError:
        raise
    except Exception as exc:  # a user's module may raise anything while it loads
        raise ReflexcError(
            f"robot {target!r}: importing {module_name} failed ({type(exc).__name__}: {exc})", where
        ) from None
    found = getattr(module, attr, None)
    if found is None:
        raise ReflexcError(f"robot {target!r}: {module_name} has no {attr}", where)
    return found


def robot_class(spec: Spec, override: str | None = None) -> Any:
    """The robot class for this spec: `override` (the --robot option) or the spec's simulator."""
    binding = spec.simulator
    name = override if override is not None else binding.name if binding is not None else None
    where = None if override is not None or binding is None else binding.position
    if name is None:
        raise ReflexcError(
            f"{spec.source_path}: the spec names no robot; add `simulator NAME {{}}` "
            f"(one of {', '.join(sorted(registered()))}) or pass --robot FILE.py:Class"
        )
    known = registered()
    if ":" in name:
        cls = _import_target(name, spec, where)
    elif name in known:
        cls = _import_target(known[name], spec, where)
    else:
        raise ReflexcError(
            f"no robot named '{name}'{_suggest(name, list(known))}; the robots are "
            f"{', '.join(sorted(known))}, or give FILE.py:Class",
            where,
        )
    missing = [attr for attr in DECLARED if not hasattr(cls, attr)]
    if missing or not callable(cls):
        raise ReflexcError(
            f"robot {name!r} is not a reflexc robot: it lacks {', '.join(missing) or 'a constructor'} "
            "(docs/reference/interfaces.md section 3)",
            where,
        )
    return cls


def check_robot(spec: Spec, override: str | None = None) -> Any:
    """The spec's robot class, once its settings, sensors and actions fit what it declares."""
    cls = robot_class(spec, override)
    binding = spec.simulator
    declared: Mapping[str, Any] = cls.SETTINGS
    if binding is not None and override is None:
        for key in binding.settings:
            if key not in declared:
                raise ReflexcError(
                    f"robot {cls.NAME} has no setting '{key}'{_suggest(key, list(declared))}; "
                    f"its settings are {', '.join(declared) or 'none'}",
                    binding.positions.get(key, binding.position),
                )
    lacking = [s for s in spec.sensor_names if s not in cls.SENSORS]
    if lacking:
        raise ReflexcError(
            f"robot {cls.NAME} gives no reading for sensor(s) {', '.join(lacking)}; "
            f"it reads {', '.join(cls.SENSORS)}"
        )
    unknown = [a for a in spec.action_names if a not in cls.ACTIONS]
    if unknown:
        raise ReflexcError(
            f"robot {cls.NAME} has no action(s) {', '.join(unknown)}; its actions are {', '.join(cls.ACTIONS)}"
        )
    return cls


def robot_settings(spec: Spec, cls: Any, override: str | None = None) -> dict[str, Any]:
    """The robot's settings: its defaults, then the spec's (unless --robot replaced the spec's robot)."""
    settings = {key: setting.default for key, setting in cls.SETTINGS.items()}
    if spec.simulator is not None and override is None:
        settings.update(spec.simulator.settings)
    return settings


def open_robot(
    spec: Spec,
    override: str | None = None,
    fault: str | None = None,
    settings: Mapping[str, Any] | None = None,
) -> CheckedRobot:
    """The spec's robot, built and checked, with `fault` (one of its FAULTS) when given, and
    `settings` over the spec's."""
    cls = check_robot(spec, override)
    resolved = robot_settings(spec, cls, override)
    for key in settings or {}:
        if key not in cls.SETTINGS:
            raise ReflexcError(f"robot {cls.NAME} has no setting '{key}'{_suggest(key, list(cls.SETTINGS))}")
    resolved.update(settings or {})
    try:
        robot = cls(spec, resolved)
    except ReflexcError:
        raise
    except Exception as exc:
        raise SimulatorError(f"robot {cls.NAME}: building it failed ({type(exc).__name__}: {exc})") from None
    checked = CheckedRobot(robot, spec)
    checked.set_fault(fault)
    return checked


class CheckedRobot:
    """A robot whose every answer is checked against the spec before reflexc uses it.

    Readings must name every spec sensor with a number its quantization accepts (extra
    readings are dropped); a movement must say how it ended; an action must be the spec's.
    Anything else, or an exception from the robot's own code, is a SimulatorError naming the
    robot, the call and the sensor or action. Other attributes are the robot's own.
    """

    def __init__(self, robot: Any, spec: Spec):
        self.robot = robot
        self.spec = spec
        self.name = str(getattr(robot, "NAME", type(robot).__name__))
        self._sensors = spec.sensors_ir()
        self._fast = Quantizer(self._sensors).fast
        self._actions = set(spec.action_names)
        self._last: Movement | None = None

    def __getattr__(self, name: str) -> Any:
        return getattr(self.robot, name)

    @property
    def faults(self) -> Mapping[str, str]:
        return dict(getattr(self.robot, "FAULTS", {}))

    @property
    def settings(self) -> Mapping[str, Any]:
        return dict(getattr(self.robot, "settings", {}))

    @property
    def step_budget(self) -> int:
        return int(getattr(self.robot, "step_budget", getattr(self.robot, "STEP_BUDGET", 200)))

    @property
    def solved(self) -> bool:
        return bool(getattr(self.robot, "solved", self._last is not None and self._last.solved))

    def _call(self, what: str, *args: Any) -> Any:
        shown = ", ".join(repr(a) for a in args if isinstance(a, (int, str)))
        try:
            return getattr(self.robot, what)(*args)
        except ReflexcError:
            raise
        except Exception as exc:
            raise SimulatorError(
                f"robot {self.name}: {what}({shown}) raised {type(exc).__name__}: {exc}"
            ) from None

    def readings(self, raw: Any, call: str) -> dict[str, float]:
        """The spec's sensors of `raw`, checked; the error names the robot, the call and the sensor.

        Readings of exactly the spec's sensors, each a finite number of the type its sensor
        needs and within its domain (Quantizer.fast), are what check_readings passes as they
        are: they are copied after that one pass, and the rest are checked in full."""
        if self._fast(raw, True) is not None:
            return dict(raw)
        return check_readings(self.name, self._sensors, raw, call)

    def new_problem(self, seed: int) -> Any:
        return self._call("new_problem", seed)

    def reset(self, problem: Any) -> dict[str, float]:
        self._last = None
        return self.readings(self._call("reset", problem), "reset()")

    def execute(self, action: str) -> Movement:
        if action not in self._actions:
            raise SimulatorError(
                f"robot {self.name}: execute({action!r}): the spec has no action {action!r}; "
                f"its actions are {', '.join(self.spec.action_names)}"
            )
        result = self._call("execute", action)
        call = f"execute({action!r})"
        ended = getattr(result, "ended", None)
        if ended not in ENDINGS:
            raise SimulatorError(
                f"robot {self.name}: {call} returned a movement ending {ended!r}; "
                f"one of {', '.join(ENDINGS)} (a Movement of reflexc.robots)"
            )
        raw_before = getattr(result, "before", None)
        if self._last is not None and raw_before == self._last.after:
            before = self._last.after  # where the last movement ended: checked already
        else:
            before = self.readings(raw_before, call + " (before)")
        after = self.readings(getattr(result, "after", None), call + " (after)")
        ticks = getattr(result, "ticks", 0)
        if isinstance(ticks, bool) or not isinstance(ticks, int) or ticks < 0:
            raise SimulatorError(f"robot {self.name}: {call} reported {ticks!r} ticks, not a count")
        if before == raw_before and after == result.after:
            movement = result  # nothing to drop: the robot's own movement
        else:
            movement = type(result)(**{**result.__dict__, "before": before, "after": after})
        self._last = movement
        return movement  # type: ignore[no-any-return]

    def check_fault(self, name: str | None) -> None:
        """An error naming the robot's faults when `name` is none of them."""
        if name is not None and name not in self.faults:
            raise ReflexcError(
                f"robot {self.name} has no fault {name!r}{_suggest(name, list(self.faults))}; "
                f"its faults: {', '.join(self.faults) or 'none'}"
            )

    def set_fault(self, name: str | None) -> None:
        self.check_fault(name)
        if name is not None or hasattr(self.robot, "set_fault"):
            self._call("set_fault", name)

    def reference(self) -> Policy | None:
        make = getattr(self.robot, "reference", None)
        return None if make is None else make()  # type: ignore[no-any-return]
