"""zoo's environments from Python.

``zoo.make(name, **overrides)`` builds a registered zoo env with the same names and ``[env]`` config
keys as the CLI (``zoo.make("bimanual-catch-sa", noise_scale=1.2)`` is ``--set env.noise_scale=1.2``):
a one-agent env is a :class:`gymnasium.Env`, a multi-agent env a :class:`pettingzoo.ParallelEnv`.
``zoo.make_vec(name, num_envs, **overrides)`` is a :class:`gymnasium.vector.VectorEnv` on zoo's
Rust ``VecEnv`` (next-step autoreset). ``zoo.env_names()`` lists the registered envs.
A bad name, key or value raises ``ValueError`` with the CLI's message.
"""

from __future__ import annotations

from typing import Any

from . import _zoo
from ._gym import ZooEnv
from ._pettingzoo import ZooParallelEnv
from ._vector import ZooVectorEnv

__all__ = ["ZooEnv", "ZooParallelEnv", "ZooVectorEnv", "env_names", "make", "make_vec"]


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
