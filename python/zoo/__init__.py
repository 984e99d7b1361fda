"""zoo's environments from Python.

``zoo.make(name, **overrides)`` builds a registered zoo env with the same names and ``[env]`` config
keys as the CLI (``zoo.make("bimanual-catch-sa", noise_scale=1.2)`` is ``--set env.noise_scale=1.2``):
a one-agent env is a :class:`gymnasium.Env`, a multi-agent env a :class:`pettingzoo.ParallelEnv`.
``zoo.make_vec(name, num_envs, **overrides)`` is a :class:`gymnasium.vector.VectorEnv` on zoo's
Rust ``VecEnv`` (next-step autoreset). ``zoo.env_names()`` lists the registered envs.
A bad name, key or value raises ``ValueError`` with the CLI's message.

Importing ``zoo`` registers its one-agent envs with Gymnasium under the ``zoo`` namespace, with
ids in Gymnasium's ``Name-vN`` form (``zoo.gym_id``): ``gymnasium.make("zoo/CartPole-v1")``,
``gymnasium.make("zoo/BimanualCatch-v0", noise_scale=1.2)`` (the single-agent catch; keyword
arguments are ``[env]`` keys). PettingZoo-style entry points serve every env:
``zoo.parallel_env(name, **overrides)`` (a ``ParallelEnv``) and ``zoo.env(name, **overrides)`` (its
AEC form, PettingZoo's ``parallel_to_aec``).
"""

from __future__ import annotations

from typing import Any

import gymnasium

from . import _zoo
from ._gym import ZooEnv, gym_id
from ._pettingzoo import ZooParallelEnv
from ._vector import ZooVectorEnv

__all__ = [
    "ZooEnv",
    "ZooParallelEnv",
    "ZooVectorEnv",
    "env",
    "env_names",
    "gym_id",
    "gym_ids",
    "make",
    "make_vec",
    "parallel_env",
]


def env_names() -> list[str]:
    """The registered env names, sorted (as ``zoo list``)."""
    return [name for name, _ in _zoo.env_names()]


def make(name: str, render_mode: str | None = None, **overrides: Any) -> ZooEnv | ZooParallelEnv:
    """Env ``name`` with ``overrides`` (``[env]`` keys) over its defaults.

    One agent: a Gymnasium ``Env``; several: a PettingZoo ``ParallelEnv``. ``render_mode`` may be
    ``"rgb_array"`` for envs that zoo can draw (the bimanual-catch envs).
    """
    raw = _zoo.Env(name, overrides)
    if len(raw.spec()["agents"]) == 1:
        return ZooEnv(raw, render_mode=render_mode, overrides=overrides)
    return ZooParallelEnv(raw, render_mode=render_mode)


def make_vec(name: str, num_envs: int, copy: bool = True, **overrides: Any) -> ZooVectorEnv:
    """``num_envs`` copies of one-agent env ``name`` as a Gymnasium ``VectorEnv`` on zoo's ``VecEnv``.

    ``copy=False`` returns the same observation/reward/flag arrays every step (overwritten by the
    next step) instead of fresh ones, as Gymnasium's ``copy`` argument of its vector envs.
    """
    return ZooVectorEnv(_zoo.VecEnv(name, num_envs, overrides), copy=copy)


def parallel_env(name: str, render_mode: str | None = None, **overrides: Any) -> ZooParallelEnv:
    """Env ``name`` (any agent count) as a PettingZoo ``ParallelEnv``, as ``simple_spread_v3.parallel_env()``."""
    return ZooParallelEnv(_zoo.Env(name, overrides), render_mode=render_mode)


def env(name: str, render_mode: str | None = None, **overrides: Any):
    """Env ``name`` as a PettingZoo ``AECEnv`` (agents act in turn), as ``simple_spread_v3.env()``:
    :func:`parallel_env` through PettingZoo's ``parallel_to_aec``."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(name, render_mode=render_mode, **overrides))


def gym_ids() -> dict[str, str]:
    """The Gymnasium id (``zoo/Name-vN``) of each one-agent zoo env, by zoo name."""
    return dict(_GYM_IDS)


def _one_agent(name: str) -> bool:
    return len(_zoo.Env(name, {}).spec()["agents"]) == 1


# Registered once, on import (the convention of Gymnasium's third-party env packages): the
# one-agent envs, which are Gymnasium envs; the multi-agent ones are PettingZoo's.
_GYM_IDS = {name: f"zoo/{gym_id(name)}" for name in env_names() if _one_agent(name)}
for _name, _id in _GYM_IDS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(
            id=_id,
            entry_point="zoo._gym:make_gym",
            kwargs={"name": _name},
            disable_env_checker=True,
        )
