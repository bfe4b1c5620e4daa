"""The immutable spec model: what a `.rfx` file says, as plain frozen dataclasses."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from functools import cached_property
from typing import Any, Mapping, Union, cast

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


@dataclass(frozen=True)
class Limits:
    """The values a learning parameter may take, beyond its type: a range or a list of choices."""

    low: float | None = None
    high: float | None = None
    above: bool = False  # `low` itself is excluded
    choices: tuple[str, ...] = ()
    action: bool = False  # names a declared action, or "" for none (checked against the spec)

    def allows(self, value: ParamValue) -> bool:
        if self.choices:
            return value in self.choices
        if isinstance(value, (bool, str)):
            return True
        if self.low is not None and (value <= self.low if self.above else value < self.low):
            return False
        return self.high is None or value <= self.high

    def text(self) -> str:
        """What is allowed, as the error says it: `from 0 to 1`, `above 0`, `one of "a", "b"`."""
        if self.choices:
            return "one of " + ", ".join(f'"{c}"' for c in self.choices)
        low = "" if self.low is None else f"{'above' if self.above else 'at least'} {_number(self.low)}"
        if self.high is None:
            return low
        if self.low is not None and not self.above:
            return f"from {_number(self.low)} to {_number(self.high)}"
        return f"{low} and at most {_number(self.high)}" if low else f"at most {_number(self.high)}"


def _number(x: float) -> str:
    return str(int(x)) if x == int(x) else f"{x:g}"


COUNT = Limits(low=0, high=1e9)  # a number of records, tries or problems
POSITIVE_COUNT = Limits(low=1, high=1e9)
SHARE = Limits(low=0, high=1)
POSITIVE_SHARE = Limits(low=0, above=True, high=1)
RATIO = Limits(low=1)  # "this many times as often"
FREE = Limits()  # true/false


def _setting(default: ParamValue, doc: str, limits: Limits = FREE) -> Any:
    return field(default=default, metadata={"doc": doc, "limits": limits})


@dataclass(frozen=True)
class Settings:
    """Every learning parameter with the value in force, typed: what the stages take.

    The spec's `learning` block may set any of them and nothing else (docs/reference/spec-language.md);
    `Spec.settings` is built once from it. A field's metadata "doc" says what it means.
    """

    generalizer: str = _setting(
        "contrast",
        "'contrast' (positives against failed tries) or 'dropping' (the paper's rule)",
        Limits(choices=("contrast", "dropping")),
    )
    planner: str = _setting(
        "chain",
        "'chain' (the paper's backward chaining from the goal) or 'policy' (plan on the learned outcome model)",
        Limits(choices=("chain", "policy")),
    )
    model_min_rows: int = _setting(
        3,
        "planner 'policy': fewest movements for a value of the outcome model's trees to get its own branch",
        POSITIVE_COUNT,
    )
    min_support: int = _setting(
        10, "fewest positive records for a learned transition group to be used", POSITIVE_COUNT
    )
    evidence_rate: float = _setting(
        0.4,
        "...unless its movement made it under its conditions so reliably that the low end of the rate's "
        "95% interval reaches this",
        POSITIVE_SHARE,
    )
    precondition_share: float = _setting(
        0.9, "a literal must hold in at least this share of a group's positives", POSITIVE_SHARE
    )
    noise_positives: int = _setting(
        0, "positives that may lack a precondition however few the positives are", COUNT
    )
    safety_conditions: bool = _setting(
        True, "add conditions under which a movement stops undoing its own conditions"
    )
    rate_ratio: float = _setting(
        2.0, "...and make the change at least this many times likelier than its absence", RATIO
    )
    not_literals: bool = _setting(
        False,
        "let learned preconditions use `s != v` (off: on skewed data they mostly add conflicting subgoals)",
    )
    expected_successes: float = _setting(
        3.0,
        "a literal is untested (dropped) unless the tries lacking it would have been expected to succeed this often",
        Limits(low=0),
    )
    designer_min_support: int = _setting(
        3, "fewest positives to learn more conditions of a change whose movement is given", POSITIVE_COUNT
    )
    min_action_share: float = _setting(
        0.05, "an action joins a group when it made at least this share of its changes", SHARE
    )
    consequence_share: float = _setting(
        0.95, "a consequence is 'unchanged' or 'always v' when this share of positives agree", POSITIVE_SHARE
    )
    clobber_margin: float = _setting(
        0.02, "sibling subgoals are ordered by disturbance only when the rates differ by more", SHARE
    )
    restore_share: float = _setting(
        0.5,
        "a movement restores a precondition by itself when it does so this share as often as the best other action",
        Limits(low=0),
    )
    restore_min_tries: int = _setting(
        10, "tries per action in context before the self-restoring test compares actions", COUNT
    )
    safety_ratio: float = _setting(
        3.0, "a safety condition must cut the loss of a movement's own conditions this many times", RATIO
    )
    safety_min_loss: float = _setting(0.1, "...from a loss rate of at least this", SHARE)
    safety_min_tries: int = _setting(20, "...seen on at least this many tries each way", COUNT)
    tree_max_depth: int = _setting(6, "deepest decision tree", Limits(low=0, high=64))
    tree_min_samples: int = _setting(15, "fewest rows a tree node needs before it is split", POSITIVE_COUNT)
    tree_min_gain: float = _setting(0.01, "least information gain (bits) a split must bring", Limits(low=0))
    tree_prior_tries: float = _setting(
        3.0,
        "weight, in tries, of a node's overall success rate in each action's smoothed rate",
        Limits(low=0, above=True),
    )
    prediction_min_tries: int = _setting(
        20, "tries from one (action, sensor, value) before the knowledge check predicts it", POSITIVE_COUNT
    )
    prediction_min_share: float = _setting(
        0.02, "share of those tries an outcome needs to count as predicted", SHARE
    )
    relearn_on_discrepancy: bool = _setting(
        True, "re-run generalization, trees and compilation on a contradicted movement"
    )
    restart_fraction: float = _setting(
        0.3, "share of contradicted movements past which the data are discarded", SHARE
    )
    check_episodes: int = _setting(
        10,
        "Controller.needs_relearning averages the contradicted shares of this many recent episodes",
        POSITIVE_COUNT,
    )
    check_episode_min: int = _setting(5, "...each with at least this many checked movements", POSITIVE_COUNT)
    check_episodes_needed: int = _setting(5, "...once this many episodes had them", POSITIVE_COUNT)
    relearn_ratio: float = _setting(
        3.0,
        "reflexc learn: Controller.needs_relearning's per-episode threshold is this many times the share its calibration problems contradicted",
        Limits(low=0, above=True),
    )
    relearn_floor: float = _setting(0.12, "...but never below this", SHARE)
    calibrate_problems: int = _setting(
        20,
        "reflexc learn: problems the final controller drives alone to measure that share (0: no per-episode test)",
        Limits(low=0, high=100000),
    )
    check_first_table: bool = _setting(
        True,
        "reflexc learn checks movements against the first outcome table learned from check_from transitions, not the latest",
    )
    check_from: int = _setting(
        1500,
        "transitions the knowledge must be learned from before reflexc learn checks movements against it",
        COUNT,
    )
    explore_tries: int = _setting(
        3,
        "reflexc learn --strategy directed: tries of each action per layer and subgoal-sensor value before its tree is followed",
        COUNT,
    )
    fallback: str = _setting(
        "", "action when no layer matches and the goal does not hold ('' = none)", Limits(action=True)
    )
    cycle_escape: str = _setting(
        "",
        "action Controller.act issues to break a limit cycle ('' = the escape tree learned from the data; "
        "a named one takes turns with the tree when the same cycle comes back at once)",
        Limits(action=True),
    )
    cycle_escape_moves: int = _setting(
        2, "how many times in a row Controller.act issues it", Limits(low=1, high=1000)
    )
    cycle_repeats: int = _setting(
        3,
        "repeats of a (state, action) sequence of period <= 64 that make a limit cycle",
        Limits(low=1, high=1000),
    )


# Every learning parameter, its default and what it means, from Settings: the checker and the
# summaries read this table.
PARAMETERS: Mapping[str, tuple[ParamValue, str]] = {
    f.name: (cast(ParamValue, f.default), str(f.metadata["doc"])) for f in fields(Settings)
}
# The values each parameter may take, beyond its type; `reflexc check` refuses others at their position.
LIMITS: Mapping[str, Limits] = {f.name: cast(Limits, f.metadata["limits"]) for f in fields(Settings)}
DEFAULTS = Settings()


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

    def settings(self) -> Settings:
        """The values in force as typed Settings."""
        # The checker gives each value its parameter's type; plain Parameters made in code may hold
        # an int where a float is meant, so each value takes its default's type here, once.
        typed = {name: type(PARAMETERS[name][0])(value) for name, value in self.values.items()}
        return Settings(**typed)  # type: ignore[arg-type]


@dataclass(frozen=True)
class SimulatorBinding:
    """Which robot gathers data for this spec, and its settings."""

    name: str  # a registered robot's name, or "path/to/robot.py:Robot" / "module:Robot"
    settings: Mapping[str, ParamValue] = field(default_factory=dict)
    position: Position | None = None  # of the name
    positions: Mapping[str, Position] = field(default_factory=dict)  # of each setting's key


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

    @cached_property
    def settings(self) -> Settings:
        """The learning parameters in force, typed; built once."""
        return self.parameters.settings()

    def sensors_ir(self) -> tuple[SensorIR, ...]:
        return tuple(s.to_ir() for s in self.sensors)
