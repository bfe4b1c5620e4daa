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
compile on, complete chain or not (where no layer is active, it moves at random, or, while
the chain is incomplete, toward a stepping stone: the least visited value of a goal sensor
that a complete chain reaches, and once there toward the value of another sensor least
visited at that stone); in a
learned layer's context, an action tried fewer than `explore_tries` times from the current
value of the layer's subgoal sensor is tried before the layer's tree is followed; and the
operators are generalized from the random movements alone (docs/guides/learning.md).
"""

from __future__ import annotations

import random
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

from reflexc.errors import stop_if_signalled
from reflexc.ir import EQ, Layer, Literal, Network, Pattern, Record, State, Tally, Value, quantize_readings
from reflexc.learn.escape import EscapeLater
from reflexc.learn.generalize import Generalization
from reflexc.logs.jsonl import Quantizer, RawTransition
from reflexc.pipeline import compile_records
from reflexc.plan.executor import CycleGuard, Executor
from reflexc.plan.network import Knowledge
from reflexc.robots.collect import TRAIN_STREAM, CollectStats, collect, problem_seed
from reflexc.robots.registry import CheckedRobot, open_robot
from reflexc.runs import STRATEGIES
from reflexc.runtime.outcomes import _contradicted
from reflexc.spec.model import LOW, Spec

# Knowledge checking in the loop: the share of contradicted movements is taken over the last
# CHECK_WINDOW checked movements, and only once CHECK_MIN of them were checked.
CHECK_WINDOW = 50
CHECK_MIN = 30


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
    stone: str = ""  # the stepping stone the round explored from (a chain incomplete), if any
    within: str = ""  # ... and the value it sought there (Round.stone held), if any


def useful_actions(spec: Spec) -> Callable[..., list[str]]:
    """The actions worth trying at these readings: every low-level one, and each high-level one
    whose known precondition holds (elsewhere its known transition says it does nothing)."""
    sensors = spec.sensors_ir()
    names = spec.sensor_names

    def choices(readings: Mapping[str, float], state: State | None = None) -> list[str]:
        """`state`: the readings quantized, when they are already."""
        if state is None:
            state = quantize_readings(sensors, readings)
        return [
            a.name
            for a in spec.actions
            if a.level == LOW or a.transition is None or a.transition.pre.holds(names, state)
        ]

    return choices


def learned_contexts(layers: Sequence[Layer]) -> list[tuple[int, Pattern, Literal]]:
    """What try counts depend on besides the tries: each learned layer's place, condition and subgoal."""
    return [(layer.index, layer.condition, layer.subgoal) for layer in layers if layer.tree is not None]


class TryCounts:
    """How often each low-level action was tried in each learned layer's context, per value of
    the layer's subgoal sensor before the try (the value the layer's tree splits on first).

    `tried`, when given, counts the (state before, action) pairs made so far: the counts start
    from it, a pass over the distinct pairs rather than over every transition.
    """

    def __init__(self, spec: Spec, network: Network, tried: Counter[tuple[State, str]] | None = None):
        self.names = spec.sensor_names
        self.low = [a.name for a in spec.actions if a.level == LOW]
        self.layers = [layer for layer in network.layers if layer.tree is not None]
        self.counts: Counter[tuple[int, Value, str]] = Counter()
        self.counted = 0  # the tries counted (of every action)
        for (before, action), times in (tried or Counter()).items():
            self.add(before, action, times)

    def contexts(self) -> list[tuple[int, Pattern, Literal]]:
        """What the counts depend on besides the tries (learned_contexts of their layers)."""
        return learned_contexts(self.layers)

    def add(self, before: State, action: str, times: int = 1) -> None:
        self.counted += times
        if action not in self.low:
            return
        for layer in self.layers:
            value = before[self.names.index(layer.subgoal.sensor)]
            if layer.condition.holds(self.names, before) and not layer.subgoal.holds(value):
                self.counts[(layer.index, value, action)] += times

    def least_tried(self, layer: Layer, state: State, wanted: int) -> list[str]:
        """The actions tried fewest times here, when that is fewer than `wanted` (else none)."""
        value = state[self.names.index(layer.subgoal.sensor)]
        tries = {a: self.counts[(layer.index, value, a)] for a in self.low}
        fewest = min(tries.values())
        return [a for a in self.low if tries[a] == fewest] if fewest < wanted else []


