"""The learning loop of Fig. 9: random movements until a chain exists, then knowledge-oriented ones.

Plain random movements (the paper's Step 1) rarely reach the later stages of a task, and a
layer's tree learned from them has seen few of the states in which the chain pursues it.
Once a complete chain exists, reflexc therefore moves by its knowledge (Step 5), with a
share `explore` of the commands replaced by random ones so that every action keeps being
tried in the states the controller actually visits, and re-learns from all data so far
after every round. `explore=1.0` with no rounds is the paper's random-only baseline.

Strategies (STRATEGIES): "loop" is the above. "directed" spends fewer movements on what is
known: random movements pick only among the actions that can do something (a high-level
action whose known precondition fails does nothing); the knowledge is used from the first
compile on, complete chain or not (where no layer is active, it moves at random); in a
learned layer's context, an action tried fewer than `explore_tries` times from the current
value of the layer's subgoal sensor is tried before the layer's tree is followed; and the
operators are generalized from the random movements alone (docs/learning.md).
"""

from __future__ import annotations

import random
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

from reflexc.ir import Layer, Network, State, Value, quantize_readings
from reflexc.logs.jsonl import RawTransition, quantize_transition
from reflexc.plan.executor import CycleGuard, Executor
from reflexc.plan.network import Knowledge, compile_knowledge
from reflexc.runs.collect import TRAIN_STREAM, CollectStats, collect, problem_seed, simulator_settings
from reflexc.runtime.outcomes import _contradicted
from reflexc.sim import RoverSim
from reflexc.spec.model import LOW, Spec

# Knowledge checking in the loop: the share of contradicted movements is taken over the last
# CHECK_WINDOW checked movements, and only once CHECK_MIN of them were checked.
CHECK_WINDOW = 50
CHECK_MIN = 30

STRATEGIES = {
    "loop": "random movements until a complete chain exists, then by the knowledge with a share of random ones",
    "directed": "random among useful actions, the knowledge from the first compile, untried actions first",
}


@dataclass(frozen=True)
class Round:
    """One re-learning step of the loop."""

    transitions: int  # data kept so far
    complete: bool  # whether the knowledge had a complete chain
    knowledge_moves: int  # commands chosen by the knowledge in this round
    solved: int  # training problems solved in this round
    spent: int = 0  # transitions made in all, discarded ones included
    checked: int = 0  # knowledge-chosen movements checked against the outcome table
    contradicted: int = 0  # ... and contradicted
    event: str = ""  # what happened: the fault applied, a restart and why


def compile_raw(
    spec: Spec, raw: Sequence[RawTransition], operators_from: Sequence[RawTransition] | None = None
) -> Knowledge:
    sensors = spec.sensors_ir()
    basis = None if operators_from is None else [quantize_transition(sensors, t) for t in operators_from]
    return compile_knowledge(spec, [quantize_transition(sensors, t) for t in raw], basis)


def useful_actions(spec: Spec) -> Callable[[Mapping[str, float]], list[str]]:
    """The actions worth trying at these readings: every low-level one, and each high-level one
    whose known precondition holds (elsewhere its known transition says it does nothing)."""
    sensors = spec.sensors_ir()
    names = spec.sensor_names

    def choices(readings: Mapping[str, float]) -> list[str]:
        state = quantize_readings(sensors, readings)
        return [
            a.name
            for a in spec.actions
            if a.level == LOW or a.transition is None or a.transition.pre.holds(names, state)
        ]

    return choices


