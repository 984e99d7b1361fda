"""A one-agent zoo env as a :class:`gymnasium.Env`."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium.envs.registration import EnvSpec

from ._spaces import flat_dim, to_flat, to_space, to_value


def check_seed(seed: int | None) -> int | None:
    """A seed for zoo (an unsigned 64-bit integer), or ``ValueError``."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) < 2**64:
        raise ValueError(f"seed must be an integer in [0, 2**64), got {seed!r}")
    return int(seed)


# One frame per env step of the envs zoo draws: the bimanual catch's 60 Hz control rate.
RENDER_FPS = 60

_CAN_RENDER: dict[str, bool] = {}


def render_modes(raw: Any, name: str) -> list[str]:
    """``["rgb_array"]`` if zoo can draw env ``name`` (the bimanual-catch envs), else ``[]``."""
    if name not in _CAN_RENDER:
        _CAN_RENDER[name] = raw.render() is not None
    return ["rgb_array"] if _CAN_RENDER[name] else []


def check_render_mode(modes: list[str], render_mode: str | None, name: str) -> None:
    """Refuses a render mode the env cannot serve."""
    if render_mode is not None and render_mode not in modes:
        raise ValueError(
            f"`{name}` cannot render in mode {render_mode!r}; its render modes: {modes or 'none'}"
        )


def rgb_frame(raw: Any) -> np.ndarray:
    """The env's picture as an ``(height, width, 3)`` uint8 array."""
    h, w, data = raw.render()
    return np.frombuffer(data, dtype=np.uint8).reshape(h, w, 3).copy()


class RawRender:
    """What zoo's Gymnasium and PettingZoo envs share over the Rust env ``self._raw``: ``render()``
    returns its picture in mode ``"rgb_array"`` (else ``None``); ``close()`` drops it, then closes
    the base env."""

    _raw: Any
    render_mode: str | None

    def render(self):
        if self.render_mode == "rgb_array":
            return rgb_frame(self._raw)
        return None

    def close(self):
        self._raw = None
        super().close()


class ZooEnv(RawRender, gymnasium.Env):
    """A one-agent zoo env (``zoo.make``) as a Gymnasium env.

    - Spaces are zoo's: float32 ``Box`` observations, ``Box`` or ``Discrete`` actions.
    - ``reset(seed=s)`` reseeds zoo's env generator with ``s``; ``reset()`` continues it.
      ``options`` are accepted and ignored (zoo's envs take none).
    - ``step`` returns zoo's ``terminated`` and ``truncated`` apart (zoo truncates at
      ``max_episode_steps``), and ``info`` maps each of zoo's info scalars to its value.
    - ``render()`` with ``render_mode="rgb_array"`` draws the scene through zoo's software renderer.
    """

    def __init__(self, raw: Any, render_mode: str | None = None, overrides: dict[str, Any] | None = None):
        spec = raw.spec()
        if len(spec["agents"]) != 1:
            raise ValueError(f"`{spec['name']}` has {len(spec['agents'])} agents: use ZooParallelEnv")
        self._raw = raw
        self.name = spec["name"]
        agent = spec["agents"][0]
        self.observation_space = to_space(agent["observation"])
        self.action_space = to_space(agent["action"])
        self.max_episode_steps = spec["max_episode_steps"]
        modes = render_modes(raw, self.name)
        self.metadata = {"render_modes": modes, "render_fps": RENDER_FPS}
        check_render_mode(modes, render_mode, self.name)
        self.render_mode = render_mode
        # Its registered id (importing `zoo` registers it); `gymnasium.make(env.spec)` and
        # `env.spec.make(render_mode=...)` rebuild this env with its overrides.
        self.spec = EnvSpec(
            id=f"zoo/{gym_id(self.name)}",
            entry_point=make_gym,
            kwargs={"name": self.name, **(overrides or {})},
            disable_env_checker=True,
        )
        self._info_names = list(spec["info"])
        self._obs_dim = flat_dim(self.observation_space)
        self._act = np.zeros(flat_dim(self.action_space), dtype=np.float32)
        self._state = np.zeros(int(np.prod(to_space(spec["state"]).shape)), dtype=np.float32)
        self._reward = np.zeros(1, dtype=np.float32)
        self._info = np.zeros(len(self._info_names), dtype=np.float32)
        self._needs_reset = True

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        seed = check_seed(seed)
        super().reset(seed=seed)
        obs = np.empty(self._obs_dim, dtype=np.float32)
        self._raw.reset(seed, obs, self._state, self._info)
        self._needs_reset = False
        return to_value(self.observation_space, obs), {}

    def step(self, action: Any):
        if self._needs_reset:
            raise RuntimeError(f"`{self.name}`: call reset() before step() (and after an episode ends)")
        to_flat(self.action_space, action, self._act, "action")
        obs = np.empty(self._obs_dim, dtype=np.float32)
        terminated, truncated = self._raw.step(self._act, obs, self._state, self._reward, self._info)
        self._needs_reset = terminated or truncated
        info = {name: float(v) for name, v in zip(self._info_names, self._info)}
        return to_value(self.observation_space, obs), float(self._reward[0]), terminated, truncated, info


# zoo envs that follow a Gymnasium env and keep its id and version.
_GYMNASIUM_IDS = {"cartpole": "CartPole-v1", "pendulum": "Pendulum-v1"}


def gym_id(name: str) -> str:
    """The Gymnasium id (without the ``zoo/`` namespace) of zoo env ``name``: Gymnasium's own id
    for the envs that follow one (``cartpole``: ``CartPole-v1``, ``pendulum``: ``Pendulum-v1``),
    else the name in CamelCase at version 0, a trailing ``-sa`` (zoo's single-agent variant,
    which is what Gymnasium's envs all are) dropped: ``bimanual-catch-sa``: ``BimanualCatch-v0``,
    ``point-goal``: ``PointGoal-v0``."""
    if name in _GYMNASIUM_IDS:
        return _GYMNASIUM_IDS[name]
    base = name[: -len("-sa")] if name.endswith("-sa") else name
    return "".join(part[:1].upper() + part[1:] for part in base.replace("_", "-").split("-")) + "-v0"


def make_gym(name: str, render_mode: str | None = None, **overrides: Any) -> ZooEnv:
    """The Gymnasium entry point of a zoo env (``ZooEnv.spec``)."""
    from . import _zoo

    return ZooEnv(_zoo.Env(name, overrides), render_mode=render_mode, overrides=overrides)