class OutcomeCheck:
    """Whether a learned outcome table contradicts a movement: the emitted Controller's check
    (reflexc.runtime.outcomes._contradicted), with the table's entries gathered per action
    once, as the Controller holds them, rather than looked up movement by movement. The table
    names values by their text, so the states are compared as text."""

    def __init__(self, spec: Spec, predictions: Mapping[str, Sequence[object]]):
        sensors = spec.sensors_ir()
        self.quantize = Quantizer(sensors).transition
        # Per action: (0, ((sensor position, {value before: the values allowed after}), ...)).
        self.checks: dict[str, tuple[int, tuple[tuple[int, dict[str, tuple[str, ...]]], ...]]] = {}
        for action in spec.action_names:
            tests = []
            for j, s in enumerate(sensors):
                entries = {}
                for value in s.domain:
                    allowed = predictions.get(f"{action}|{s.name}|{value}")
                    if allowed is not None:
                        entries[str(value)] = tuple(str(v) for v in allowed)
                if entries:
                    tests.append((j, entries))
            self.checks[action] = (0, tuple(tests))

    def __call__(self, t: RawTransition, record: Record | None = None) -> bool | None:
        """The verdict on `t` (None: the table predicts nothing of it); `record`: `t` quantized,
        when it already is."""
        if record is None:
            record = self.quantize(t)
        before = tuple(str(v) for v in record.before)
        after = tuple(str(v) for v in record.after)
        wrong = _contradicted(self.checks, t.action, before, after)
        return None if wrong is None else bool(wrong)


def contradicted(
    spec: Spec, predictions: dict[str, list[object]], t: RawTransition, record: Record | None = None
) -> bool | None:
    """Whether the learned outcome table contradicts this movement (None: it predicts nothing);
    OutcomeCheck's verdict, for one movement."""
    return OutcomeCheck(spec, predictions)(t, record)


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
    robot: str | None = None,
) -> tuple[list[RawTransition], Knowledge, list[Round]]:
    """Make `transitions` movements in all: `random_first` at random, then rounds of `round_size`,
    the way `strategy` (STRATEGIES) says.

    Every knowledge-chosen movement is checked against the learned outcome table; when more
    than the spec's `restart_fraction` of the last CHECK_WINDOW checked ones were contradicted,
    the robot or its world has changed: the data are discarded and learning starts again
    with random movements (the paper's Fig. 9). With `fault`, the simulated robot gets that
    fault (one of the robot's FAULTS) once `fault_at` movements have been made. `on_knowledge` is
    called with (transitions made in all, the knowledge) after every compilation. `robot`
    overrides the spec's robot (--robot).
    """
    if strategy not in STRATEGIES:
        raise ValueError(f"unknown strategy {strategy!r}; one of {', '.join(STRATEGIES)}")
    loop = _Loop(spec, transitions, seed, random_first, round_size, explore, fault, fault_at, strategy, robot)
    while loop.spent < transitions:
        event = loop.apply_fault()
        size = loop.round_size()
        if not loop.by_knowledge():
            loop.random_round(size, event)
        elif loop.knowledge_round(size, event):
            if on_round is not None:
                on_round(loop.rounds[-1])
            continue  # restarted: the data are gone, and random movements come next
        loop.knowledge = loop.compile() if loop.raw else None
        if loop.knowledge is not None and on_knowledge is not None:
            on_knowledge(loop.spent, loop.whole(loop.knowledge))
        if on_round is not None:
            on_round(loop.rounds[-1])
    knowledge = loop.whole(loop.knowledge if loop.knowledge is not None else loop.compile())
    return loop.raw, calibrate(spec, knowledge, loop.sim, seed, loop.episode), loop.rounds