class TryCounts:
    """How often each low-level action was tried in each learned layer's context, per value of
    the layer's subgoal sensor before the try (the value the layer's tree splits on first)."""

    def __init__(self, spec: Spec, network: Network):
        self.names = spec.sensor_names
        self.low = [a.name for a in spec.actions if a.level == LOW]
        self.layers = [layer for layer in network.layers if layer.tree is not None]
        self.counts: Counter[tuple[int, Value, str]] = Counter()

    def add(self, before: State, action: str) -> None:
        if action not in self.low:
            return
        for layer in self.layers:
            value = before[self.names.index(layer.subgoal.sensor)]
            if layer.condition.holds(self.names, before) and not layer.subgoal.holds(value):
                self.counts[(layer.index, value, action)] += 1

    def least_tried(self, layer: Layer, state: State, wanted: int) -> list[str]:
        """The actions tried fewest times here, when that is fewer than `wanted` (else none)."""
        value = state[self.names.index(layer.subgoal.sensor)]
        tries = {a: self.counts[(layer.index, value, a)] for a in self.low}
        fewest = min(tries.values())
        return [a for a in self.low if tries[a] == fewest] if fewest < wanted else []


def contradicted(spec: Spec, predictions: dict[str, list[object]], t: RawTransition) -> bool | None:
    """Whether the learned outcome table contradicts this movement (None: it predicts nothing).

    The emitted Controller's check (reflexc.runtime.outcomes._contradicted), on the table's
    entries for this movement's action and values before. The table names values by their
    text, so the states are compared as text.
    """
    sensors = spec.sensors_ir()
    record = quantize_transition(sensors, t)
    before = tuple(str(v) for v in record.before)
    after = tuple(str(v) for v in record.after)
    tests = []
    for j, s in enumerate(sensors):
        allowed = predictions.get(f"{t.action}|{s.name}|{before[j]}")
        if allowed is not None:
            tests.append((j, {before[j]: tuple(str(v) for v in allowed)}))
    wrong = _contradicted({t.action: (0, tuple(tests))}, t.action, before, after)
    return None if wrong is None else bool(wrong)


