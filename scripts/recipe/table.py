#!/usr/bin/env python3
"""The recipe table: one row per zoo run directory, from its config.toml, metrics.csv and the
eval.json that `zoo eval --run DIR --episodes 500 --noise-scales 1.0` wrote.

usage: table.py RUN_DIR...   (markdown on stdout)

Columns: the knobs a CPU recipe varies (read from the run's own config, so the row says what ran),
any task-side deviation of a diagnostic run (velocities in the observation, a subset of the objects,
catcher reward weights other than MISSION's),
env steps and training wall time, the training success rate over the run's last 10 % of env steps,
and the evaluation at ns 1.0: mean ± std of the per-episode sum of r_catch and the success rate."""
import csv
import json
import math
import os
import sys
import tomllib

KNOBS = [("algo", "train.algo"), ("envs", "train.num_envs"), ("threads", "train.threads"),
         ("network", "{a}.network"), ("hidden", "{a}.hidden"),
         ("slot encoder", "{a}.slot_encoder"), ("init", "{a}.init"), ("log_std", "{a}.log_std_init"),
         ("lr", "{a}.lr"), ("schedule", "{a}.lr_schedule"), ("kl", "{a}.kl_threshold"), ("horizon", "{a}.horizon"),
         ("minibatch", "{a}.minibatch_size"), ("epochs", "{a}.epochs"), ("bounds", "{a}.bounds_loss_coef"), ("gamma", "{a}.gamma"),
         ("alpha", "env.alpha")]


def get(cfg, dotted):
    v = cfg
    for p in dotted.split("."):
        if not isinstance(v, dict) or p not in v:
            return ""
        v = v[p]
    return v


def row(run):
    cfg = tomllib.load(open(os.path.join(run, "config.toml"), "rb"))
    algo = cfg["train"]["algo"]
    cells = [os.path.basename(run.rstrip("/"))]
    for _, key in KNOBS:
        v = get(cfg, key.format(a=algo))
        if key == "env.alpha" and cfg["train"]["env"] != "bimanual-catch":
            v = ""
        if v == []:
            v = ""
        if key.endswith(".slot_encoder") and v and get(cfg, f"{algo}.slot_pool") == "present":
            v = f"{v} present"
        cells.append(str(v).replace(" ", "").replace("]present", "] present"))
    # Task-side deviations a diagnostic run made (never in a comparison arm): velocities or the
    # thrown object's own block in the observation, or a subset of the 15 objects.
    dev = []
    if get(cfg, "env.obs_velocities") is True:
        dev.append("obs_velocities")
    if get(cfg, "env.obs_active_object") is True:
        dev.append("obs_active_object")
    objs = get(cfg, "env.objects")
    if isinstance(objs, list) and len(objs) < 15:
        dev.append("objects=" + "+".join(objs))
    # Catcher reward weights other than MISSION §10's.
    mission = {"hand_dist": 5.0, "goal": 1.0, "finger_contact": 0.5, "arm_contact": -0.5,
               "catcher_action": -0.001, "object_spin_penalty": 0.0}
    weights = get(cfg, "env.rewards")
    if isinstance(weights, dict):
        for name, w in sorted(weights.items()):
            if name in mission and float(w) != mission[name]:
                dev.append(f"rewards.{name}={w}")
    cells.append(", ".join(dev))
    rows = list(csv.DictReader(open(os.path.join(run, "metrics.csv"))))
    steps = float(rows[-1]["env_steps"]) if rows else 0.0
    wall = float(rows[-1]["wall_s"]) if rows else 0.0
    tail = [r for r in rows if float(r["env_steps"]) > 0.9 * steps and float(r["episodes"] or 0) > 0]
    n = sum(float(r["episodes"]) for r in tail)
    succ = sum(float(r["episodes"]) * float(r["env/success"]) for r in tail) / n if n else math.nan
    cells += [f"{steps / 1e6:.2f}M", f"{wall / 60:.0f}", f"{succ:.3f}"]
    ev = os.path.join(run, "eval.json")
    ns = None
    if os.path.exists(ev):
        for e in json.load(open(ev)).get("noise_scales", []):
            if abs(e["noise_scale"] - 1.0) < 1e-9:
                ns = e
    if ns:
        c = ns["catch_reward"]
        cells += [f"{c['mean']:.2f} ± {c['std']:.2f}", f"{ns['success_rate']:.3f}", str(c["n"])]
    else:
        cells += ["not evaluated", "", ""]
    return cells


def main():
    head = ["run"] + [k for k, _ in KNOBS] + ["task deviation (diagnostic)", "env steps", "train min", "train success (last 10 %)",
                                           "eval r_catch (ns 1.0)", "eval success", "eval episodes"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for run in sys.argv[1:]:
        print("| " + " | ".join(row(run)) + " |")


if __name__ == "__main__":
    main()
