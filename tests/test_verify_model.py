"""The whole-space check's shortcuts against the plain definitions they stand for, value for value."""

from __future__ import annotations

import itertools
import random
from pathlib import Path

import networkx as nx
import pytest

from reflexc.ir import Network, Record, State
from reflexc.learn.model import learn_model
from reflexc.logs.jsonl import Quantizer
from reflexc.pipeline import compile_records
from reflexc.plan.executor import Executor
from reflexc.plan.verify import HORIZON, _chances, _entered
from reflexc.robots.collect import collect
from reflexc.spec import load_spec
from tests.toy import toy_records, toy_spec

ROVER = Path(__file__).resolve().parent.parent / "specs/rover.rfx"

Moves = dict[State, tuple[tuple[State, float], ...]]


def _random_moves(rng: random.Random, size: int) -> tuple[Moves, set[State]]:
    """Sparse moves over `size` states, with goal states and states that have no moves among
    the successors, cycles and self-loops, and up to ten outcomes a state."""
    states: list[State] = [(i,) for i in range(size)]
    goal = {s for s in states if rng.random() < 0.1}
    ends = {s for s in states if s not in goal and rng.random() < 0.1}  # no moves: dead ends
    moves: Moves = {}
    for s in states:
        if s in goal or s in ends:
            continue
        out = rng.sample(states, min(size, rng.choice([0, 1, 1, 2, 2, 3, 5, 10])))
        weights = [rng.random() + 0.01 for _ in out]
        moves[s] = tuple((after, w / sum(weights)) for after, w in zip(out, weights))
    return moves, goal


def _plain_chances(moves: Moves, goal: set[State]) -> dict[State, float]:
    """_chances as its docstring defines it: every state's round, state by state."""
    chance: dict[State, float] = {s: 0.0 for s in moves}
    for _ in range(HORIZON):
        new = {
            s: sum(p for after, p in out if after in goal) + sum(p * chance[a] for a, p in out if a in chance)
            for s, out in moves.items()
        }
        delta = max((new[s] - chance[s] for s in moves), default=0.0)
        chance = new
        if delta < 1e-6:
            break
    return chance


@pytest.mark.parametrize("seed", range(12))
def test_the_chances_are_the_plain_rounds_bit_for_bit(seed: int) -> None:
    rng = random.Random(seed)
    moves, goal = _random_moves(rng, rng.choice([1, 5, 40, 300]))
    got, want = _chances(moves, goal), _plain_chances(moves, goal)
    assert list(got) == list(want)
    assert [repr(c) for c in got.values()] == [repr(c) for c in want.values()]  # repr: the bits, the type


def test_the_chances_of_no_states_are_none() -> None:
    assert _chances({}, set()) == {}


@pytest.mark.parametrize("seed", range(6))
def test_the_states_entered_are_the_starts_and_all_they_lead_to(seed: int) -> None:
    rng = random.Random(seed)
    moves, _ = _random_moves(rng, 200)
    graph: nx.DiGraph = nx.DiGraph()
    graph.add_edges_from((s, after) for s, out in moves.items() for after, _ in out)
    starts = [s for s in graph if rng.random() < 0.05]
    want = set(starts).union(*(nx.descendants(graph, s) for s in starts))
    assert _entered(moves, starts) == want


def _decisions_agree(executor: Executor, states: list[State]) -> None:
    for state in states:
        decision = executor.decide_state(state)
        assert executor.choose(state) == (decision.goal_reached, decision.layer, decision.action)


def test_choose_is_what_decide_state_decides_in_every_toy_state() -> None:
    knowledge = compile_records(toy_spec(), toy_records(800, 1))
    domains = [sensor.domain for sensor in knowledge.network.sensors]
    _decisions_agree(Executor(knowledge.network), list(itertools.product(*domains)))


@pytest.fixture(scope="module")
def rover() -> tuple[Network, list[Record]]:
    """The rover's network compiled from 600 random transitions, and their records."""
    spec = load_spec(ROVER)
    quantize = Quantizer(spec.sensors_ir()).transition
    records = [quantize(t) for t in collect(spec, 600, 1)]
    return compile_records(spec, records).network, records


def test_choose_is_what_decide_state_decides_in_rover_states(rover: tuple[Network, list[Record]]) -> None:
    network, _ = rover
    states = list(itertools.product(*(sensor.domain for sensor in network.sensors)))
    _decisions_agree(Executor(network), random.Random(1).sample(states, 2000))


def test_a_prediction_is_the_same_whatever_was_predicted_before(rover: tuple[Network, list[Record]]) -> None:
    """The model keeps its invariants' states, its ranking text and its predictions: one made after
    many others is the one a model that kept nothing makes."""
    _, records = rover
    spec = load_spec(ROVER)
    model = learn_model(spec, records)
    states = list(itertools.product(*model.domains))
    asked = [
        (action, state) for action in spec.action_names for state in random.Random(2).sample(states, 150)
    ]
    warm = [model.outcomes(action, state) for action, state in asked]
    for (action, state), outcome in list(zip(asked, warm))[::40]:  # a model learned per prediction
        assert learn_model(spec, records)._predict(action, state) == outcome
