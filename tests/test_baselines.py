"""The curve's references: the scripted true-state rover solves the problems; Q-learning is reproducible."""

from __future__ import annotations

import pytest

from reflexc.errors import ReflexcError
from reflexc.robots.collect import EVAL_STREAM, problem_seed
from reflexc.robots.rover import RoverSim
from reflexc.robots.rover.reference import oracle_policy
from reflexc.runs.baselines import QLearning
from reflexc.runs.evaluate import run_episode
from tests.sim_helpers import rover_spec_for_tests

gym_env = pytest.importorskip("reflexc.robots.gym_env")


def test_scripted_rover_solves_nearly_every_problem() -> None:
    spec = rover_spec_for_tests()
    sim = RoverSim(spec)
    policy = oracle_policy(spec, sim)
    episodes = [run_episode(spec, sim, policy, problem_seed(EVAL_STREAM, 1, i)) for i in range(20)]
    assert sum(e.solved for e in episodes) >= 18
    # It counts what the seven actions cost: every solved problem took movements, and PB/PP/WO.
    assert all(e.commands > e.movements > 0 for e in episodes if e.solved)


def test_scripted_rover_does_not_depend_on_the_problems_before() -> None:
    spec = rover_spec_for_tests()
    seeds = [problem_seed(EVAL_STREAM, 3, i) for i in range(3)]
    sim = RoverSim(spec)
    policy = oracle_policy(spec, sim)
    in_a_row = [run_episode(spec, sim, policy, s) for s in seeds]
    alone = run_episode(spec, sim, oracle_policy(spec, sim), seeds[2])
    assert alone == in_a_row[2]


def _trained(transitions: int, seed: int) -> QLearning:
    spec = rover_spec_for_tests()
    return QLearning().train(gym_env.RobotEnv(spec), transitions, seed)


def test_q_learning_uses_exactly_the_given_transitions_and_is_deterministic() -> None:
    a, b = _trained(450, 7), _trained(450, 7)
    assert a.steps_ == 450
    assert a.q_ == b.q_ and (a.problems_, a.solved_) == (b.problems_, b.solved_)
    # 450 steps with a 200-step budget per problem: three problems begun (unless one was solved).
    assert a.problems_ >= 3
    assert _trained(450, 8).q_ != a.q_


def test_q_learning_policy_answers_every_state_with_an_action() -> None:
    spec = rover_spec_for_tests()
    learner = _trained(200, 1)
    policy = learner.policy()
    sim = RoverSim(spec)
    readings = sim.reset(problem_seed(EVAL_STREAM, 1, 0))
    assert policy(readings) in spec.action_names
    # A state training never met gets the fixed default (the spec's fallback).
    learner.q_.clear()
    assert policy(readings) == str(spec.parameters["fallback"])


def test_q_learning_policy_needs_training_first() -> None:
    with pytest.raises(ReflexcError, match="before train"):
        QLearning().policy()


def test_an_episode_stops_at_its_command_budget() -> None:
    spec = rover_spec_for_tests()
    sim = RoverSim(spec)
    seed = problem_seed(EVAL_STREAM, 1, 0)
    whole = run_episode(spec, sim, oracle_policy(spec, sim), seed)
    assert whole.solved and whole.commands > 5
    cut = run_episode(spec, sim, oracle_policy(spec, sim), seed, max_commands=5)
    assert (cut.solved, cut.commands, cut.reason) == (False, 5, "budget")