class _Loop:
    """One run of the learning loop: the robot, the data kept, the knowledge, the check window."""

    def __init__(
        self,
        spec: Spec,
        transitions: int,
        seed: int,
        random_first: int,
        round_size: int,
        explore: float,
        fault: str | None,
        fault_at: int | None,
        strategy: str,
        robot: str | None,
    ):
        self.spec, self.transitions, self.seed = spec, transitions, seed
        self.random_first, self.size, self.explore = random_first, round_size, explore
        self.fault, self.fault_at = fault, fault_at
        self.robot = robot
        self.sim = open_robot(spec, robot)
        self.sim.check_fault(fault)  # an unknown fault is an error before any movement
        self.budget = self.sim.step_budget
        self.rng = random.Random(f"reflexc:explore:{seed}")
        self.directed = strategy == "directed"
        self.useful = useful_actions(spec) if self.directed else None
        self.sensors = spec.sensors_ir()
        # The data kept, each transition quantized once as it is made and counted into the
        # tallies a round's compile reads; the check and the try counts read the records
        # (docs/guides/learning.md).
        quantizer = Quantizer(self.sensors)
        self.quantize, self.quantize_readings = quantizer.transition, quantizer.readings
        self.last: Record | None = None  # the record of the last transition kept
        self.raw: list[RawTransition] = []
        self.records = Tally(growing=True)  # self.raw quantized, counted
        self.basis = Tally()  # the records of the random movements (directed)
        # The operators generalized from `basis`, and its size then: in a directed loop the
        # random movements stop once knowledge moves, and so do the operators.
        self.operators: tuple[int, Generalization] | None = None
        self.tried: Counter[tuple[State, str]] = Counter()  # (state before, action) of the records
        self.try_counts: TryCounts | None = None  # the last round's (directed)
        self.at_random: list[bool] = []  # per kept transition: made in a random phase
        self.rounds: list[Round] = []
        self.spent = 0  # transitions made in all, discarded ones included
        self.episode = 0
        self.faulty = False
        self.window: list[bool] = []  # the last CHECK_WINDOW verdicts
        # With check_first_table: the table movements are checked against.
        self.reference: dict[str, list[object]] | None = None
        self.random_left = min(random_first, transitions)
        self.knowledge: Knowledge | None = None  # the last compile's, without its escape tree
        # While that knowledge's chain is incomplete (directed): the knowledge of reaching a
        # stepping stone, a goal sensor's value to explore from (stepping_stone).
        self.stone: Knowledge | None = None
        # Once there: the knowledge of reaching, with the stone held, the value another sensor
        # started from least often at the stone (stone_within), that (stone, sensor index,
        # value), and the movements spent seeking each value at each stone.
        self.within: Knowledge | None = None
        self.sought: tuple[Pattern, int, Value] | None = None
        self.seeking: Counter[tuple[Pattern, int, Value]] = Counter()
        self.stone_sensors = self.stone_candidates()
        self.exploring = 0  # transitions kept from knowledge rounds whose chain was incomplete
        self.later: EscapeLater | None = None  # that escape tree, grown when asked for

    def fault_now(self) -> str | None:
        if self.fault is not None and self.fault_at is not None and self.spent >= self.fault_at:
            return self.fault
        return None

    def apply_fault(self) -> str:
        """Give the robot its fault once it is due; what happened, for the round's event."""
        fault = self.fault_now()
        if fault is None or self.faulty:
            return ""
        self.faulty = True
        self.sim.set_fault(fault)
        return f"fault {fault} applied at {self.spent} transitions"

    def round_size(self) -> int:
        size = min(
            self.size if self.knowledge is not None else self.random_left, self.transitions - self.spent
        )
        at = self.fault_at
        if (
            self.fault is not None
            and at is not None
            and not self.faulty
            and self.spent < at < self.spent + size
        ):
            size = at - self.spent  # apply the fault exactly where asked
        return size

    def by_knowledge(self) -> bool:
        k = self.knowledge
        return k is not None and (k.complete or (self.directed and self.random_left == 0))

    def keep(self, t: RawTransition, at_random: bool) -> Record:
        """Keep a transition: quantized once, here, and counted. A movement that starts from
        the readings the last one ended at (the very readings: the robot's check hands them
        on) starts from that record's state after."""
        last = self.last
        if last is not None and t.before is self.raw[-1].after:
            record = Record(last.after, t.action, self.quantize_readings(t.after), t.episode, t.step, t.line)
        else:
            record = self.quantize(t)
        self.last = record
        self.raw.append(t)
        self.records.add(record)
        self.at_random.append(at_random)
        if at_random:
            self.basis.add(record)
        self.tried[(record.before, t.action)] += 1
        return record

    def discard(self) -> None:
        self.raw, self.records, self.basis, self.at_random = [], Tally(growing=True), Tally(), []
        self.last = None
        self.operators = None
        self.tried = Counter()
        self.try_counts = None
        self.stone = self.within = self.sought = None
        self.seeking = Counter()
        self.exploring = 0

    def compile(self) -> Knowledge:
        """The knowledge of the data kept, without its escape tree: a round's movements rarely
        need it, so `later` grows it when a limit cycle first asks (`whole` adds it)."""
        self.later = EscapeLater(self.spec, self.records)
        if not self.directed:
            return compile_records(self.spec, self.records, escape=False)
        known = self.operators
        knowledge = compile_records(
            self.spec,
            self.records,
            self.basis,
            known[1] if known is not None and known[0] == self.basis.records else None,
            escape=False,
        )
        self.operators = (self.basis.records, knowledge.generalization)
        self.stone = None if knowledge.complete else self.stepping_stone(knowledge.generalization)
        self.within, self.sought = (
            (None, None) if self.stone is None else self.stone_within(self.stone, knowledge.generalization)
        )
        return knowledge

    def stepping_stone(self, generalization: Generalization) -> Knowledge | None:
        """Where the chain to the goal is incomplete, the knowledge of reaching the goal
        sensor's value (a sensor marked `goal`, not in the goal itself; where the spec marks
        none, any sensor that is not a history sensor and not in the goal) that the movements
        so far started from least often, among those a complete chain reaches: the robot drives
        there and explores from it, where the later stages of a task are (a key taken, a door
        opened), rather than at random from the start. None: no such value. `generalization`:
        the operators the knowledge was compiled with (they do not depend on the goal)."""
        at = self.stone_sensors
        starts: Counter[tuple[int, Value]] = Counter()  # movements started from each value
        for (state, _), n in self.tried.items():
            for i in at:
                starts[(i, state[i])] += n
        found = self.first_reached(starts, (), generalization)
        return None if found is None else found[0]

    def stone_within(
        self, stone: Knowledge, generalization: Generalization
    ) -> tuple[Knowledge | None, tuple[Pattern, int, Value] | None]:
        """Once at the stone: the knowledge of reaching, with the stone held, the value of
        another sensor (not a history sensor, not in the goal) that the movements made where
        the stone holds started from least often, counting the movements spent seeking it
        there, among those a complete chain reaches; and that (stone, sensor index, value). Random
        movements at a stone spend most of their time where the stone's stage was reached
        (beside the key just taken); a value sought there, and dropped once seeking it has
        cost as many movements as another value has seen, leads across the stage (to the
        door). (None, None): no such value."""
        held = stone.network.goal
        names = self.spec.sensor_names
        taken = {lit.sensor for lit in self.spec.goal.literals} | {lit.sensor for lit in held.literals}
        other = [i for i, s in enumerate(self.sensors) if not s.history and s.name not in taken]
        # Every value counts, the ones never started from at the stone first.
        starts = Counter({(i, value): 0 for i in other for value in self.sensors[i].domain})
        for (state, _), n in self.tried.items():
            if held.holds(names, state):
                for i in other:
                    starts[(i, state[i])] += n
        for i, value in starts:
            starts[(i, value)] += self.seeking[(held, i, value)]
        found = self.first_reached(starts, held.literals, generalization)
        if found is None:
            return None, None
        knowledge, (i, value) = found
        return knowledge, (held, i, value)

    def first_reached(
        self,
        starts: Counter[tuple[int, Value]],
        held: tuple[Literal, ...],
        generalization: Generalization,
    ) -> tuple[Knowledge, tuple[int, Value]] | None:
        """The knowledge of reaching `held` and the (sensor index, value) of `starts` counted
        least (ties: in sensor and domain order) that a complete chain reaches, and that value."""
        ranked = sorted(starts, key=lambda iv: (starts[iv], iv[0], self.sensors[iv[0]].domain.index(iv[1])))
        for i, value in ranked:
            goal = Pattern(held + (Literal(self.sensors[i].name, EQ, (value,)),))
            knowledge = compile_records(
                replace(self.spec, goal=goal), self.records, self.basis, generalization, escape=False
            )
            if knowledge.complete:
                return knowledge, (i, value)
        return None

    def stone_candidates(self) -> list[int]:
        """The indices of the sensors whose values may be stepping stones: those marked `goal`
        and not in the goal itself; where the spec marks none, every sensor that is not a
        history sensor and not in the goal."""
        in_goal = {lit.sensor for lit in self.spec.goal.literals}
        free = [s for s in self.sensors if not s.history and s.name not in in_goal]
        marked = {s.name for s in free if s.goal} or {s.name for s in free}
        return [i for i, sensor in enumerate(self.sensors) if sensor.name in marked]

    def whole(self, knowledge: Knowledge) -> Knowledge:
        """The last compile's knowledge with its escape tree, as compile_records makes it."""
        assert self.later is not None
        network = replace(knowledge.network, escape=self.later.tree())
        return replace(knowledge, network=network)

    def pick(self, readings: Mapping[str, float], state: State | None = None) -> str:
        """A random action; `state`: the readings quantized, when they are already."""
        return self.rng.choice(
            self.spec.action_names if self.useful is None else self.useful(readings, state)
        )

    def counts_for(self, network: Network) -> TryCounts:
        """The try counts of `network`'s learned layers: the last round's, carried on while the
        layers' contexts stand as they were (each record kept since was added to them), else
        counted from `tried` again."""
        counts = self.try_counts
        if (
            counts is None
            or counts.counted != self.records.records
            or counts.contexts() != learned_contexts(network.layers)
        ):
            counts = self.try_counts = TryCounts(self.spec, network, self.tried)
        return counts

    def random_round(self, size: int, event: str) -> None:
        stats = CollectStats()
        # The first random movements use the seed itself, so a loop's start is `collect`'s log.
        batch_seed = self.seed if self.spent == 0 else self.seed * 7919 + self.spent
        more = list(
            collect(
                self.spec,
                size,
                batch_seed,
                stats=stats,
                fault=self.fault_now(),
                choices=self.useful,
                robot=self.robot,
            )
        )
        for t in more:
            self.keep(
                RawTransition(
                    t.episode + self.episode, t.step, t.before, t.action, t.after, t.ticks, t.solved
                ),
                True,
            )
        self.episode += stats.problems
        self.spent += len(more)
        self.random_left = max(self.random_left - len(more), 0)
        self.rounds.append(Round(len(self.raw), False, 0, 0, self.spent, event=event))

    def knowledge_round(self, size: int, event: str) -> bool:
        """`size` movements by the knowledge, each it chose checked; whether it restarted."""
        knowledge = self.knowledge
        assert knowledge is not None
        mover = _Mover(self, knowledge)
        predictions = knowledge.network.metadata.get("predictions", {})
        assert isinstance(predictions, dict)
        # The table movements are checked against is learned from the robot at work: the
        # movements made while the chain was incomplete (beyond it, toward a stepping stone)
        # explore, as the random phase does, and do not count toward check_from.
        checking = knowledge.transitions - self.exploring >= self.spec.settings.check_from
        if self.spec.settings.check_first_table and checking:
            # Check against the first table learned from check_from transitions: the later
            # ones are learned from the movements being checked, and take a fault in.
            self.reference = predictions = self.reference if self.reference is not None else predictions
        check = OutcomeCheck(self.spec, predictions)
        moves = solved = checked = bad = done = 0
        restart = ""
        while done < size and not restart:
            readings = self.sim.reset(
                self.sim.new_problem(problem_seed(TRAIN_STREAM, self.seed, self.episode))
            )
            mover.guard.reset()
            state: State | None = None  # the readings quantized, once they are
            for step in range(self.budget):
                if done >= size:
                    break
                stop_if_signalled()
                action, chosen = mover.choose(readings, state)
                result = self.sim.execute(action)
                t = RawTransition(
                    self.episode, step, result.before, action, result.after, result.ticks, result.solved
                )
                record = self.keep(t, False)
                self.exploring += not knowledge.complete
                state = record.after
                mover.tried(record.before, action)
                done += 1
                self.spent += 1
                readings = result.after
                if chosen is not None and checking:
                    moves += 1
                    verdict = check(t, record)
                    if verdict is not None:
                        checked += 1
                        bad += verdict
                        restart = self.check(verdict)
                        if restart:
                            break
                if self.sim.solved:
                    solved += 1
                    break
            self.episode += 1
        if restart:
            self.reference = None
            self.discard()
            self.window = []
            self.random_left = min(self.random_first, self.transitions - self.spent)
            event = "; ".join(e for e in (event, restart) if e)
        stone = "" if mover.stone is None else str(mover.stone.network.goal)
        within = "" if mover.within is None else str(mover.within.network.goal.literals[-1])
        self.rounds.append(
            Round(
                len(self.raw),
                knowledge.complete,
                moves,
                solved,
                self.spent,
                checked,
                bad,
                event,
                stone,
                within,
            )
        )
        if restart:
            self.knowledge = None
        return bool(restart)

    def check(self, verdict: bool) -> str:
        """Add a checked movement to the window; why the data must go, or "" while they may stay."""
        window = self.window
        window.append(verdict)
        del window[:-CHECK_WINDOW]
        share = sum(window) / len(window)
        threshold = self.spec.settings.restart_fraction
        if len(window) < CHECK_MIN or share <= threshold:
            return ""
        return (
            f"restart at {self.spent} transitions: {share:.0%} of the last {len(window)} "
            f"checked movements contradicted the knowledge (> {threshold:.0%}); "
            f"{len(self.raw)} transitions discarded"
        )


