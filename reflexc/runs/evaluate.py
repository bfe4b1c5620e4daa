"""Run controllers on fresh random problems and measure them the paper's way (Sec. 4)."""

from __future__ import annotations

import importlib.util
import random
import sys
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, Protocol

from reflexc.emit import emit_python
from reflexc.errors import ReflexcError, stop_if_signalled
from reflexc.files import INCOMPLETE
from reflexc.ir import Network, quantize_readings
from reflexc.robots.collect import EVAL_STREAM, problem_seed
from reflexc.robots.interface import TIME, Drivable
from reflexc.robots.registry import open_robot
from reflexc.spec.model import LOW, Spec

Policy = Callable[[Mapping[str, float]], "str | None"]


class Recipe(Protocol):
    """What makes a policy in any process (it pickles): `make(robot)` gives the policy."""

    def make(self, sim: Drivable) -> Policy: ...


MAX_COMMANDS = 400  # a problem not solved within this many commands counts as failed
STUCK_COMMANDS = 30  # ... and so does one whose readings repeat unchanged this many commands in a row
# ... and one caught in a limit cycle: the same few (quantized state, action) pairs repeating
# with a period of at most CYCLE_PERIOD, CYCLE_REPEATS times over. A handful of repeats is not
# enough: following a wall is "plan, turn, drive" over and over in the same quantized states
# while the rover makes real progress (measured: stopping after 6 repeats cut 92.5% to 80%).
CYCLE_PERIOD = 4
CYCLE_REPEATS = 25


def in_limit_cycle(history: Sequence[tuple[object, str]]) -> int:
    """The period of the cycle the history ends in (0: none)."""
    for period in range(1, CYCLE_PERIOD + 1):
        span = period * CYCLE_REPEATS
        if len(history) < span:
            break
        tail = history[-span:]
        if all(tail[i] == tail[i % period] for i in range(span)):
            return period
    return 0


@dataclass(frozen=True)
class Episode:
    seed: int
    solved: bool
    commands: int
    movements: int
    reason: str  # "solved", "budget", "stuck", "cycle", "no action"


@dataclass(frozen=True)
class Summary:
    name: str
    problems: int
    solved: int
    mean_commands: float  # per solved problem
    mean_movements: float  # per solved problem
    episodes: tuple[Episode, ...]

    @property
    def success_rate(self) -> float:
        return self.solved / self.problems if self.problems else 0.0


