#!/usr/bin/env python3
"""Wall time and where it went, for the runs of a `zoo compare` output folder.

Usage: timing.py OUT [OUT ...]   (each OUT a `zoo compare --out` folder)

Prints, per run: the training wall time (`wall_s` of the last metrics.csv row), the env steps, and
the means over the run of `time/env_s`, `time/other_s` (everything but stepping envs, the update
included) and `time/update_s` per iteration, with the share of the iteration spent stepping envs;
and the training success rate (`env/success`) over the last 100 iterations.
"""
import csv
import pathlib
import sys


def summarise(metrics: pathlib.Path) -> dict:
    rows = list(csv.DictReader(metrics.open()))
    mean = lambda k, rs: sum(float(r[k]) for r in rs) / len(rs)  # noqa: E731
    env, other, update = (mean(k, rows) for k in ("time/env_s", "time/other_s", "time/update_s"))
    return {
        "wall_s": float(rows[-1]["wall_s"]),
        "env_steps": int(float(rows[-1]["env_steps"])),
        "env_s": env,
        "other_s": other,
        "update_s": update,
        "env_share": env / (env + other),
        "success_last100": mean("env/success", rows[-100:]),
    }


def main() -> None:
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    print("folder,arm,seed,wall_s,env_steps,env_s_per_iter,other_s_per_iter,update_s_per_iter,"
          "env_share,train_success_last100")
    for out in map(pathlib.Path, sys.argv[1:]):
        for m in sorted(out.glob("runs/*/seed*/metrics.csv")):
            s = summarise(m)
            arm, seed = m.parent.parent.name, m.parent.name.removeprefix("seed")
            print(f"{out.name},{arm},{seed},{s['wall_s']:.0f},{s['env_steps']},{s['env_s']:.3f},"
                  f"{s['other_s']:.3f},{s['update_s']:.3f},{s['env_share']:.3f},"
                  f"{s['success_last100']:.4f}")


if __name__ == "__main__":
    main()