class _Mover:
    """How one knowledge round picks each movement: untried actions first in a learned layer's
    context (directed), random beyond what a partial chain knows (directed), else the knowledge
    out of limit cycles with a share `explore` of random commands."""

    def __init__(self, loop: _Loop, knowledge: Knowledge):
        self.loop = loop
        self.executor = Executor(knowledge.network)
        self.guard = CycleGuard(self.executor, loop.later)
        network = knowledge.network
        self.counts = loop.counts_for(network) if loop.directed else TryCounts(loop.spec, network)
        self.by_name = {layer.name: layer for layer in network.layers}
        self.stone = None if loop.stone is None else Executor(loop.stone.network)
        self.within = None if loop.within is None else Executor(loop.within.network)
        self.seeking = loop.sought  # what seeking the value within counts against (stone_within)

    def choose(self, readings: Mapping[str, float], state: State | None = None) -> tuple[str, str | None]:
        """The action, and the knowledge's own choice when it is that (None: explored).
        `state`: the readings quantized, when they are already (the last record's state after).

        The state is quantized and decided once: the limit-cycle guard is given the decision
        (CycleGuard.__call__ on the readings would make it again)."""
        loop = self.loop
        untried: list[str] = []
        layer: Layer | None = None
        decided: tuple[bool, str | None, str | None] | None = None  # Executor.choose's
        if loop.directed:
            if state is None:
                state = self.executor.quantize(readings)
            decided = self.executor.choose(state)
            layer = self.by_name.get(decided[1] or "")
            if layer is not None and layer.tree is not None:
                untried = self.counts.least_tried(layer, state, loop.spec.settings.explore_tries)
        if untried:
            return loop.rng.choice(untried), None
        if loop.directed and layer is None:
            # Beyond what the (partial) chain knows: toward the stepping stone, if any, and
            # once there toward the value sought within it, with a share `explore` at random;
            # at random where neither leads.
            if self.stone is not None and state is not None and loop.rng.random() >= loop.explore:
                toward = self.stone.choose(state)[2]
                if toward is None and self.within is not None and self.seeking is not None:
                    toward = self.within.choose(state)[2]
                    if toward is not None:
                        loop.seeking[self.seeking] += 1
                if toward is not None:
                    return toward, None
            return loop.pick(readings, state), None
        # A known action's layer (a high-level action) is never explored.
        known = layer is not None and layer.tree is None
        chosen: str | None = None
        if known or loop.rng.random() >= loop.explore:
            if state is None:
                state = self.executor.quantize(readings)
            if decided is None:
                decided = self.executor.choose(state)
            chosen = self.guard.issue(state, decided[2])
        return (chosen if chosen is not None else loop.pick(readings, state)), chosen

    def tried(self, before: State, action: str) -> None:
        if self.loop.directed:
            self.counts.add(before, action)


