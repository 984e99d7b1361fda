"""Steps/s of `zoo.make_vec(ENV, N)` from Python against `zoo bench` (zoo's own VecEnv) in one sitting.

    python python/benchmarks/bench_vec.py [--env bimanual-catch-sa] [--num-envs 64] [--steps 300] [--rounds 2]

Both step `N` envs `steps` times with uniform random actions (the CLI draws them in Rust, this
script with NumPy, inside the timed loop) and auto-reset; rounds alternate CLI and Python so load
from other processes falls on both. Env steps per CPU second (all threads of the process) are the
measure robust to other load on the machine. Needs `target/release/zoo` (`cargo build --release --workspace`).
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


def cli_rate(env: str, n: int, steps: int) -> tuple[float, float]:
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
    wall = float(re.search(r"([0-9.]+) env steps/s wall", out).group(1))
    cpu = float(re.search(r"([0-9.]+) env steps per CPU second", out).group(1))
    return wall, cpu


def python_rate(env: str, n: int, steps: int) -> tuple[float, float]:
    envs = zoo.make_vec(env, n, copy=False)
    envs.reset(seed=1)
    rng = np.random.default_rng(1)
    space = envs.action_space
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        envs.step(rng.uniform(space.low, space.high).astype(np.float32))
    return n * steps / (time.perf_counter() - t0), n * steps / (time.process_time() - c0)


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
        print(
            f"round {r}: zoo bench {cli[-1][0]:.0f} env steps/s ({cli[-1][1]:.0f} per CPU s), "
            f"zoo.make_vec {py[-1][0]:.0f} env steps/s ({py[-1][1]:.0f} per CPU s)"
        )
    (cw, cc), (pw, pc) = np.mean(cli, axis=0), np.mean(py, axis=0)
    print(
        f"{a.env} x {a.num_envs}: wall {pw:.0f} vs {cw:.0f} env steps/s ({pw / cw:.2f}x), "
        f"per CPU second {pc:.0f} vs {cc:.0f} ({pc / cc:.2f}x) (Python make_vec vs zoo bench)"
    )


if __name__ == "__main__":
    main()
