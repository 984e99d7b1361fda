"""Prints the reference observations and rewards embedded in envs/src/mpe/spread.rs's tests.

Runs Farama's mpe2 (simple_spread_v4, identical to v3 with the default terminate_on_success=False)
from a fixed world state and prints Rust array literals. Not part of the build or of CI:

    python3 -m venv /tmp/mpe-venv && /tmp/mpe-venv/bin/pip install mpe2
    /tmp/mpe-venv/bin/python scripts/mpe_spread_reference.py
"""

import numpy as np
from mpe2 import simple_spread_v4

POS = [(0.1, 0.2), (0.3, 0.1), (-0.5, 0.6)]
VEL = [(0.2, -0.1), (0.0, 0.3), (-0.4, 0.05)]
LANDMARKS = [(0.5, 0.5), (-0.7, -0.2), (0.0, -0.9)]


def f32(x):
    return np.format_float_positional(np.float32(x), unique=True, trim="0")


def run(name, continuous, actions_per_step):
    env = simple_spread_v4.parallel_env(
        N=3, local_ratio=0.5, max_cycles=25, continuous_actions=continuous
    )
    env.reset(seed=0)
    world = env.unwrapped.world
    for agent, p, v in zip(world.agents, POS, VEL):
        agent.state.p_pos = np.array(p, dtype=np.float64)
        agent.state.p_vel = np.array(v, dtype=np.float64)
    for landmark, p in zip(world.landmarks, LANDMARKS):
        landmark.state.p_pos = np.array(p, dtype=np.float64)
    obs_rows, rew_rows = [], []
    for actions in actions_per_step:
        step = {
            f"agent_{i}": np.array(a, dtype=np.float32) if continuous else a
            for i, a in enumerate(actions)
        }
        obs, rew, *_ = env.step(step)
        obs_rows.append(np.concatenate([obs[f"agent_{i}"] for i in range(3)]))
        rew_rows.append([rew[f"agent_{i}"] for i in range(3)])
    n = len(actions_per_step)
    print(f"const {name}_OBS: [[f32; 54]; {n}] = [")
    for row in obs_rows:
        print("    [" + ", ".join(f32(x) for x in row) + "],")
    print("];")
    print(f"const {name}_REW: [[f64; 3]; {n}] = [")
    for row in rew_rows:
        print("    [" + ", ".join(repr(float(x)) for x in row) + "],")
    print("];")


run("DISCRETE", False, [[2, 3, 0], [1, 4, 2], [0, 0, 3]])
run(
    "CONTINUOUS",
    True,
    [
        [[0.0, 0.2, 0.9, 0.1, 0.4], [0.5, 1.0, 0.0, 0.3, 0.3], [0.0, 0.0, 0.0, 0.7, 0.2]],
        [[1.0, 0.0, 0.0, 0.0, 1.0], [0.0, 0.6, 0.1, 0.9, 0.0], [0.3, 0.3, 0.3, 0.3, 0.3]],
    ],
)