@dataclass(frozen=True)
class Calibration:
    """What the final controller contradicted driving the robot on its own, problem by problem."""

    problems: int
    checked: int
    contradicted: int
    episode_mean: float | None  # mean share of the problems with check_episode_min checks or more


def measure_contradictions(
    spec: Spec, knowledge: Knowledge, sim: CheckedRobot, seeds: Sequence[int]
) -> Calibration:
    """Drive `sim` by the knowledge alone (with the limit-cycle guard, as Controller.act) on the
    problems of `seeds`, checking every low-level movement against its outcome table.

    Each state is quantized once: the guard is given the state and its decision, and the state
    after a movement is the next one's state before (CycleGuard.__call__ on the readings, and
    the check on the movement, would quantize them again)."""
    budget = sim.step_budget
    table = knowledge.network.metadata.get("predictions", {})
    assert isinstance(table, dict)
    minimum = spec.settings.check_episode_min
    executor = Executor(knowledge.network)
    guard = CycleGuard(executor)
    check = OutcomeCheck(spec, table)
    quantize = Quantizer(knowledge.network.sensors).readings
    checked = wrong = 0
    shares: list[float] = []
    for problem in seeds:
        readings = sim.reset(sim.new_problem(problem))
        state = quantize(readings)
        guard.reset()
        here = bad = 0
        for step in range(budget):
            action: str | None = guard.issue(state, executor.choose(state)[2])
            if action is None:
                break
            result = sim.execute(action)
            before = state if result.before is readings else quantize(result.before)
            after = quantize(result.after)
            t = RawTransition(0, step, result.before, action, result.after)
            verdict = check(t, Record(before, action, after, 0, step))
            if verdict is not None:
                here += 1
                bad += verdict
            readings, state = result.after, after
            if sim.solved:
                break
        checked, wrong = checked + here, wrong + bad
        if here >= minimum:
            shares.append(bad / here)
    mean = sum(shares) / len(shares) if shares else (wrong / checked if checked else None)
    return Calibration(len(seeds), checked, wrong, mean)


def calibrate(
    spec: Spec, knowledge: Knowledge, sim: CheckedRobot, seed: int, first_episode: int
) -> Knowledge:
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
    problems = spec.settings.calibrate_problems
    if problems <= 0:
        return knowledge
    seeds = [problem_seed(TRAIN_STREAM, seed, first_episode + i) for i in range(problems)]
    measured = measure_contradictions(spec, knowledge, sim, seeds)
    if measured.episode_mean is None:
        return knowledge
    mean = round(measured.episode_mean, 4)  # as METADATA records it
    fraction = spec.settings.relearn_ratio * mean
    fraction = max(spec.settings.relearn_floor, fraction)
    fraction = min(spec.settings.restart_fraction, fraction)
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
