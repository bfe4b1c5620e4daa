"""The immutable spec model: what a `.rfx` file says, as plain frozen dataclasses."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Union

from reflexc.errors import Position
from reflexc.ir import Literal, Pattern, Quantization, SensorIR, Value

DISCRETE = "discrete"
BOOL = "bool"
CONTINUOUS = "continuous"

LOW = "low"  # effects learned from logged movements
HIGH = "high"  # effects known a priori (a known transition)

ParamValue = Union[int, float, str, bool]


@dataclass(frozen=True)
class Sensor:
    name: str
    kind: str  # DISCRETE, BOOL or CONTINUOUS
    domain: tuple[Value, ...]  # symbolic values: ints, or the quantization's class labels
    index: int | None = None  # the paper's "#k"
    quantization: Quantization | None = None
    unit: str = ""
    goal: bool = False
    history: bool = False
    description: str = ""
    value_names: Mapping[int, str] = field(default_factory=dict)  # e.g. {1: "TL"}
    position: Position | None = None

    def to_ir(self) -> SensorIR:
        return SensorIR(self.name, self.domain, self.quantization, self.goal, self.history)


@dataclass(frozen=True)
class KnownTransition:
    """pre -> post; unnamed sensors are `*` in pre and `**` (unchanged) in post."""

    pre: Pattern
    post: Pattern
    position: Position | None = None


@dataclass(frozen=True)
class Action:
    name: str
    level: str  # LOW or HIGH
    description: str = ""
    transition: KnownTransition | None = None  # required for HIGH
    position: Position | None = None


@dataclass(frozen=True)
class Event:
    """An exogenous event with a known transition (e.g. a collision); never chosen by a controller."""

    name: str
    transition: KnownTransition
    description: str = ""
    position: Position | None = None


@dataclass(frozen=True)
class Given:
    """Designer knowledge that one-step random data cannot show; reports say what it contributed.

    kind "achieves": low-level `action` makes `effect` true only when `condition` holds.
    kind "invariant": whenever `condition` holds, `effect` holds.
    kind "selector": `selector` only says which target `targets` refer to, so it is never a
    learned precondition of a change of any of `targets`.
    """

    kind: str
    condition: Pattern = Pattern()
    effect: Literal | None = None
    action: str | None = None
    selector: str | None = None
    targets: tuple[str, ...] = ()
    position: Position | None = None


# Every learning parameter, its default and what it means; the spec's `learning` block
# may set any of them and nothing else. Documented in docs/spec-language.md.
PARAMETERS: Mapping[str, tuple[ParamValue, str]] = {
    "generalizer": (
        "contrast",
        "'contrast' (positives against failed tries) or 'dropping' (the paper's rule)",
    ),
    "min_support": (10, "fewest positive records for a learned transition group to be used"),
    "precondition_share": (0.9, "a literal must hold in at least this share of a group's positives"),
    "noise_positives": (0, "positives that may lack a precondition however few the positives are"),
    "safety_conditions": (
        False,
        "add conditions under which a movement stops undoing its own conditions (measured worse; off)",
    ),
    "rate_ratio": (2.0, "...and make the change at least this many times likelier than its absence"),
    "not_literals": (
        False,
        "let learned preconditions use `s != v` (off: on skewed data they mostly add conflicting subgoals)",
    ),
    "expected_successes": (
        3.0,
        "a literal is untested (dropped) unless the tries lacking it would have been expected to succeed this often",
    ),
    "designer_min_support": (
        3,
        "fewest positives to learn more conditions of a change whose movement is given",
    ),
    "min_action_share": (0.05, "an action joins a group when it made at least this share of its changes"),
    "consequence_share": (
        0.95,
        "a consequence is 'unchanged' or 'always v' when this share of positives agree",
    ),
    "clobber_margin": (
        0.02,
        "sibling subgoals are ordered by disturbance only when the rates differ by more",
    ),
    "restore_share": (
        0.5,
        "a movement restores a precondition by itself when it does so this share as often as the best other action",
    ),
    "restore_min_tries": (10, "tries per action in context before the self-restoring test compares actions"),
    "safety_ratio": (
        3.0,
        "a safety condition must cut the loss of a movement's own conditions this many times",
    ),
    "safety_min_loss": (0.1, "...from a loss rate of at least this"),
    "safety_min_tries": (20, "...seen on at least this many tries each way"),
    "tree_max_depth": (6, "deepest decision tree"),
    "tree_min_samples": (15, "fewest rows a tree node needs before it is split"),
    "tree_min_gain": (0.01, "least information gain (bits) a split must bring"),
    "tree_prior_tries": (
        3.0,
        "weight, in tries, of a node's overall success rate in each action's smoothed rate",
    ),
    "prediction_min_tries": (
        20,
        "tries from one (action, sensor, value) before the knowledge check predicts it",
    ),
    "prediction_min_share": (0.02, "share of those tries an outcome needs to count as predicted"),
    "relearn_on_discrepancy": (
        True,
        "re-run generalization, trees and compilation on a contradicted movement",
    ),
    "restart_fraction": (0.3, "share of contradicted movements past which the data are discarded"),
    "check_episodes": (
        10,
        "Controller.needs_relearning averages the contradicted shares of this many recent episodes",
    ),
    "check_episode_min": (5, "...each with at least this many checked movements"),
    "check_episodes_needed": (5, "...once this many episodes had them"),
    "relearn_ratio": (
        3.0,
        "reflexc learn: Controller.needs_relearning's per-episode threshold is this many times the share its calibration problems contradicted",
    ),
    "relearn_floor": (0.12, "...but never below this"),
    "calibrate_problems": (
        20,
        "reflexc learn: problems the final controller drives alone to measure that share (0: no per-episode test)",
    ),
    "check_first_table": (
        True,
        "reflexc learn checks movements against the first outcome table learned from check_from transitions, not the latest",
    ),
    "check_from": (
        1500,
        "transitions the knowledge must be learned from before reflexc learn checks movements against it",
    ),
    "explore_tries": (
        3,
        "reflexc learn --strategy directed: tries of each action per layer and subgoal-sensor value before its tree is followed",
    ),
    "fallback": ("", "action when no layer matches and the goal does not hold ('' = none)"),
    "cycle_escape": ("", "action Controller.act issues to break a limit cycle ('' = none)"),
    "cycle_escape_moves": (2, "how many times in a row Controller.act issues it"),
    "cycle_repeats": (3, "repeats of a (state, action) sequence of period <= 4 that make a limit cycle"),
}


@dataclass(frozen=True)
class Parameters:
    values: Mapping[str, ParamValue] = field(default_factory=dict)

    def __getitem__(self, name: str) -> ParamValue:
        if name in self.values:
            return self.values[name]
        return PARAMETERS[name][0]

    def resolved(self) -> dict[str, ParamValue]:
        """Every parameter with the value in force (spec value or default)."""
        return {name: self[name] for name in PARAMETERS}


@dataclass(frozen=True)
class SimulatorBinding:
    """Which bundled simulator gathers data for this spec, and its world settings."""

    name: str
    settings: Mapping[str, ParamValue] = field(default_factory=dict)
    position: Position | None = None


@dataclass(frozen=True)
class Spec:
    name: str
    description: str
    sensors: tuple[Sensor, ...]
    actions: tuple[Action, ...]
    events: tuple[Event, ...]
    goal: Pattern
    givens: tuple[Given, ...] = ()
    parameters: Parameters = Parameters()
    simulator: SimulatorBinding | None = None
    source_path: str = "<spec>"
    source_sha256: str = ""

    @property
    def sensor_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.sensors)

    @property
    def action_names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.actions)

    def sensor(self, name: str) -> Sensor:
        for s in self.sensors:
            if s.name == name:
                return s
        raise KeyError(name)

    def action(self, name: str) -> Action:
        for a in self.actions:
            if a.name == name:
                return a
        raise KeyError(name)

    def sensors_ir(self) -> tuple[SensorIR, ...]:
        return tuple(s.to_ir() for s in self.sensors)
