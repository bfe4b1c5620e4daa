"""Step 5: the in-memory executor of a reflexion network (the emitted controller must match it).

Its tree walk and limit-cycle guard are the controller's own code (reflexc.runtime), imported
here and pasted into controller.py.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from reflexc.ir import Layer, Literal, Network, State, Tree, quantize_readings
from reflexc.learn.escape import EscapeLater
from reflexc.learn.trees import NodeRow, WalkRow, tree_tables
from reflexc.runtime.cycles import _CycleGuard
from reflexc.runtime.trees import _path, _walk
from reflexc.spec.model import DEFAULTS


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
        self._names = tuple(s.name for s in network.sensors)
        # Each layer's tree as the tables the controller reads, by the tree's id (the network keeps it).
        self._tables = {
            id(layer.tree): tree_tables(layer.tree.root, self._index)
            for layer in network.layers
            if layer.tree is not None
        }

    def quantize(self, readings: Mapping[str, float]) -> State:
        return quantize_readings(self.network.sensors, readings)

    def _holds(self, literals: Sequence[Literal], state: State) -> bool:
        return all(lit.holds(state[self._index[lit.sensor]]) for lit in literals)

    def _tables_of(self, tree: Tree) -> tuple[tuple[WalkRow, ...], tuple[NodeRow, ...]]:
        tables: tuple[tuple[WalkRow, ...], tuple[NodeRow, ...]] | None = self._tables.get(id(tree))
        if tables is None:  # a tree of another network
            tables = tree_tables(tree.root, self._index)
        return tables

    def _walk(self, tree: Tree, state: State) -> tuple[str | None, list[str]]:
        """The action at the leaf `state` reaches, and the tests that led there (explain()'s path)."""
        walk, nodes = self._tables_of(tree)
        action, leaf = _walk(walk, state)
        return action, _path(nodes, leaf, self._names, state)

    def _layer_action(self, layer: Layer, state: State) -> tuple[str | None, list[str]]:
        if layer.action is not None:
            return layer.action, []
        if layer.tree is None:
            return None, []
        return self._walk(layer.tree, state)

    def _matches(self, layer: Layer, state: State) -> bool:
        """Whether the layer's condition holds in `state` and its subgoal does not."""
        return self._holds(layer.condition.literals, state) and not layer.subgoal.holds(
            state[self._index[layer.subgoal.sensor]]
        )

    def choose(self, state: State) -> tuple[bool, str | None, str | None]:
        """decide_state()'s goal_reached, layer and action alone, without the tests that led
        there or the layers suppressed (for a check that runs the network over every state)."""
        net = self.network
        if self._holds(net.goal.literals, state):
            return True, None, None
        for layer in net.layers:
            if not self._matches(layer, state):
                continue
            if layer.action is not None:
                return False, layer.name, layer.action
            if layer.tree is not None:
                action = _walk(self._tables_of(layer.tree)[0], state)[0]
                if action is not None:  # "no action needed" leaf: the layer steps aside
                    return False, layer.name, action
        return False, None, net.fallback

    def decide_state(self, state: State) -> Decision:
        net = self.network
        if self._holds(net.goal.literals, state):
            return Decision(None, None, None, (), (), True)
        active: tuple[Layer, str, list[str]] | None = None
        suppressed: list[str] = []
        for layer in net.layers:
            if not self._matches(layer, state):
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


CYCLE_PERIOD = 64  # the longest period a limit cycle is looked for with (any period costs the same)


class CycleGuard(_CycleGuard):
    """Each cycle's decision, out of limit cycles: once the same (state, action) sequence of
    period at most CYCLE_PERIOD has repeated `repeats` times, `escape` is issued for the next
    `moves` cycles instead; a cycle noticed again at once gets an escape not issued yet while
    the robot stays caught (the named one, the escape tree's answer, then each action in turn;
    with no named escape, in each state noticed, the tree's answer there, then each action).
    The emitted Controller.act runs the same guard (docs/reference/semantics.md)."""

    escape: str | Callable[[State], str | None] | None  # the named action, or the escape tree's walk
    again: Callable[[State], str | None] | None  # the escape tree's walk, when an action is named
    moves: int
    repeats: int
    cycles: int

    def __init__(self, executor: Executor, later: EscapeLater | None = None):
        """`later`: the escape tree to grow when a cycle first asks for it, in place of the
        network's (`reflexc learn`'s rounds compile networks without it)."""
        self.executor = executor
        meta = executor.network.metadata
        named = meta.get("cycle_escape") or None
        moves = int(meta.get("cycle_escape_moves", DEFAULTS.cycle_escape_moves))  # type: ignore[call-overload]
        repeats = int(meta.get("cycle_repeats", DEFAULTS.cycle_repeats))  # type: ignore[call-overload]
        walk: Callable[[State], str | None] | None = None
        has_tree = later.exists if later is not None else executor.network.escape is not None
        if has_tree:
            index = {name: i for i, name in enumerate(executor._names)}
            tables: list[tuple[WalkRow, ...]] = []

            def walk(state: State) -> str | None:
                """The escape tree walked as the controller's _escape walks it, on the whole state."""
                if not tables:
                    tree = later.tree() if later is not None else executor.network.escape
                    assert tree is not None
                    tables.append(tree_tables(tree.root, index)[0])
                action: str | None = _walk(tables[0], state)[0]
                return action

        if named is None:
            super().__init__(CYCLE_PERIOD, repeats, walk, moves, None, executor.network.actions)
        else:
            super().__init__(CYCLE_PERIOD, repeats, str(named), moves, walk, executor.network.actions)

    def __call__(self, readings: Mapping[str, float]) -> str | None:
        state = self.executor.quantize(readings)
        issued: str | None = self.issue(state, self.executor.decide_state(state).action)
        return issued
