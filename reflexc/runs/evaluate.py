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

from reflexc.emit import emit_python
from reflexc.errors import ReflexcError
from reflexc.files import INCOMPLETE
from reflexc.ir import Network, quantize_readings
from reflexc.robots.collect import EVAL_STREAM, problem_seed
from reflexc.robots.interface import Drivable
from reflexc.robots.registry import open_robot
from reflexc.spec.model import LOW, Spec

Policy = Callable[[Mapping[str, float]], "str | None"]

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

    def reset(self) -> None:
        self.controller.reset()

    def __call__(self, readings: Mapping[str, float]) -> str | None:
        return self.controller.act(readings)  # type: ignore[no-any-return]


def random_policy(spec: Spec, seed: int) -> Policy:
    rng = random.Random(f"reflexc:random-controller:{seed}")
    actions = spec.action_names
    return lambda readings: rng.choice(actions)


def run_episode(
    spec: Spec, sim: Drivable, policy: Policy, seed: int, max_commands: int = MAX_COMMANDS
) -> Episode:
    low = {a.name for a in spec.actions if a.level == LOW}
    sensors = spec.sensors_ir()
    reset = getattr(policy, "reset", None)
    if reset is not None:
        reset()  # a stateful controller starts each problem afresh
    readings = sim.reset(sim.new_problem(seed))
    commands = movements = 0
    unchanged = 0
    history: list[tuple[object, str]] = []
    while commands < max_commands:
        action = policy(readings)
        if action is None:
            return Episode(seed, sim.solved, commands, movements, "solved" if sim.solved else "no action")
        history.append((quantize_readings(sensors, readings), action))
        if in_limit_cycle(history):
            return Episode(seed, False, commands, movements, "cycle")
        result = sim.execute(action)
        commands += 1
        movements += action in low
        unchanged = unchanged + 1 if result.after == readings else 0
        readings = result.after
        if sim.solved:
            return Episode(seed, True, commands, movements, "solved")
        if unchanged >= STUCK_COMMANDS:
            return Episode(seed, False, commands, movements, "stuck")
    return Episode(seed, False, commands, movements, "budget")


def evaluate(
    spec: Spec,
    policies: Mapping[str, Policy],
    problems: int,
    seed: int,
    on_episode: Callable[[str, Episode], None] | None = None,
    fault: str | None = None,
    robot: str | None = None,
    reference: str | None = None,
) -> list[Summary]:
    """Every policy on the same `problems` fresh problems (the evaluation seed stream), on a
    robot with `fault` (one of its FAULTS) when one is given; `robot` overrides the spec's.
    With `reference`, the robot's scripted reference policy (it reads the true state) runs
    too, under that name, when the robot has one."""
    sim = open_robot(spec, robot, fault)
    scripted = sim.reference() if reference is not None else None
    if scripted is not None and reference is not None:
        policies = {**policies, reference: scripted}
    seeds = [problem_seed(EVAL_STREAM, seed, i) for i in range(problems)]
    out = []
    for name, policy in policies.items():
        episodes = []
        for s in seeds:
            ep = run_episode(spec, sim, policy, s)
            episodes.append(ep)
            if on_episode is not None:
                on_episode(name, ep)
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