def learn(
    spec: Spec,
    transitions: int,
    seed: int,
    random_first: int = 1000,
    round_size: int = 500,
    explore: float = 0.2,
    on_round: Callable[[Round], None] | None = None,
    fault: str | None = None,
    fault_at: int | None = None,
    strategy: str = "loop",
    on_knowledge: Callable[[int, Knowledge], None] | None = None,
) -> tuple[list[RawTransition], Knowledge, list[Round]]:
    """Make `transitions` movements in all: `random_first` at random, then rounds of `round_size`,
    the way `strategy` (STRATEGIES) says.

    Every knowledge-chosen movement is checked against the learned outcome table; when more
    than the spec's `restart_fraction` of the last CHECK_WINDOW checked ones were contradicted,
    the robot or its world has changed: the data are discarded and learning starts again
    with random movements (the paper's Fig. 9). With `fault`, the simulated robot gets that
    fault (reflexc.sim.FAULTS) once `fault_at` movements have been made. `on_knowledge` is
    called with (transitions made in all, the knowledge) after every compilation.
    """
    settings = simulator_settings(spec)
    budget = int(settings.get("step_budget", 200))  # type: ignore[call-overload]
    threshold = float(spec.parameters["restart_fraction"])
    check_from = int(spec.parameters["check_from"])
    rng = random.Random(f"reflexc:explore:{seed}")
    sim = RoverSim(spec, settings)
    raw: list[RawTransition] = []
    rounds: list[Round] = []
    spent = 0
    episode = 0
    faulty = False
    window: list[bool] = []
    freeze = bool(spec.parameters["check_first_table"])
    reference: dict[str, list[object]] | None = None  # with freeze: the table movements are checked against
    random_left = min(random_first, transitions)
    knowledge: Knowledge | None = None
    if strategy not in STRATEGIES:
        raise ValueError(f"unknown strategy {strategy!r}; one of {', '.join(STRATEGIES)}")
    directed = strategy == "directed"
    wanted = int(spec.parameters["explore_tries"])
    useful = useful_actions(spec) if directed else None
    sensors = spec.sensors_ir()
    at_random: list[bool] = []  # per kept transition: made in a random phase

    def pick(readings: Mapping[str, float]) -> str:
        return rng.choice(spec.action_names if useful is None else useful(readings))

    def compile_now() -> Knowledge:
        basis = [t for t, r in zip(raw, at_random) if r] if directed else None
        return compile_raw(spec, raw, basis)

    def fault_now() -> str | None:
        return fault if fault is not None and fault_at is not None and spent >= fault_at else None

    while spent < transitions:
        event = ""
        if fault_now() and not faulty:
            faulty = True
            sim.set_fault(fault)
            event = f"fault {fault} applied at {spent} transitions"
        size = min(round_size if knowledge is not None else random_left, transitions - spent)
        if fault is not None and fault_at is not None and not faulty and spent < fault_at < spent + size:
            size = fault_at - spent  # apply the fault exactly where asked
        by_knowledge = knowledge is not None and (knowledge.chain.complete or (directed and random_left == 0))
        if not by_knowledge:
            stats = CollectStats()
            # The first random movements use the seed itself, so a loop's start is `collect`'s log.
            batch_seed = seed if spent == 0 else seed * 7919 + spent
            more = list(collect(spec, size, batch_seed, stats=stats, fault=fault_now(), choices=useful))
            for t in more:
                at_random.append(True)
                raw.append(
                    RawTransition(t.episode + episode, t.step, t.before, t.action, t.after, t.ticks, t.solved)
                )
            episode += stats.problems
            spent += len(more)
            random_left = max(random_left - len(more), 0)
            rounds.append(Round(len(raw), False, 0, 0, spent, event=event))
        else:
            assert knowledge is not None
            executor = Executor(knowledge.network)
            guard = CycleGuard(executor)
            counts = TryCounts(spec, knowledge.network)
            by_name = {layer.name: layer for layer in knowledge.network.layers}
            if directed:
                for t in raw:
                    counts.add(quantize_transition(sensors, t).before, t.action)
            predictions = knowledge.network.metadata.get("predictions", {})
            assert isinstance(predictions, dict)
            if freeze and knowledge.transitions >= check_from:
                # Check against the first table learned from check_from transitions: the later
                # ones are learned from the movements being checked, and take a fault in.
                reference = predictions = reference if reference is not None else predictions
            moves = solved = checked = bad = 0
            done = 0
            restart = ""
            while done < size and not restart:
                readings = sim.reset(problem_seed(TRAIN_STREAM, seed, episode))
                guard.reset()
                for step in range(budget):
                    if done >= size:
                        break
                    chosen: str | None = None
                    untried: list[str] = []
                    layer: Layer | None = None
                    if directed:
                        state = executor.quantize(readings)
                        layer = by_name.get(executor.decide_state(state).layer or "")
                        if layer is not None and layer.tree is not None:
                            untried = counts.least_tried(layer, state, wanted)
                    if untried:
                        action = rng.choice(untried)
                    elif directed and layer is None:
                        action = pick(readings)  # beyond what the (partial) chain knows
                    else:
                        # A known action's layer (a high-level action) is never explored.
                        known = layer is not None and layer.tree is None
                        chosen = guard(readings) if known or rng.random() >= explore else None
                        action = chosen if chosen is not None else pick(readings)
                    result = sim.execute(action)
                    t = RawTransition(
                        episode, step, result.before, action, result.after, result.ticks, result.solved
                    )
                    raw.append(t)
                    at_random.append(False)
                    if directed:
                        counts.add(quantize_transition(sensors, t).before, action)
                    done += 1
                    spent += 1
                    readings = result.after
                    if chosen is not None and knowledge.transitions >= check_from:
                        moves += 1
                        verdict = contradicted(spec, predictions, t)
                        if verdict is not None:
                            checked += 1
                            bad += verdict
                            window.append(verdict)
                            del window[:-CHECK_WINDOW]
                            share = sum(window) / len(window)
                            if len(window) >= CHECK_MIN and share > threshold:
                                restart = (
                                    f"restart at {spent} transitions: {share:.0%} of the last {len(window)} "
                                    f"checked movements contradicted the knowledge (> {threshold:.0%}); "
                                    f"{len(raw)} transitions discarded"
                                )
                                break
                    if sim.solved:
                        solved += 1
                        break
                episode += 1
            if restart:
                reference = None
                raw = []
                at_random = []
                window = []
                random_left = min(random_first, transitions - spent)
                event = "; ".join(e for e in (event, restart) if e)
            rounds.append(
                Round(len(raw), knowledge.chain.complete, moves, solved, spent, checked, bad, event)
            )
            if restart:
                knowledge = None
                if on_round is not None:
                    on_round(rounds[-1])
                continue
        knowledge = compile_now() if raw else None
        if knowledge is not None and on_knowledge is not None:
            on_knowledge(spent, knowledge)
        if on_round is not None:
            on_round(rounds[-1])
    if knowledge is None:
        knowledge = compile_now()
    return raw, calibrate(spec, knowledge, sim, seed, episode), rounds


