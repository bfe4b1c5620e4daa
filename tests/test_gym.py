"""The Gymnasium wrapper (reflexc.robots.gym_env): the env checker, spaces, rewards, truncation, no-gymnasium."""

from __future__ import annotations

import importlib
import subprocess
import sys
import warnings

import pytest

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

from reflexc.errors import ReflexcError  # noqa: E402
from reflexc.robots.gym_env import RobotEnv  # noqa: E402
from tests.sim_helpers import designer_action, rover_spec_for_tests  # noqa: E402

SPEC = rover_spec_for_tests()


def test_passes_the_gymnasium_env_checker() -> None:
    env = RobotEnv(SPEC)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    # The only warning allowed: render modes cannot be tried on an env not made by gymnasium.make.
    assert [str(w.message) for w in caught if "render" not in str(w.message)] == []


def test_spaces_follow_the_spec() -> None:
    env = RobotEnv(SPEC)
    assert list(env.observation_space.nvec) == [len(s.domain) for s in SPEC.sensors]
    assert env.action_space.n == len(SPEC.action_names)
    obs, info = env.reset(seed=5)
    assert env.observation_space.contains(obs)
    decoded = env.decode(obs)
    assert tuple(decoded.values()) == env.sim.state()
    assert set(info["readings"]) == set(SPEC.sensor_names)


def test_seeded_reset_and_problem_seed_option_repeat_the_problem() -> None:
    env = RobotEnv(SPEC)
    _, info = env.reset(seed=11)
    first = env.sim.problem
    env.reset(seed=12)
    assert env.sim.problem != first
    env.reset(options={"problem_seed": info["problem_seed"]})
    assert env.sim.problem == first


def test_random_rollout_truncates_at_the_step_budget() -> None:
    env = RobotEnv(SPEC, {"step_budget": 25})
    env.reset(seed=3)
    env.action_space.seed(3)
    steps = 0
    terminated = truncated = False
    while not (terminated or truncated) and steps < 100:
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        steps += 1
        assert env.observation_space.contains(obs)
    assert terminated or (truncated and steps == 25)
    assert reward == (1.0 if terminated else 0.0)


def test_designer_controller_solves_with_step_costs_then_reward_one() -> None:
    env = RobotEnv(SPEC, step_cost=0.01)
    obs, _ = env.reset(seed=0)
    rewards = []
    for _ in range(env.step_budget):
        action = designer_action(env.decode(obs))
        assert action is not None
        obs, reward, terminated, truncated, _ = env.step(SPEC.action_names.index(action))
        rewards.append(reward)
        if terminated or truncated:
            break
    assert terminated and not truncated and env.sim.solved
    assert rewards[-1] == 1.0 and set(rewards[:-1]) == {-0.01}


def test_bad_actions_and_step_before_reset() -> None:
    env = RobotEnv(SPEC)
    with pytest.raises(ReflexcError, match="before reset"):
        env.step(0)
    env.reset(seed=1)
    with pytest.raises(ReflexcError, match="not an index"):
        env.step(len(SPEC.action_names))


def test_without_gymnasium_the_import_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "gymnasium", None)  # makes `import gymnasium` fail
    monkeypatch.delitem(sys.modules, "reflexc.robots.gym_env")
    with pytest.raises(ReflexcError, match="pip install gymnasium"):
        importlib.import_module("reflexc.robots.gym_env")


def test_reflexc_does_not_import_gymnasium_or_matplotlib_on_its_own() -> None:
    # A fresh interpreter: the simulator, collection and the CLI command module stay light.
    code = (
        "import sys, reflexc.robots.rover, reflexc.robots.collect, reflexc.robots.parallel, reflexc.cli; "
        "print(sorted(m for m in ('gymnasium', 'matplotlib') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
