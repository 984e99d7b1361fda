#!/usr/bin/env python3
"""Summarise zoo runs' training curves by windows of env steps.

usage: windows.py WINDOW_STEPS RUN_DIR...

For each run and each window of WINDOW_STEPS env steps, prints the episode-weighted mean of the
training return (sum of the reward per episode), the success rate, the episode length and the
catcher's reward terms (hand distance, action penalty, fingertip contact: sums per episode) and
the fractions of fingertips touching anything and touching the object (each iteration's mean over
its steps, weighted like the rest by the iteration's finished episodes), read from the run's
metrics.csv, or the metrics.csv.gz of a run committed under docs/results/ (iterations without
finished episodes are skipped)."""
import csv
import gzip
import math
import os
import sys


def windows(run, width):
    path = f"{run}/metrics.csv"
    f = open(path) if os.path.exists(path) else gzip.open(path + ".gz", "rt")
    rows = list(csv.DictReader(f))
    out = {}
    for r in rows:
        n = float(r.get("episodes") or 0)
        if n <= 0:
            continue
        w = int(float(r["env_steps"]) // width)
        acc = out.setdefault(w, {"n": 0.0})
        acc["n"] += n
        for k in ["return_mean", "env/success", "episode_length", "env/r_catch",
                  "env/reward/hand_dist", "env/reward/catcher_action",
                  "env/reward/finger_contact", "env/contact/tips_any",
                  "env/contact/tips_object"]:
            v = r.get(k)
            if v not in (None, "") and not math.isnan(float(v)):
                acc[k] = acc.get(k, 0.0) + n * float(v)
    return out


def main():
    width = float(sys.argv[1])
    for run in sys.argv[2:]:
        print(f"== {run}")
        print(f"{'steps (M)':>10} {'episodes':>8} {'return':>8} {'r_catch':>8} {'success':>8} "
              f"{'length':>7} {'hand':>7} {'action':>7} {'finger':>7} {'tips_any':>8} {'tips_obj':>8}")
        for w, acc in sorted(windows(run, width).items()):
            n = acc["n"]
            g = lambda k: acc.get(k, float("nan")) / n
            print(f"{(w + 1) * width / 1e6:>10.2f} {n:>8.0f} {g('return_mean'):>8.2f} "
                  f"{g('env/r_catch'):>8.2f} {g('env/success'):>8.3f} {g('episode_length'):>7.1f} "
                  f"{g('env/reward/hand_dist'):>7.2f} {g('env/reward/catcher_action'):>7.2f} "
                  f"{g('env/reward/finger_contact'):>7.2f} {g('env/contact/tips_any'):>8.3f} "
                  f"{g('env/contact/tips_object'):>8.3f}")


if __name__ == "__main__":
    main()