@dataclass(frozen=True)
class Calibration:
    """What the final controller contradicted driving the robot on its own, problem by problem."""

    problems: int
    checked: int
    contradicted: int
    episode_mean: float | None  # mean share of the problems with check_episode_min checks or more


def measure_contradictions(
    spec: Spec, knowledge: Knowledge, sim: RoverSim, seeds: Sequence[int]
) -> Calibration:
    """Drive `sim` by the knowledge alone (with the limit-cycle guard, as Controller.act) on the
    problems of `seeds`, checking every low-level movement against its outcome table."""
    budget = int(simulator_settings(spec).get("step_budget", 200))  # type: ignore[call-overload]
    table = knowledge.network.metadata.get("predictions", {})
    assert isinstance(table, dict)
    minimum = int(spec.parameters["check_episode_min"])
    guard = CycleGuard(Executor(knowledge.network))
    checked = wrong = 0
    shares: list[float] = []
    for problem in seeds:
        readings = sim.reset(problem)
        guard.reset()
        here = bad = 0
        for step in range(budget):
            action = guard(readings)
            if action is None:
                break
            result = sim.execute(action)
            verdict = contradicted(spec, table, RawTransition(0, step, result.before, action, result.after))
            if verdict is not None:
                here += 1
                bad += verdict
            readings = result.after
            if sim.solved:
                break
        checked, wrong = checked + here, wrong + bad
        if here >= minimum:
            shares.append(bad / here)
    mean = sum(shares) / len(shares) if shares else (wrong / checked if checked else None)
    return Calibration(len(seeds), checked, wrong, mean)


def calibrate(spec: Spec, knowledge: Knowledge, sim: RoverSim, seed: int, first_episode: int) -> Knowledge:
    """The knowledge with the emitted Controller's per-episode threshold (RELEARN_FRACTION) set
    from what the robot, as it is now, contradicts when the final controller drives it.

    How often a healthy robot contradicts the outcome table depends on the knowledge: about
    4-7% of the movements when the rover's table comes from directed movements, 15-20% when
    it comes from random ones, and more for knowledge that often runs in circles
    (docs/results.md). So after learning, the final controller drives the robot alone on
    `calibrate_problems` more training problems (not learned from), and the threshold is
    `relearn_ratio` times the mean share per problem, never below `relearn_floor` nor above
    `restart_fraction`. With no problems, or no checked movement, the module has no
    per-episode test; its test of all checks against `restart_fraction` stays either way.
    """
    problems = int(spec.parameters["calibrate_problems"])
    if problems <= 0:
        return knowledge
    seeds = [problem_seed(TRAIN_STREAM, seed, first_episode + i) for i in range(problems)]
    measured = measure_contradictions(spec, knowledge, sim, seeds)
    if measured.episode_mean is None:
        return knowledge
    mean = round(measured.episode_mean, 4)  # as METADATA records it
    fraction = float(spec.parameters["relearn_ratio"]) * mean
    fraction = max(float(spec.parameters["relearn_floor"]), fraction)
    fraction = min(float(spec.parameters["restart_fraction"]), fraction)
    metadata = dict(knowledge.network.metadata)
    metadata["relearn_fraction"] = round(fraction, 4)
    metadata["calibration"] = {
        "problems": measured.problems,
        "checked": measured.checked,
        "contradicted": measured.contradicted,
        "episode_mean": mean,
    }
    network = replace(knowledge.network, metadata=metadata)
    return replace(knowledge, network=network)
