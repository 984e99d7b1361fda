"""Trajectories through the Python package equal the Rust envs' for the same seed and actions.

The reference is `target/release/examples/trajectory` (examples/trajectory.rs), which drives the
env's `MultiAgentEnv` directly in Rust: reset with the seed, step, `reset(None)` after an episode.
Every float must match bit for bit.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

import zoo
from zoo import _zoo
from conftest import rust_binary


def rust_trajectory(name: str, seed: int, actions: list[np.ndarray], sets: dict[str, object] | None = None):
    """The Rust events for `actions` (each all agents' actions concatenated)."""
    args = [str(rust_binary("examples/trajectory")), "--env", name, "--seed", str(seed)]
    for k, v in (sets or {}).items():
        args += ["--set", f"{k}={v}"]
    payload = json.dumps([[float(x) for x in np.asarray(a, dtype=np.float32).reshape(-1)] for a in actions])
    r = subprocess.run(args, input=payload, capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def f32(values) -> np.ndarray:
    return np.asarray(values, dtype=np.float32)


def assert_same(got, want, what: str):
    np.testing.assert_array_equal(f32(got), f32(want), err_msg=what)


@pytest.mark.parametrize(
    ("name", "sets", "steps"),
    [
        ("cartpole", {}, 120),
        ("pendulum", {"max_episode_steps": 30}, 70),
        ("bimanual-catch-sa", {"max_episode_steps": 12, "noise_scale": 1.2}, 30),
    ],
)
def test_gymnasium_env_matches_rust(name: str, sets: dict, steps: int):
    env = zoo.make(name, **sets)
    env.action_space.seed(7)
    actions = [env.action_space.sample() for _ in range(steps)]
    events = rust_trajectory(name, 11, actions, sets)
    obs, _ = env.reset(seed=11)
    k = 0
    assert_same(obs, events[k]["reset"]["obs"], "reset obs")
    episodes = 0
    for t, a in enumerate(actions):
        obs, reward, terminated, truncated, info = env.step(a)
        k += 1
        want = events[k]["step"]
        assert_same(obs, want["obs"], f"obs at step {t}")
        assert np.float32(reward) == f32(want["rewards"])[0], f"reward at step {t}"
        assert (terminated, truncated) == (want["terminated"], want["truncated"]), f"flags at step {t}"
        assert_same(list(info.values()), want["info"], f"info at step {t}")
        if terminated or truncated:
            episodes += 1
            obs, _ = env.reset()
            k += 1
            assert_same(obs, events[k]["reset"]["obs"], f"reset obs after step {t}")
    assert k == len(events) - 1
    assert episodes >= 1, "the trajectory crosses an episode end"


@pytest.mark.parametrize(
    ("name", "sets", "steps"), [("mpe-spread", {}, 60), ("bimanual-catch", {"max_episode_steps": 10}, 25)]
)
def test_parallel_env_matches_rust(name: str, sets: dict, steps: int):
    env = zoo.make(name, **sets)
    for i, a in enumerate(env.possible_agents):
        env.action_space(a).seed(5 + i)
    actions = [{a: env.action_space(a).sample() for a in env.possible_agents} for _ in range(steps)]
    flat = [
        np.concatenate([np.asarray(d[a], dtype=np.float32).reshape(-1) for a in env.possible_agents])
        for d in actions
    ]
    events = rust_trajectory(name, 3, flat, sets)
    obs, _ = env.reset(seed=3)
    k = 0
    cat = lambda o: np.concatenate([np.asarray(o[a]).reshape(-1) for a in env.possible_agents])  # noqa: E731
    assert_same(cat(obs), events[0]["reset"]["obs"], "reset obs")
    assert_same(env.state(), events[0]["reset"]["state"], "reset state")
    for t, d in enumerate(actions):
        obs, rewards, terms, truncs, infos = env.step(d)
        k += 1
        want = events[k]["step"]
        assert_same(cat(obs), want["obs"], f"obs at step {t}")
        assert_same(env.state(), want["state"], f"state at step {t}")
        assert_same([rewards[a] for a in env.possible_agents], want["rewards"], f"rewards at step {t}")
        assert set(terms.values()) == {want["terminated"]} and set(truncs.values()) == {want["truncated"]}
        if not env.agents:
            obs, _ = env.reset()
            k += 1
            assert_same(cat(obs), events[k]["reset"]["obs"], f"reset obs after step {t}")
    assert k == len(events) - 1


@pytest.mark.parametrize(
    ("name", "sets", "steps"), [("cartpole", {}, 80), ("bimanual-catch-sa", {"max_episode_steps": 8}, 20)]
)
def test_vector_env_next_step_autoreset_matches_rust(name: str, sets: dict, steps: int):
    """Env i of `make_vec(seed=s)` is the Rust env seeded `derive_seed(s, "env", i)`; the step after
    an episode's end is its reset (action ignored, reward 0, no flags)."""
    n, seed = 3, 21
    envs = zoo.make_vec(name, n, **sets)
    envs.action_space.seed(9)
    obs0, _ = envs.reset(seed=seed)
    log = [([obs0[i].copy()], [], []) for i in range(n)]  # per env: observations, rewards, flags
    actions = []
    pending = np.zeros(n, dtype=bool)
    kept = [[] for _ in range(n)]  # per env: the actions a Rust env steps with
    for _ in range(steps):
        a = envs.action_space.sample()
        actions.append(a)
        obs, rew, term, trunc, infos = envs.step(a)
        for i in range(n):
            if pending[i]:
                # NEXT_STEP: this step was env i's reset.
                assert (rew[i], term[i], trunc[i]) == (0.0, False, False)
                log[i][0].append(("reset", obs[i].copy()))
            else:
                kept[i].append(a[i])
                log[i][0].append(obs[i].copy())
                log[i][1].append(rew[i])
                log[i][2].append((bool(term[i]), bool(trunc[i])))
        pending = term | trunc
        assert all(infos["_" + k].all() and infos[k].shape == (n,) for k in infos if not k.startswith("_"))
    ended = 0
    for i in range(n):
        events = rust_trajectory(name, _zoo.derive_seed(seed, "env", i), kept[i], sets)
        want_obs, want_rew, want_flags = [], [], []
        for e in events:
            if "reset" in e:
                want_obs.append(("reset", f32(e["reset"]["obs"])) if want_obs else f32(e["reset"]["obs"]))
            else:
                want_obs.append(f32(e["step"]["obs"]))
                want_rew.append(e["step"]["rewards"][0])
                want_flags.append((e["step"]["terminated"], e["step"]["truncated"]))
        got_obs = log[i][0]
        # The Rust log holds a final reset if the last step ended an episode; Python's comes next step.
        want_obs = want_obs[: len(got_obs)]
        assert len(got_obs) == len(want_obs)
        for t, (g, w) in enumerate(zip(got_obs, want_obs)):
            assert isinstance(g, tuple) == isinstance(w, tuple), f"env {i}: event {t} kind"
            assert_same(
                g[1] if isinstance(g, tuple) else g, w[1] if isinstance(w, tuple) else w, f"env {i} event {t}"
            )
        assert_same(log[i][1], want_rew, f"env {i} rewards")
        assert log[i][2] == want_flags, f"env {i} flags"
        ended += sum(1 for f in want_flags if any(f))
    assert ended >= 1, "some episode ended inside the test"
