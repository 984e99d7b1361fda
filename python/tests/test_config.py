"""`zoo.make` takes the CLI's env names and `[env]` keys, and refuses bad ones as the CLI does."""

from __future__ import annotations

import re

import pytest

import zoo
from conftest import run_zoo


def cli_error(tmp_path, *sets: str, env: str = "bimanual-catch-sa") -> str:
    """The message `zoo train` exits with (code 2) for `--set` overrides `sets`."""
    args = [
        "train",
        "--algo",
        "ppo",
        "--env",
        env,
        "--steps",
        "64",
        "--quiet",
        "--out",
        str(tmp_path / "run"),
    ]
    for s in sets:
        args += ["--set", s]
    r = run_zoo(*args, cwd=tmp_path)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert not (tmp_path / "run").exists()
    return r.stderr.strip().removeprefix("error: ")


@pytest.mark.parametrize(
    ("overrides", "sets"),
    [
        ({"noise_scalee": 1.2}, ["env.noise_scalee=1.2"]),
        ({"noise_scale": "abc"}, ["env.noise_scale=abc"]),
        ({"objects": ["cube", 3]}, ['env.objects=["cube", 3]']),
        ({"rewards": {"no_such_term": 1.0}}, ["env.rewards.no_such_term=1.0"]),
        ({"max_episode_steps": 1.5}, ["env.max_episode_steps=1.5"]),
    ],
)
def test_bad_override_raises_the_cli_message(tmp_path, overrides, sets):
    with pytest.raises(ValueError) as e:
        zoo.make("bimanual-catch-sa", **overrides)
    assert str(e.value) == cli_error(tmp_path, *sets)


def test_unknown_env_raises_the_cli_message(tmp_path):
    with pytest.raises(ValueError) as e:
        zoo.make("no-such-env")
    assert str(e.value) == cli_error(tmp_path, env="no-such-env")
    with pytest.raises(ValueError, match="unknown env"):
        zoo.make_vec("no-such-env", 2)


def test_env_build_checks_raise_value_error():
    # `bimanual-catch-sa` has no thrower: the plugin's own check, as for `--set env.throw=...`.
    with pytest.raises(ValueError, match="no thrower"):
        zoo.make("bimanual-catch-sa", throw="adversarial")
    with pytest.raises(ValueError, match="cannot be a config value"):
        zoo.make("cartpole", max_episode_steps=object())
    with pytest.raises(ValueError, match="one-agent"):
        zoo.make_vec("mpe-spread", 2)


def test_overrides_take_effect():
    env = zoo.make("bimanual-catch-sa", noise_scale=2, max_episode_steps=3)  # an int for a float key
    env.reset(seed=0)
    flags = [env.step(env.action_space.sample())[3] for _ in range(3)]
    assert flags == [False, False, True]


def test_names_are_the_cli_registry(tmp_path):
    listing = run_zoo("list", cwd=tmp_path).stdout
    envs = listing.split("envs:\n")[1].split("algorithms:")[0]
    cli_names = [m.group(1) for m in re.finditer(r"^  (\S+)", envs, re.M)]
    assert zoo.env_names() == cli_names
    assert {"cartpole", "pendulum", "mpe-spread", "bimanual-catch", "bimanual-catch-sa"} <= set(cli_names)
