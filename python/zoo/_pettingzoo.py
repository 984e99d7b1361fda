"""A multi-agent zoo env as a :class:`pettingzoo.ParallelEnv`."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ._gym import RENDER_FPS, RawRender, check_render_mode, check_seed, render_modes
from ._spaces import flat_dim, to_flat, to_space, to_value


class ZooParallelEnv(RawRender, ParallelEnv):
    """A multi-agent zoo env (``zoo.make``) as a PettingZoo parallel env.

    zoo's roster is fixed and its agents act every step and finish together: ``agents`` is
    ``possible_agents`` from ``reset()`` until the step that ends the episode, then empty.
    ``rewards`` are zoo's per-agent rewards; ``terminations``/``truncations`` are the episode's flags
    for every agent; each agent's ``infos`` entry holds zoo's info scalars by name. ``state()`` is
    zoo's global state (the centralised critic's input), ``state_space`` its space.
    ``reset(seed=s)`` reseeds zoo's env generator, ``reset()`` continues it; ``options`` are ignored.
    """

    def __init__(self, raw: Any, render_mode: str | None = None):
        spec = raw.spec()
        self._raw = raw
        self.name = spec["name"]
        modes = render_modes(raw, self.name)
        self.metadata = {
            "name": self.name,
            "render_modes": modes,
            "render_fps": RENDER_FPS,
            "is_parallelizable": True,
        }
        check_render_mode(modes, render_mode, self.name)
        self.render_mode = render_mode
        self.possible_agents = [a["name"] for a in spec["agents"]]
        self.agents: list[str] = []
        self.observation_spaces = {a["name"]: to_space(a["observation"]) for a in spec["agents"]}
        self.action_spaces = {a["name"]: to_space(a["action"]) for a in spec["agents"]}
        self.state_space = to_space(spec["state"])
        self.max_episode_steps = spec["max_episode_steps"]
        self._info_names = list(spec["info"])
        obs_dims = [flat_dim(self.observation_spaces[a]) for a in self.possible_agents]
        act_dims = [flat_dim(self.action_spaces[a]) for a in self.possible_agents]
        self._obs_off = np.concatenate([[0], np.cumsum(obs_dims)]).astype(int)
        self._act_off = np.concatenate([[0], np.cumsum(act_dims)]).astype(int)
        self._act = np.zeros(self._act_off[-1], dtype=np.float32)
        self._state = np.zeros(flat_dim(self.state_space), dtype=np.float32)
        self._rewards = np.zeros(len(self.possible_agents), dtype=np.float32)
        self._info = np.zeros(len(self._info_names), dtype=np.float32)

    def observation_space(self, agent: str) -> spaces.Space:
        # The same object every call (PettingZoo's API test checks identity).
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[agent]

    def _split_obs(self, obs: np.ndarray) -> dict[str, Any]:
        return {
            a: to_value(self.observation_spaces[a], obs[self._obs_off[i] : self._obs_off[i + 1]])
            for i, a in enumerate(self.possible_agents)
        }

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        seed = check_seed(seed)
        obs = np.empty(self._obs_off[-1], dtype=np.float32)
        self._raw.reset(seed, obs, self._state, self._info)
        self.agents = self.possible_agents[:]
        return self._split_obs(obs), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError(f"`{self.name}`: call reset() before step() (and after an episode ends)")
        missing = [a for a in self.agents if a not in actions]
        unknown = [a for a in actions if a not in self.possible_agents]
        if missing or unknown:
            raise ValueError(
                f"`{self.name}`: actions must name every agent {self.agents}; "
                f"missing {missing}, unknown {unknown}"
            )
        for i, a in enumerate(self.possible_agents):
            out = self._act[self._act_off[i] : self._act_off[i + 1]]
            to_flat(self.action_spaces[a], actions[a], out, f"action of `{a}`")
        obs = np.empty(self._obs_off[-1], dtype=np.float32)
        terminated, truncated = self._raw.step(self._act, obs, self._state, self._rewards, self._info)
        agents = self.agents
        info = {name: float(v) for name, v in zip(self._info_names, self._info)}
        rewards = {a: float(self._rewards[i]) for i, a in enumerate(self.possible_agents)}
        terminations = dict.fromkeys(agents, terminated)
        truncations = dict.fromkeys(agents, truncated)
        infos = {a: dict(info) for a in agents}
        if terminated or truncated:
            self.agents = []
        return self._split_obs(obs), rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        return self._state.copy()
