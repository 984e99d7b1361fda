"""zoo's Rust ``VecEnv`` as a :class:`gymnasium.vector.VectorEnv` with next-step autoreset."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ._gym import check_seed
from ._spaces import flat_dim, to_space


class ZooVectorEnv(VectorEnv):
    """``num_envs`` copies of a one-agent zoo env stepped together in Rust (``zoo.make_vec``).

    Every ``step`` runs zoo's ``VecEnv`` on rayon's threads with the GIL released. Actions go in as
    one float32 ``(num_envs, act_dim)`` array (discrete actions as indices; converted only if given
    in another dtype); observations, rewards and flags come back in NumPy arrays that Rust fills
    (one copy out of zoo's buffers). With ``copy=False`` the same arrays are refilled every step.

    Autoreset is Gymnasium 1.x's ``NEXT_STEP`` (``metadata["autoreset_mode"]``), done by zoo's
    ``VecEnv`` itself in its ``Autoreset::NextStep`` mode: the step that ends an episode returns its
    final observation with ``terminated`` or ``truncated`` set; that env's next step ignores its
    action, resets it (continuing its generator) and returns the first observation, reward 0 and
    both flags false. (zoo's trainer uses the same-step mode of the same ``VecEnv``: same episodes.)

    ``reset(seed=s)`` seeds env ``i`` with ``zoo._zoo.derive_seed(s, "env", i)`` (as zoo's trainer);
    ``reset()`` draws ``s`` from the vector env's ``np_random``. A list of seeds is refused.
    ``infos`` holds each of zoo's info scalars as a ``(num_envs,)`` float32 array with its ``_name``
    mask (all true), Gymnasium's vector info layout.
    """

    def __init__(self, raw: Any, copy: bool = True):
        spec = raw.spec()
        self._raw = raw
        self.name = spec["name"]
        self.num_envs = int(raw.num_envs())
        agent = spec["agents"][0]
        self.single_observation_space = to_space(agent["observation"])
        self.single_action_space = to_space(agent["action"])
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}
        self.render_mode = None
        self.copy = copy
        self._info_names = list(spec["info"])
        n = self.num_envs
        self._act_dim = flat_dim(self.single_action_space)
        self._n_actions = getattr(self.single_action_space, "n", None)
        self._obs = np.zeros((n, flat_dim(self.single_observation_space)), dtype=np.float32)
        self._rewards = np.zeros(n, dtype=np.float32)
        self._terminated = np.zeros(n, dtype=np.bool_)
        self._truncated = np.zeros(n, dtype=np.bool_)
        self._info = np.zeros((n, len(self._info_names)), dtype=np.float32)
        self._mask = np.ones(n, dtype=np.bool_)
        self._needs_reset = True

    def _infos(self) -> dict[str, Any]:
        infos: dict[str, Any] = {}
        for k, name in enumerate(self._info_names):
            infos[name] = self._info[:, k].copy()
            infos["_" + name] = self._mask.copy()
        return infos

    def _out(self, a: np.ndarray) -> np.ndarray:
        return a.copy() if self.copy else a

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        if isinstance(seed, (list, tuple)):
            raise ValueError(
                "zoo's VecEnv seeds env i with derive_seed(seed, 'env', i) from one root seed: "
                "pass an int (or None), not a list of seeds"
            )
        seed = check_seed(seed)
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**63))
        self._raw.reset(seed, self._obs, self._info)
        self._needs_reset = False
        return self._out(self._obs), {}

    def step(self, actions: Any):
        if self._needs_reset:
            raise RuntimeError(f"`{self.name}`: call reset() before step()")
        acts = np.ascontiguousarray(actions, dtype=np.float32)
        if acts.size != self.num_envs * self._act_dim:
            raise ValueError(
                f"actions: expected shape {self.action_space.shape} ({self.num_envs} envs), got {np.shape(actions)}"
            )
        if self._n_actions is not None:
            bad = (acts < 0) | (acts >= self._n_actions) | (acts != np.round(acts))
            if bad.any():
                raise ValueError(
                    f"actions: env {int(np.argmax(bad.reshape(-1)))} has action {acts.reshape(-1)[bad.reshape(-1)][0]}, "
                    f"outside [0, {self._n_actions})"
                )
        self._raw.step(
            acts.reshape(-1), self._obs, self._rewards, self._terminated.view(np.uint8), self._truncated.view(np.uint8), self._info
        )
        return (
            self._out(self._obs),
            self._out(self._rewards),
            self._out(self._terminated),
            self._out(self._truncated),
            self._infos(),
        )

    def close_extras(self, **kwargs: Any):
        self._raw = None
