"""Gymnasium's own checker on zoo's one-agent envs."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import zoo

# Warnings Gymnasium's checker gives its own envs too: Pendulum-v1's torque Box is [-2, 2], not
# [-1, 1]; the catch's observations are an unbounded Box, as those of Gymnasium's MuJoCo envs (Ant-v5,
# Humanoid-v5). Any other warning fails the test.
ALLOWED = (
    "we recommend using a symmetric and normalized space",
    "A Box observation space minimum value is -infinity",
    "A Box observation space maximum value is infinity",
)


@pytest.mark.parametrize(
    ("name", "render_mode"),
    [("cartpole", None), ("pendulum", None), ("bimanual-catch-sa", "rgb_array")],
)
def test_check_env(name: str, render_mode: str | None):
    env = zoo.make(name, render_mode=render_mode)
    assert isinstance(env, gymnasium.Env)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    unexpected = [str(w.message) for w in caught if not any(a in str(w.message) for a in ALLOWED)]
    assert not unexpected, unexpected


def test_spaces_and_info_follow_zoo():
    env = zoo.make("cartpole")
    assert env.action_space == gymnasium.spaces.Discrete(2)
    assert env.observation_space.shape == (4,) and env.observation_space.dtype == np.float32
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and info == {}
    # Gymnasium's CartPole-v1 starts every state variable in U(-0.05, 0.05).
    assert np.all(np.abs(obs) <= 0.05)
    _, reward, terminated, truncated, info = env.step(1)
    assert (reward, terminated, truncated) == (1.0, False, False)
    catch = zoo.make("bimanual-catch-sa")
    catch.reset(seed=1)
    _, _, _, _, info = catch.step(catch.action_space.sample())
    assert "success" in info and all(isinstance(v, float) for v in info.values()), info


def test_truncation_is_apart_from_termination():
    env = zoo.make("pendulum", max_episode_steps=5)
    env.reset(seed=0)
    flags = [env.step(np.zeros(1, dtype=np.float32))[2:4] for _ in range(5)]
    assert flags == [(False, False)] * 4 + [(False, True)]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, dtype=np.float32))


def test_render_through_zoo_renderer():
    env = zoo.make("bimanual-catch-sa", render_mode="rgb_array")
    env.reset(seed=2)
    frame = env.render()
    assert frame.shape == (360, 480, 3) and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 50, "a scene, not a flat colour"
    for _ in range(10):
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert not np.array_equal(env.render(), frame), "the thrown object moved"
    with pytest.raises(ValueError, match="cannot render"):
        zoo.make("cartpole", render_mode="rgb_array")


def test_spec_remakes_the_env_with_its_overrides():
    env = zoo.make("pendulum", max_episode_steps=7)
    again = gymnasium.make(env.spec)
    assert again.unwrapped.max_episode_steps == 7


def test_bad_actions_raise():
    env = zoo.make("cartpole")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="outside"):
        env.step(2)


def test_importing_zoo_registers_its_one_agent_envs_with_gymnasium():
    ids = zoo.gym_ids()
    assert ids["cartpole"] == "zoo/CartPole-v1" and ids["pendulum"] == "zoo/Pendulum-v1"
    assert ids["bimanual-catch-sa"] == "zoo/BimanualCatch-v0"
    assert ids["point-goal"] == "zoo/PointGoal-v0"
    # The multi-agent envs are PettingZoo's (zoo.parallel_env, zoo.env).
    assert "mpe-spread" not in ids and "bimanual-catch" not in ids
    assert len(set(ids.values())) == len(ids), "one id per env"
    for name, gym_id in ids.items():
        env = gymnasium.make(gym_id)
        assert env.unwrapped.name == name and env.spec.id == gym_id
        direct = zoo.make(name)
        got, _ = env.reset(seed=3)
        want, _ = direct.reset(seed=3)
        np.testing.assert_array_equal(got, want)
        direct.action_space.seed(5)
        for _ in range(5):
            action = direct.action_space.sample()
            a, b = env.step(action), direct.step(action)
            np.testing.assert_array_equal(a[0], b[0])
            assert a[1:4] == b[1:4], name


def test_gymnasium_make_passes_env_keys_and_refuses_bad_ones():
    env = gymnasium.make("zoo/BimanualCatch-v0", noise_scale=2.0)
    assert env.spec.kwargs == {"name": "bimanual-catch-sa", "noise_scale": 2.0}
    again = gymnasium.make(env.spec)
    assert again.spec.kwargs["noise_scale"] == 2.0
    with pytest.raises(ValueError, match="nope"):
        gymnasium.make("zoo/CartPole-v1", nope=1)
    with pytest.raises(gymnasium.error.NameNotFound):
        gymnasium.make("zoo/Nope-v0")
