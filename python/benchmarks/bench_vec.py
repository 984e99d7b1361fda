"""Steps/s of `zoo.make_vec(ENV, N)` from Python against `zoo bench` (zoo's own VecEnv) in one sitting.

    python python/benchmarks/bench_vec.py [--env bimanual-catch-sa] [--num-envs 64] [--steps 300] [--rounds 2]

Both step `N` envs `steps` times with uniform random actions (the CLI draws them in Rust, this
script with NumPy, inside the timed loop) and auto-reset; rounds alternate CLI and Python so load
from other processes falls on both. Needs `target/release/zoo` (`cargo build --release --workspace`).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import time
from pathlib import Path

import numpy as np

import zoo

ROOT = Path(__file__).resolve().parents[2]


def cli_rate(env: str, n: int, steps: int) -> float:
    out = subprocess.run(
        [
            str(ROOT / "target/release/zoo"),
            "bench",
            "--env",
            env,
            "--num-envs",
            str(n),
            "--steps",
            str(steps),
        ],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return float(re.search(r"([0-9.]+) env steps/s wall", out).group(1))


def python_rate(env: str, n: int, steps: int) -> float:
    envs = zoo.make_vec(env, n, copy=False)
    envs.reset(seed=1)
    rng = np.random.default_rng(1)
    space = envs.action_space
    t0 = time.perf_counter()
    for _ in range(steps):
        envs.step(rng.uniform(space.low, space.high).astype(np.float32))
    return n * steps / (time.perf_counter() - t0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env", default="bimanual-catch-sa")
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--rounds", type=int, default=2)
    a = p.parse_args()
    cli, py = [], []
    for r in range(a.rounds):
        cli.append(cli_rate(a.env, a.num_envs, a.steps))
        py.append(python_rate(a.env, a.num_envs, a.steps))
        print(f"round {r}: zoo bench {cli[-1]:.0f} env steps/s, zoo.make_vec {py[-1]:.0f} env steps/s")
    c, q = float(np.mean(cli)), float(np.mean(py))
    print(f"{a.env} x {a.num_envs}: zoo bench {c:.0f}, Python make_vec {q:.0f} env steps/s: {q / c:.2f}x")


if __name__ == "__main__":
    main()
