"""A rare-outcome test for subtle robot faults, and why reflexc does not use it (measured).

    .venv/bin/python bench/rare_outcomes.py --transitions 3000 --seeds 1 3 --problems 30

The paper's check (the outcome table of reflexc.plan.network) calls a movement contradicted
when a sensor ends at a value never seen after that action from that value. Turns wired the
wrong way round contradict most movements at once; a dead touch sensor, half-speed motors or
larger obstacles do not (docs/results.md, "A changed robot"). This script tries the obvious
statistical alternative and measures whether it separates those faults from a healthy robot:

- From all data, per context (the layer active where the movement started, the action, one
  sensor and its value before), the values after it are counted. A value is *usual* when it
  was seen at least twice and in at least 2% of the tries; the others are *rare*, and their
  share, with `--unseen` pseudo-tries for values never seen, is how often a rare outcome is
  expected there. (Keyed by layer, because a controller does not move at random: in
  "achieve target_distance=0" a forward move usually arrives, which random movements rarely do.)
- A movement is *surprising* when a sensor ends at a rare value (the same surprise again
  within the window counts once); over the last `--window` checked movements the count of
  surprising ones is compared with a Poisson count whose mean is the summed expected chances.

It learns as `reflexc learn` does by default (the directed strategy), drives the rover by
the knowledge (with the limit-cycle guard) on training problems, healthy and with each
fault, and prints the smallest chance the test reached. A usable test needs the healthy minimum well above every fault's.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from reflexc.ir import Network, Record, Value
from reflexc.logs.jsonl import RawTransition, quantize_transition
from reflexc.plan.executor import CycleGuard, Executor
from reflexc.robots.collect import TRAIN_STREAM, problem_seed
from reflexc.robots.rover import FAULTS, RoverSim
from reflexc.runs.learn import learn
from reflexc.spec import load_spec
from reflexc.spec.model import LOW, Spec

MIN_TRIES = 20  # tries from one context before it gets an entry
MIN_SHARE = 0.02  # share of those tries a usual value needs

NO_LAYER = -1  # the context of a movement chosen where no layer was active (the fallback)

# The table: "layer|action|sensor|value before" -> usual values, rare share.
RareTable = dict[str, dict[str, object]]


def rare_key(layer: int, action: str, sensor: str, before: Value) -> str:
    return f"{layer}|{action}|{sensor}|{before}"


def layer_positions(network: Network) -> dict[str | None, int]:
    """Layer name -> its position (None, no layer active: NO_LAYER)."""
    out: dict[str | None, int] = {layer.name: i for i, layer in enumerate(network.layers)}
    out[None] = NO_LAYER
    return out


def rare_outcome_table(spec: Spec, network: Network, records: Sequence[Record], unseen: float) -> RareTable:
    """Per (active layer, low-level action, sensor, value before): the usual values after, and
    the share of tries that ended at another value (see the module's docstring)."""
    low = {a.name for a in spec.actions if a.level == LOW}
    executor = Executor(network)
    positions = layer_positions(network)
    min_tries, min_share = MIN_TRIES, MIN_SHARE
    counts: dict[tuple[int, str, int, Value], Counter[Value]] = {}
    for r in records:
        if r.action not in low:
            continue
        layer = positions[executor.decide_state(r.before).layer]
        for j, s in enumerate(spec.sensors):
            if not s.history:
                counts.setdefault((layer, r.action, j, r.before[j]), Counter())[r.after[j]] += 1
    table: RareTable = {}
    for (layer, action, j, before), seen in sorted(
        counts.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2], str(kv[0][3]))
    ):
        total = sum(seen.values())
        if total < min_tries:
            continue
        usual = [v for v, c in seen.items() if c >= 2 and c / total >= min_share]
        rare = sum(c for v, c in seen.items() if v not in usual)
        table[rare_key(layer, action, spec.sensors[j].name, before)] = {
            "usual": sorted(usual, key=str),
            "rare": round((rare + unseen) / (total + 1), 6),
        }
    return table


def poisson_tail(count: int, mean: float) -> float:
    """P(X >= count) for X Poisson-distributed with this mean."""
    if count <= 0:
        return 1.0
    term = math.exp(-mean)
    below = term
    for k in range(1, count):
        term *= mean / k
        below += term
    return max(0.0, 1.0 - below)


