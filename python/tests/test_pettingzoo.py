"""PettingZoo's own API and seed tests on zoo's multi-agent envs."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from pettingzoo import ParallelEnv
from pettingzoo.test import parallel_api_test, parallel_seed_test

import zoo


@pytest.mark.parametrize("name", ["mpe-spread", "bimanual-catch"])
def test_parallel_api(name: str):
    env = zoo.make(name)
    assert isinstance(env, ParallelEnv)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(env, num_cycles=1000)
    assert not [str(w.message) for w in caught]


def test_parallel_seed():
    parallel_seed_test(lambda: zoo.make("mpe-spread"))


def test_roster_state_and_per_agent_results():
    env = zoo.make("bimanual-catch")
    assert env.possible_agents == ["catcher", "thrower"]
    assert env.observation_space("catcher").shape == (253,)
    assert env.action_space("thrower").shape == (6,)
    obs, infos = env.reset(seed=4)
    assert env.agents == env.possible_agents and set(infos) == set(env.agents)
    state = env.state()
    assert state in env.state_space
    # zoo's global state is the thrower's observation.
    np.testing.assert_array_equal(state, obs["thrower"])
    actions = {a: env.action_space(a).sample() for a in env.agents}
    obs, rewards, terms, truncs, infos = env.step(actions)
    assert set(rewards) == set(terms) == set(truncs) == set(infos) == {"catcher", "thrower"}
    assert "success" in infos["catcher"]
    with pytest.raises(ValueError, match="missing"):
        env.step({"catcher": actions["catcher"]})


def test_agents_empty_after_the_episode():
    env = zoo.make("mpe-spread")
    env.reset(seed=0)
    steps = 0
    while env.agents:
        _, _, terms, truncs, _ = env.step({a: env.action_space(a).sample() for a in env.agents})
        steps += 1
    assert steps == env.max_episode_steps and all(truncs.values()) and not any(terms.values())


def test_pettingzoo_style_entry_points():
    from pettingzoo import AECEnv
    from pettingzoo.test import api_test

    par = zoo.parallel_env("mpe-spread", local_ratio=0.25)
    assert isinstance(par, ParallelEnv)
    assert par.possible_agents == ["agent_0", "agent_1", "agent_2"]
    parallel_api_test(par, num_cycles=50)
    aec = zoo.env("mpe-spread")
    assert isinstance(aec, AECEnv)
    api_test(aec, num_cycles=50)
    # The AEC form plays the parallel env: after a full round of the same actions, the same
    # observations.
    ref = zoo.parallel_env("mpe-spread")
    obs, _ = ref.reset(seed=8)
    aec.reset(seed=8)
    np.testing.assert_array_equal(aec.observe("agent_1"), obs["agent_1"])
    actions = {a: 1 for a in ref.agents}
    obs, *_ = ref.step(actions)
    for agent in aec.agent_iter(len(actions)):
        aec.step(actions[agent])
    np.testing.assert_array_equal(aec.observe("agent_1"), obs["agent_1"])
    with pytest.raises(ValueError, match="unknown env"):
        zoo.parallel_env("nope")
