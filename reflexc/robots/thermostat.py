"""The thermostat robot: a room with slow first-order heat loss, a three-level heater, a window
someone opens now and then, and a motor that shuts it (specs/thermostat.rfx).

One primitive step is one minute. The closed room loses heat toward the outside temperature
with time constant `tau_closed`; an open window makes that `tau_open`, minutes instead of an
hour. The heater at full power holds the closed room `heater_rise` degrees above outside, at
low power half that. `warm` and `cool` move the heater one level up or down; at the top (or
the bottom) level they change nothing, so the movement runs, minute by minute, until the
thermometer crosses an edge the spec quantizes: that is how a warm waits for the room. With
chance `open_chance` per minute someone opens the closed window (the spec's `window_opened`
event). `close_window` is a routine: it drives the motor for one minute and reports.

The thermometer is one reading, offered under three names for a spec to quantize as it
likes: `temperature` (say, three bands), and `too_cold` and `too_hot`, the same degrees
read against the band's lower and upper edge, as a thermostat holds a heating and a cooling
setpoint. The robot gives the readings of the sensors its spec declares.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from reflexc.robots.interface import Policy, Readings, Setting, StepRobot
from reflexc.spec.model import Spec

OFF, LOW, HIGH = 0, 1, 2
POWER = {OFF: 0.0, LOW: 0.5, HIGH: 1.0}  # share of full power at each heater level
IDLE, WARM, COOL = 0, 1, 2  # last_command's values
COMMANDS = {"warm": WARM, "cool": COOL}
CLOSED, OPEN = 0, 1  # window_closed's values (0: closed, as the spec reads it)
OFFSET = 2.5  # degC the miscalibrated thermometer reads too warm
THERMOMETER = ("too_cold", "too_hot", "temperature")  # the names the thermometer reads under


@dataclass(frozen=True)
class RoomProblem:
    """One problem: where the room starts, and the weather it sits in."""

    seed: int
    temperature: float  # degC, true room temperature at the start
    outside: float  # degC, constant through the problem
    window: int  # CLOSED or OPEN
    heater: int  # OFF, LOW or HIGH


class Thermostat(StepRobot):
    """Heat the room into the spec's comfort band with the window closed."""

    NAME: ClassVar[str] = "thermostat"
    SENSORS: ClassVar[tuple[str, ...]] = THERMOMETER + ("window_closed", "heater", "last_command")
    ACTIONS: ClassVar[tuple[str, ...]] = ("warm", "cool", "close_window")
    SETTINGS: ClassVar[Mapping[str, Setting]] = {
        "open_chance": Setting(0.02, "chance per minute that someone opens the closed window"),
        "tau_closed": Setting(60.0, "minutes the closed room takes to lose 63% of its warmth above outside"),
        "tau_open": Setting(10.0, "the same with the window open"),
        "heater_rise": Setting(36.0, "degC the heater at full power holds the closed room above outside"),
        "outside_low": Setting(-10.0, "coldest outside temperature a problem draws (degC)"),
        "outside_high": Setting(12.0, "warmest outside temperature a problem draws (degC)"),
        "start_low": Setting(6.0, "coldest room temperature a problem starts at (degC)"),
        "start_high": Setting(28.0, "warmest room temperature a problem starts at (degC)"),
        "open_share": Setting(0.5, "share of problems that start with the window open"),
        "noise": Setting(0.05, "thermometer noise, standard deviation in degC"),
        "step_budget": Setting(10, "movements per problem before it is given up"),
    }
    FAULTS: ClassVar[Mapping[str, str]] = {
        "heater_stuck_low": "the heater's power never rises above low",
        "thermometer_offset": f"the thermometer reads {OFFSET} degC too warm",
        "window_motor_fails": "the window motor fails to shut the window on half of its tries",
    }
    STEP_BUDGET: ClassVar[int] = 10
    # Two hours: the longest warm-up (6 degC to the band, -10 degC outside) takes about 70 minutes.
    MAX_TICKS: ClassVar[int] = 120

    def __init__(self, spec: Spec, settings: Mapping[str, Any]):
        full = {key: s.default for key, s in self.SETTINGS.items()}
        full.update(settings)
        super().__init__(spec, full)
        self._names = spec.sensor_names
        self.temperature = 0.0
        self.outside = 0.0
        self.window = CLOSED
        self.heater = OFF
        self.last_command = IDLE
        self._rng = random.Random(0)

    def _num(self, key: str) -> float:
        return float(self.settings[key])

    # ---- problems -----------------------------------------------------------------------

    def new_problem(self, seed: int) -> RoomProblem:
        rng = random.Random(seed)
        outside = rng.uniform(self._num("outside_low"), self._num("outside_high"))
        window = OPEN if rng.random() < self._num("open_share") else CLOSED
        heater = rng.choice((OFF, LOW, HIGH))
        margin = 5.0 * self._num("noise")
        while True:  # never a problem that starts solved, however the thermometer's noise falls
            temperature = rng.uniform(self._num("start_low"), self._num("start_high"))
            near = (temperature - margin, temperature, temperature + margin)
            if not any(self.at_goal(self._readings_of(t, window, heater, IDLE)) for t in near):
                return RoomProblem(seed, round(temperature, 3), round(outside, 3), window, heater)

    def start(self, problem: RoomProblem) -> Readings:
        self.temperature = problem.temperature
        self.outside = problem.outside
        self.window = problem.window
        self.heater = problem.heater
        self.last_command = IDLE
        self._rng = random.Random(f"thermostat:dynamics:{problem.seed}")
        return self._read()

    # ---- one minute -----------------------------------------------------------------------

    def step(self, action: str) -> Readings:
        # The same two draws every minute, so a fault changes only what it is about.
        motor_slips = self._rng.random() < 0.5 and self.fault == "window_motor_fails"
        someone_opens = self._rng.random() < self._num("open_chance")
        shut = False
        if action in COMMANDS:
            self.last_command = COMMANDS[action]
            top = LOW if self.fault == "heater_stuck_low" else HIGH
            if action == "warm":
                self.heater = min(self.heater + 1, top)
            else:
                self.heater = max(self.heater - 1, OFF)
        elif action == "close_window" and self.window == OPEN and not motor_slips:
            self.window = CLOSED
            shut = True
        if self.window == CLOSED and not shut and someone_opens:
            self.window = OPEN  # the spec's window_opened event
        self._heat()
        return self._read()

    def _heat(self) -> None:
        """One minute of first-order heat loss and heating, solved exactly."""
        closed = 1.0 / self._num("tau_closed")
        loss = closed if self.window == CLOSED else 1.0 / self._num("tau_open")
        gain = POWER[self.heater] * self._num("heater_rise") * closed  # degC per minute
        settle = self.outside + gain / loss
        self.temperature = settle + (self.temperature - settle) * math.exp(-loss)

    def _read(self) -> dict[str, float]:
        shown = self.temperature + self._rng.gauss(0.0, self._num("noise"))
        if self.fault == "thermometer_offset":
            shown += OFFSET
        return self._readings_of(round(shown, 2), self.window, self.heater, self.last_command)

    def _readings_of(self, thermometer: float, window: int, heater: int, command: int) -> dict[str, float]:
        """The readings of the spec's sensors, in the spec's order."""
        every: dict[str, float] = {name: thermometer for name in THERMOMETER}
        every.update(window_closed=window, heater=heater, last_command=command)
        return {name: every[name] for name in self._names}

    def max_ticks(self, action: str) -> int:
        """Low-level commands run until a band changes (StepRobot's loop); the window routine
        runs the motor for one minute and reports, whether or not the window was open."""
        return 1 if action == "close_window" else self.MAX_TICKS

    # ---- the scripted ceiling -------------------------------------------------------------

    def reference(self) -> Policy:
        """Shut the window while it is open, else warm while a thermometer sensor of the goal
        reads below its goal band and cool while one reads above it (a warm at full power
        waits for the room to warm); nothing once the goal holds."""
        # Bins run from cold to warm, so a class's place says on which side of the goal it is.
        thermometer = [
            (lit, self.spec.sensor(lit.sensor).to_ir())
            for lit in self.spec.goal.literals
            if lit.sensor in THERMOMETER
        ]

        def policy(readings: Readings) -> str | None:
            if self.at_goal(readings):
                return None
            if self.window == OPEN:
                return "close_window"
            for lit, sensor in thermometer:
                now = sensor.domain.index(sensor.quantize(readings[lit.sensor]))
                allowed = [i for i, v in enumerate(sensor.domain) if lit.holds(v)]
                if now < allowed[0]:
                    return "warm"
                if now > allowed[-1]:
                    return "cool"
            return "warm"

        return policy