def load_controller(path: str | Path) -> ModuleType:
    """Import an emitted controller.py as a module of its own (not via reflexc)."""
    p = Path(path)
    if p.is_dir():
        p = p / "controller.py"
    if not p.exists():
        raise ReflexcError(f"{p}: no controller module here; run `reflexc compile` first")
    if (p.parent / INCOMPLETE).exists():
        raise ReflexcError(
            f"{p.parent / INCOMPLETE}: writing this folder stopped part-way, so {p.name} may not belong "
            "with its other files; run `reflexc compile` again"
        )
    name = f"reflexc_controller_{abs(hash(str(p.resolve())))}"
    spec = importlib.util.spec_from_file_location(name, p)
    if spec is None or spec.loader is None:
        raise ReflexcError(f"{p}: cannot be imported as a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@contextmanager
def emitted_controller(network: Network) -> Iterator[ModuleType]:
    """The network emitted as controller.py in a temporary directory and imported from there in
    isolation, as a robot would run it; the module is forgotten again afterwards."""
    with tempfile.TemporaryDirectory(prefix="reflexc-controller-") as tmp:
        path = Path(tmp) / "controller.py"
        path.write_text(emit_python(network), encoding="utf-8")
        module = load_controller(path)
        try:
            yield module
        finally:
            sys.modules.pop(module.__name__, None)


class ModulePolicy:
    """An emitted controller module driven the way a robot would: through `Controller.act`
    (decide, plus the spec's escape from limit cycles), one Controller, reset per problem."""

    def __init__(self, module: ModuleType):
        self.controller = module.Controller()
        self._ended = False  # whether the robot ended the last movement on its time limit

    def reset(self) -> None:
        self.controller.reset()
        self._ended = False

    def ended(self, how: str) -> None:
        """How the robot ended the movement just made (Movement.ended): one that ran out of time
        with no reading changed is checked too."""
        self._ended = how == TIME

    def __call__(self, readings: Mapping[str, float]) -> str | None:
        ended, self._ended = self._ended, False
        return self.controller.act(readings, ended)  # type: ignore[no-any-return]


class RandomPolicy:
    """A uniformly random controller, its choices seeded by `seed` and the problem: a problem's
    episode is the same whichever problems ran before it, and wherever it runs."""

    def __init__(self, spec: Spec, seed: int):
        self.seed = seed
        self.actions = spec.action_names
        self.rng = random.Random(f"reflexc:random-controller:{seed}")

    def start(self, problem: int) -> None:
        self.rng = random.Random(f"reflexc:random-controller:{self.seed}:{problem}")

    def __call__(self, readings: Mapping[str, float]) -> str | None:
        return self.rng.choice(self.actions)

    def make(self, sim: Drivable) -> Policy:
        return self  # start() seeds each problem afresh, so one serves any number of processes


def random_policy(spec: Spec, seed: int) -> Policy:
    return RandomPolicy(spec, seed)


@dataclass(frozen=True)
class EmittedPolicy:
    """How to make a ModulePolicy in any process: the source of its controller.py."""

    source: str

    def make(self, sim: Drivable) -> Policy:
        with tempfile.TemporaryDirectory(prefix="reflexc-controller-") as tmp:
            path = Path(tmp) / "controller.py"
            path.write_text(self.source, encoding="utf-8")
            module = load_controller(path)
        sys.modules.pop(module.__name__, None)
        return ModulePolicy(module)


@dataclass(frozen=True)
class ReferencePolicy:
    """How to make the robot's scripted reference policy (it reads the true state) in any process."""

    def make(self, sim: Drivable) -> Policy:
        policy = sim.reference()  # type: ignore[attr-defined]
        if policy is None:
            raise ReflexcError("the robot has no scripted reference policy")
        return policy  # type: ignore[no-any-return]


def run_episode(
    spec: Spec, sim: Drivable, policy: Policy, seed: int, max_commands: int = MAX_COMMANDS
) -> Episode:
    low = {a.name for a in spec.actions if a.level == LOW}
    sensors = spec.sensors_ir()
    reset = getattr(policy, "reset", None)
    if reset is not None:
        reset()  # a stateful controller starts each problem afresh
    start = getattr(policy, "start", None)
    if start is not None:
        start(seed)  # a seeded one seeds this problem's choices
    readings = sim.reset(sim.new_problem(seed))
    commands = movements = 0
    unchanged = 0
    history: list[tuple[object, str]] = []
    while commands < max_commands:
        stop_if_signalled()
        action = policy(readings)
        if action is None:
            return Episode(seed, sim.solved, commands, movements, "solved" if sim.solved else "no action")
        history.append((quantize_readings(sensors, readings), action))
        if in_limit_cycle(history):
            return Episode(seed, False, commands, movements, "cycle")
        result = sim.execute(action)
        told = getattr(policy, "ended", None)
        if told is not None:
            told(result.ended)  # a controller that checks movements hears how this one ended
        commands += 1
        movements += action in low
        unchanged = unchanged + 1 if result.after == readings else 0
        readings = result.after
        if sim.solved:
            return Episode(seed, True, commands, movements, "solved")
        if unchanged >= STUCK_COMMANDS:
            return Episode(seed, False, commands, movements, "stuck")
    return Episode(seed, False, commands, movements, "budget")


# The baselines met so far in this process: the random controller and the scripted reference do
# not depend on what was learned, so a problem set's are computed once and reused (a sweep
# evaluates many controllers on the same problems).
_BASELINES: dict[tuple[object, ...], list[Episode]] = {}


def _baseline_key(
    spec: Spec, robot: str | None, fault: str | None, policy: object, seeds: Sequence[int]
) -> tuple[object, ...] | None:
    """What a baseline's episodes depend on; None for a policy that is not a baseline."""
    if isinstance(policy, RandomPolicy):
        which: tuple[object, ...] = ("random", policy.seed, policy.actions)
    elif isinstance(policy, ReferencePolicy):
        which = ("reference",)
    else:
        return None
    return (*which, spec.source_sha256, repr(spec), robot, fault, tuple(seeds))


# Problems a worker runs at a time: fewer means a finer progress bar and more even shares,
# more means less pickling and one controller import per chunk.
CHUNK = 10


def _chunk(
    spec: Spec, robot: str | None, fault: str | None, recipe: Recipe, seeds: Sequence[int]
) -> list[Episode]:
    """One worker's share: the policy `recipe` makes, on the problems of `seeds`, on its own robot."""
    sim = open_robot(spec, robot, fault)
    policy = recipe.make(sim)
    return [run_episode(spec, sim, policy, s) for s in seeds]


def evaluate(
    spec: Spec,
    policies: Mapping[str, Policy | Recipe],
    problems: int,
    seed: int,
    on_episode: Callable[[str, Episode], None] | None = None,
    fault: str | None = None,
    robot: str | None = None,
    reference: str | None = None,
    executor: Any = None,
) -> list[Summary]:
    """Every policy on the same `problems` fresh problems (the evaluation seed stream), on a
    robot with `fault` (one of its FAULTS) when one is given; `robot` overrides the spec's.
    With `reference`, the robot's scripted reference policy (it reads the true state) runs
    too, under that name, when the robot has one.

    A policy is a callable, run here on one robot, or a Recipe (EmittedPolicy, RandomPolicy,
    ReferencePolicy) that makes one in any process: with an `executor`
    (reflexc.robots.executors) and only recipes, the problems run on it in chunks of CHUNK,
    each on a robot of its own. Every episode depends on its problem alone, so the summaries
    are the same wherever they ran.
    """
    sim = open_robot(spec, robot, fault)
    named: dict[str, Policy | Recipe] = dict(policies)
    if reference is not None and sim.reference() is not None:
        named[reference] = ReferencePolicy()
    seeds = [problem_seed(EVAL_STREAM, seed, i) for i in range(problems)]
    keys = {name: _baseline_key(spec, robot, fault, p, seeds) for name, p in named.items()}
    known = {name: None if key is None else _BASELINES.get(key) for name, key in keys.items()}
    todo = [name for name in named if known[name] is None]
    shippable = executor is not None and all(hasattr(p, "make") for p in named.values())
    if shippable:
        chunks = [(name, seeds[i : i + CHUNK]) for name in todo for i in range(0, len(seeds), CHUNK)]
        jobs = [(spec, robot, fault, named[name], part) for name, part in chunks]
        results = executor.map(_chunk, jobs)
    else:
        made = {name: p.make(sim) if hasattr(p, "make") else p for name, p in named.items()}
        chunks = [(name, [s]) for name in todo for s in seeds]
        results = ([run_episode(spec, sim, made[name], s)] for name, [s] in chunks)  # type: ignore[arg-type, misc]
    by_name: dict[str, list[Episode]] = {name: [] for name in todo}
    for (name, _), episodes in zip(chunks, results):
        for ep in episodes:
            by_name[name].append(ep)
            if on_episode is not None:
                on_episode(name, ep)
    out = []
    for name in named:
        episodes = known[name] or by_name[name]
        if known[name] is not None and on_episode is not None:
            for ep in episodes:
                on_episode(name, ep)
        key = keys[name]
        if key is not None:
            _BASELINES[key] = episodes
            while len(_BASELINES) > 64:
                del _BASELINES[next(iter(_BASELINES))]
        solved = [e for e in episodes if e.solved]
        out.append(
            Summary(
                name,
                problems,
                len(solved),
                sum(e.commands for e in solved) / len(solved) if solved else 0.0,
                sum(e.movements for e in solved) / len(solved) if solved else 0.0,
                tuple(episodes),
            )
        )
    return out