@dataclass
class RareOutcomeTest:
    """The windowed test of the module's docstring, one movement at a time."""

    table: Mapping[str, Mapping[str, object]]
    sensors: tuple[str, ...]
    history: tuple[bool, ...]  # per sensor: a history sensor is never checked
    window: int
    recent: list[tuple[bool, float]] = field(default_factory=list)  # (surprising, its expected chance)
    events: list[object] = field(default_factory=list)  # per recent movement: its surprise, or None
    p_value: float = 1.0  # of the last full window

    def check(self, layer: int, action: str, before: Sequence[Value], after: Sequence[Value]) -> bool | None:
        """Add one movement; whether it was surprising (None: the table has no entry for it)."""
        surprising = False
        keep = 1.0
        found = False
        for j, name in enumerate(self.sensors):
            if self.history[j]:
                continue
            entry = self.table.get(rare_key(layer, action, name, before[j]))
            if entry is None:
                continue
            found = True
            usual = entry["usual"]
            assert isinstance(usual, list)
            keep *= 1.0 - float(entry["rare"])  # type: ignore[arg-type]
            if str(after[j]) not in {str(v) for v in usual}:
                surprising = True
        if not found:
            return None
        event = (layer, action, tuple(before), tuple(after))
        if surprising and event in self.events:
            surprising = False  # the same surprise again is no new evidence (say, a limit cycle)
        self.events.append(event if surprising else None)
        del self.events[: -self.window]
        self.recent.append((surprising, 1.0 - keep))
        del self.recent[: -self.window]
        if len(self.recent) == self.window:
            observed = sum(s for s, _ in self.recent)
            expected = sum(chance for _, chance in self.recent)
            self.p_value = poisson_tail(observed, expected)
        return surprising


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="specs/rover.rfx")
    ap.add_argument("--transitions", type=int, default=3000, help="reflexc learn transitions")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 3])
    ap.add_argument("--problems", type=int, default=30, help="driven training problems per fault")
    ap.add_argument("--steps", type=int, default=200, help="commands per problem at most")
    ap.add_argument("--strategy", default="directed", help="reflexc learn --strategy")
    ap.add_argument("--random-first", type=int, default=400)
    ap.add_argument("--round-size", type=int, default=100)
    ap.add_argument("--window", type=int, default=60)
    ap.add_argument("--unseen", type=float, default=0.2)
    args = ap.parse_args()
    spec = load_spec(args.spec)
    sensors = spec.sensors_ir()
    print(f"{'seed':>4} {'fault':<14} {'checked':>8} {'surprising':>11} {'least chance':>13}")
    for seed in args.seeds:
        raw, knowledge, _ = learn(
            spec,
            args.transitions,
            seed,
            random_first=args.random_first,
            round_size=args.round_size,
            strategy=args.strategy,
        )
        network = knowledge.network
        records = [quantize_transition(sensors, t) for t in raw]
        table = rare_outcome_table(spec, network, records, args.unseen)
        executor = Executor(network)
        positions = layer_positions(network)
        for fault in (None, *sorted(FAULTS)):
            sim = RoverSim(spec)
            sim.set_fault(fault)
            guard = CycleGuard(executor)
            test = RareOutcomeTest(
                table,
                tuple(s.name for s in spec.sensors),
                tuple(s.history for s in spec.sensors),
                args.window,
            )
            least, checked, surprising = 1.0, 0, 0
            for problem in range(args.problems):
                readings = sim.reset(problem_seed(TRAIN_STREAM, 500 + seed, problem))
                guard.reset()
                for step in range(args.steps):
                    action = guard(readings)
                    if action is None:
                        break
                    result = sim.execute(action)
                    r = quantize_transition(
                        sensors, RawTransition(0, step, result.before, action, result.after)
                    )
                    verdict = test.check(
                        positions[executor.decide_state(r.before).layer], action, r.before, r.after
                    )
                    if verdict is not None:
                        checked += 1
                        surprising += verdict
                        least = min(least, test.p_value)
                    readings = result.after
                    if sim.solved:
                        break
            print(f"{seed:>4} {fault or 'none':<14} {checked:>8} {surprising:>11} {least:>13.1g}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
