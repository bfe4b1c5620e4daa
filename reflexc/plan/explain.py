"""Why a network decides what it does in a state: one verdict per layer, from the Executor's own run.

What `reflexc explain` prints comes from here, so it is what the network decides
(docs/reference/semantics.md), not a re-derivation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from reflexc.errors import ReflexcError
from reflexc.ir import Network, SensorIR, State, Value, quantize_readings
from reflexc.plan.executor import Decision, Executor


def _items(text: str, flag: str, sensors: Sequence[SensorIR]) -> dict[str, str]:
    """`k=v,k=v` as a dict; each sensor exactly once, every one named."""
    names = [s.name for s in sensors]
    listing = ", ".join(names)
    pairs: dict[str, str] = {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            raise ReflexcError(f"{flag}: an empty item in {text!r}; write k=v,k=v with one item per sensor")
        key, sep, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value:
            raise ReflexcError(f"{flag}: {item!r} is not sensor=value")
        if key not in names:
            raise ReflexcError(f"{flag}: unknown sensor {key!r}; the sensors are {listing}")
        if key in pairs:
            raise ReflexcError(f"{flag}: sensor {key!r} is given twice")
        pairs[key] = value
    for name in names:
        if name not in pairs:
            raise ReflexcError(f"{flag}: no value for sensor {name!r}; give each of {listing} once")
    return pairs


def _symbol(sensor: SensorIR, text: str) -> Value:
    domain = sensor.domain
    values = ", ".join(map(str, domain))
    bad = ReflexcError(f"--state: sensor {sensor.name!r} has no value {text!r}; its values are {values}")
    if all(isinstance(v, int) for v in domain):
        try:
            number = int(text)
        except ValueError:
            raise bad from None
        if number not in domain:
            raise bad
        return number
    for v in domain:
        if str(v) == text:
            return v
    raise bad


def parse_state(network: Network, text: str) -> State:
    """A quantized state from `k=v,...`: ints for discrete and bool sensors, class labels otherwise."""
    pairs = _items(text, "--state", network.sensors)
    return tuple(_symbol(s, pairs[s.name]) for s in network.sensors)


def parse_readings(network: Network, text: str) -> State:
    """Raw numeric readings `k=x,...`, quantized by the network's sensors."""
    pairs = _items(text, "--readings", network.sensors)
    readings: dict[str, float] = {}
    for name, raw in pairs.items():
        try:
            number = float(raw)
        except ValueError:
            raise ReflexcError(f"--readings: sensor {name!r}: {raw!r} is not a number") from None
        if math.isnan(number):
            raise ReflexcError(f"--readings: sensor {name!r}: a reading must be a number, not nan")
        readings[name] = number
    try:
        return quantize_readings(network.sensors, readings)
    except (KeyError, ValueError) as exc:
        raise ReflexcError(f"--readings: {exc.args[0]}") from None


@dataclass(frozen=True)
class Verdict:
    """What one layer did in the cycle, and why."""

    index: int
    name: str
    status: str  # active, suppressed, stepped aside, not matched, subgoal holds, not scanned
    reason: str


@dataclass(frozen=True)
class Explanation:
    state: tuple[tuple[str, Value], ...]
    decision: Decision
    verdicts: tuple[Verdict, ...]
    fallback_used: bool


def explain_state(network: Network, state: State) -> Explanation:
    """Run the Executor on the state and say, for every layer, why it fired or did not."""
    decision = Executor(network).decide_state(state)
    index = {s.name: i for i, s in enumerate(network.sensors)}
    verdicts = []
    for layer in network.layers:
        failing = next(
            (lit for lit in layer.condition.literals if not lit.holds(state[index[lit.sensor]])), None
        )
        if decision.goal_reached:
            status, reason = "not scanned", f"the goal holds ({network.goal})"
        elif failing is not None:
            status, reason = (
                "not matched",
                f"{failing} does not hold ({failing.sensor}={state[index[failing.sensor]]})",
            )
        elif layer.subgoal.holds(state[index[layer.subgoal.sensor]]):
            status, reason = "subgoal holds", f"subgoal already holds ({layer.subgoal})"
        elif layer.name == decision.layer:
            how = f"tree path {' -> '.join(decision.path)}" if decision.path else "its fixed action"
            status, reason = "active", f"{decision.action} by {how}"
        elif layer.name in decision.suppressed:
            status, reason = "suppressed", f"matched, but {decision.layer} comes first"
        else:
            # Matched yet neither active nor suppressed: the executor went past it, which it
            # does only when the layer's tree reaches a "no action needed" leaf.
            status, reason = "stepped aside", "matched, but its tree says no action is needed here"
        verdicts.append(Verdict(layer.index, layer.name, status, reason))
    named = tuple((s.name, state[i]) for i, s in enumerate(network.sensors))
    fallback_used = not decision.goal_reached and decision.layer is None
    return Explanation(named, decision, tuple(verdicts), fallback_used)


def explanation_dict(e: Explanation) -> dict[str, Any]:
    d = e.decision
    return {
        "state": dict(e.state),
        "goal_reached": d.goal_reached,
        "action": d.action,
        "fallback_used": e.fallback_used,
        "layer": d.layer,
        "subgoal": d.subgoal,
        "path": list(d.path),
        "suppressed": list(d.suppressed),
        "layers": [
            {"index": v.index, "name": v.name, "status": v.status, "reason": v.reason} for v in e.verdicts
        ],
    }
