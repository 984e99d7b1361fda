"""Stable-Baselines3 PPO on zoo's `cartpole` through the `zoo` package.

    python python/benchmarks/train_sb3_cartpole.py [--steps 100000] [--seed 0]

Needs `pip install stable-baselines3` (it pulls torch) besides the package. Hyperparameters are
rl-baselines3-zoo's tuned PPO for CartPole-v1 (hyperparams/ppo.yml: 8 envs, n_steps 32, batch 256,
gae_lambda 0.8, gamma 0.98, 20 epochs, ent_coef 0, lr and clip linearly decayed from 1e-3 and 0.2,
1e5 steps), whose published result is a return of 500 (the maximum); Gymnasium registers CartPole-v1
with reward_threshold 475. Prints the mean and std return of 20 deterministic evaluation episodes.
"""

from __future__ import annotations

import argparse
import time

from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

import zoo


def linear(start: float):
    return lambda progress_remaining: progress_remaining * start


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    venv = make_vec_env(lambda: zoo.make("cartpole"), n_envs=8, seed=a.seed)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=32,
        batch_size=256,
        gae_lambda=0.8,
        gamma=0.98,
        n_epochs=20,
        ent_coef=0.0,
        learning_rate=linear(1e-3),
        clip_range=linear(0.2),
        seed=a.seed,
        device="cpu",
        verbose=0,
    )
    t0 = time.perf_counter()
    model.learn(total_timesteps=a.steps)
    took = time.perf_counter() - t0
    mean, std = evaluate_policy(model, zoo.make("cartpole"), n_eval_episodes=20, deterministic=True)
    print(
        f"SB3 PPO on zoo cartpole, seed {a.seed}, {a.steps} steps in {took:.0f} s: return {mean:.1f} +/- {std:.1f} (20 episodes)"
    )


if __name__ == "__main__":
    main()
