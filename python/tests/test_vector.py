"""`zoo.make_vec`: a Gymnasium VectorEnv on zoo's VecEnv."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, VectorEnv

import zoo


def test_vector_api():
    envs = zoo.make_vec("bimanual-catch-sa", 4, max_episode_steps=5)
    assert isinstance(envs, VectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.num_envs == 4
    assert envs.observation_space.shape == (4, 253) and envs.action_space.shape == (4, 44)
    obs, infos = envs.reset(seed=1)
    assert obs in envs.observation_space and infos == {}
    again, _ = envs.reset(seed=1)
    np.testing.assert_array_equal(obs, again)
    assert len({tuple(o) for o in obs}) == 4, "envs get different seeds"
    for t in range(6):
        obs, rew, term, trunc, infos = envs.step(envs.action_space.sample())
        assert obs.shape == (4, 253) and rew.shape == term.shape == trunc.shape == (4,)
        assert term.dtype == trunc.dtype == np.bool_
        # The 5th step truncates every env; the 6th resets them (reward 0, no flags).
        assert trunc.all() == (t == 4)
        if t == 5:
            assert not rew.any() and not trunc.any() and not term.any()
        assert infos["success"].shape == (4,) and infos["_success"].all()
    envs.close()


def test_copy_false_reuses_arrays_and_copy_true_does_not():
    shared = zoo.make_vec("cartpole", 2, copy=False)
    a, _ = shared.reset(seed=0)
    b = shared.step(np.array([0, 1]))[0]
    assert a is b
    fresh = zoo.make_vec("cartpole", 2)
    a, _ = fresh.reset(seed=0)
    b = fresh.step(np.array([0, 1]))[0]
    assert a is not b and not np.shares_memory(a, b)


def test_bad_seeds_and_actions_raise():
    envs = zoo.make_vec("cartpole", 2)
    with pytest.raises(ValueError, match="one root seed"):
        envs.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="seed"):
        envs.reset(seed=-1)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="expected shape"):
        envs.step(np.zeros(3))
    with pytest.raises(ValueError, match="outside"):
        envs.step(np.array([0, 2]))
    with pytest.raises(ValueError, match="at least 1"):
        zoo.make_vec("cartpole", 0)
