"""Step 5: the in-memory executor of a reflexion network (the emitted controller must match it)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from reflexc.ir import Layer, Leaf, Literal, Network, Node, Split, State, Value, quantize_readings


@dataclass(frozen=True)
class Decision:
    """What one control cycle decided, and why."""

    action: str | None
    layer: str | None
    subgoal: str | None
    path: tuple[str, ...]
    suppressed: tuple[str, ...]
    goal_reached: bool


class Executor:
    """Each cycle: the first layer whose condition holds and whose subgoal does not is active;
    the layers after it that also match are suppressed; its action or tree decides."""

    def __init__(self, network: Network):
        self.network = network
        self._index = {s.name: i for i, s in enumerate(network.sensors)}

    def quantize(self, readings: Mapping[str, float]) -> State:
        return quantize_readings(self.network.sensors, readings)

    def _holds(self, literals: Sequence[Literal], state: State) -> bool:
        return all(lit.holds(state[self._index[lit.sensor]]) for lit in literals)

    def _walk(self, node: Node, state: State) -> tuple[str | None, list[str]]:
        path: list[str] = []
        while isinstance(node, Split):
            value: Value = state[self._index[node.sensor]]
            for branch_value, child in node.branches:
                if branch_value == value:
                    path.append(f"{node.sensor}={value}")
                    node = child
                    break
            else:
                path.append(f"{node.sensor}={value} (default)")
                node = node.default
        assert isinstance(node, Leaf)
        path.append(f"leaf {node.node_id}")
        return node.action, path

    def _layer_action(self, layer: Layer, state: State) -> tuple[str | None, list[str]]:
        if layer.action is not None:
            return layer.action, []
        if layer.tree is None:
            return None, []
        return self._walk(layer.tree.root, state)

    def decide_state(self, state: State) -> Decision:
        net = self.network
        if self._holds(net.goal.literals, state):
            return Decision(None, None, None, (), (), True)
        active: tuple[Layer, str, list[str]] | None = None
        suppressed: list[str] = []
        for layer in net.layers:
            if not self._holds(layer.condition.literals, state):
                continue
            if layer.subgoal.holds(state[self._index[layer.subgoal.sensor]]):
                continue
            if active is not None:
                suppressed.append(layer.name)
                continue
            action, path = self._layer_action(layer, state)
            if action is None:
                continue  # "no action needed" leaf: the layer steps aside
            active = (layer, action, path)
        if active is None:
            return Decision(net.fallback, None, None, (), tuple(suppressed), False)
        layer, action, path = active
        return Decision(action, layer.name, str(layer.subgoal), tuple(path), tuple(suppressed), False)

    def decide(self, readings: Mapping[str, float]) -> str | None:
        return self.decide_state(self.quantize(readings)).action


CYCLE_PERIOD = 4  # the longest period a limit cycle is looked for with


class CycleGuard:
    """Each cycle's decision, out of limit cycles: once the same (state, action) sequence of
    period at most CYCLE_PERIOD has repeated `repeats` times, `escape` is issued for the next
    `moves` cycles instead. The emitted Controller.act does exactly this (docs/semantics.md)."""

    def __init__(self, executor: Executor):
        self.executor = executor
        meta = executor.network.metadata
        escape = meta.get("cycle_escape") or None
        self.escape: str | None = None if escape is None else str(escape)
        self.moves = int(meta.get("cycle_escape_moves", 2))  # type: ignore[call-overload]
        self.repeats = int(meta.get("cycle_repeats", 3))  # type: ignore[call-overload]
        self.cycles = 0
        self.reset()

    def reset(self) -> None:
        self._history: list[tuple[State, str]] = []
        self._left = 0

    def __call__(self, readings: Mapping[str, float]) -> str | None:
        state = self.executor.quantize(readings)
        action = self.executor.decide_state(state).action
        if action is None or self.escape is None:
            self.reset()
            return action
        issued = action
        if self._left:
            self._left -= 1
            issued = self.escape
        history = self._history
        history.append((state, action))
        if len(history) > CYCLE_PERIOD * self.repeats:
            del history[0]
        for period in range(1, CYCLE_PERIOD + 1):
            n = period * self.repeats
            if len(history) >= n and all(history[-n + i] == history[-n + i % period] for i in range(n)):
                self.cycles += 1
                self._history = []
                self._left = self.moves
                break
        return issued
