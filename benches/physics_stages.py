#!/usr/bin/env python3
"""zoo's physics step and MuJoCo's, stage by stage, in µs per env step, in one sitting.

    python3 benches/physics_stages.py                 # random torques, 20,000 env steps each
    python3 benches/physics_stages.py --policy RUN    # zoo also in a trained run's states
    python3 benches/physics_stages.py --set env.physics.ccd=false --set env.physics.soft_ccd=0.1

Both in CPU time (a loaded machine stretches wall time, not CPU time). MuJoCo: its own stage
timers (mjData.timer, benches/mujoco_stages.c, read from the thread's CPU clock) on
../shared/bench/mujoco/bimanual.xml, one core, 44 random controls, an env step = 2 mj_step.
zoo: `zoo bench --env bimanual-catch` on one core under `perf record` (self time per function,
sampled), the functions grouped into stages by name (STAGES below), each stage's share of the
samples times the measured CPU time per env step. perf attributes time to the function that
runs, not to its caller, so a stage is the code of that stage's functions: a fair split, not a
timer around each call. Needs `perf` (Debian's linux-perf; installed when missing, as root) and
creates the same MuJoCo venv as physics_vs_mujoco.sh (target/mujoco-venv).
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# perf's sampling frequency, samples per CPU second of the sampled process.
FREQ = 1999
MJ_DIR = Path(os.environ.get("MUJOCO_BENCH_DIR", ROOT.parent / "shared" / "bench" / "mujoco"))
VENV = ROOT / "target" / "mujoco-venv"

# (stage, pattern over the demangled function name), first match wins.
STAGES = [
    ("CCD", r"ccd|CCDSolver|sweep|time_of_impact|nonlinear|FastCollider"),
    (
        "multibody dynamics",
        r"update_mass_matrix|update_acceleration|TreeLdl|multibody_tree|update_body_jacobians|"
        r"augmented_mass|inverse_column|fill_jacobians|coriolis|update_dynamics|LU|lu::",
    ),
    (
        "kinematics",
        r"forward_kinematics|body_to_parent|update_rigid_bodies|MultibodyJoint::jacobian|"
        r"joint_transform|apply_displacements|project_into_limits|local_to_world",
    ),
    ("integration", r"integrate|update_velocities|writeback|clamp_velocities"),
    ("broad phase", r"broad_phase|BroadPhase|bvh|Bvh|refit|compute_aabb|Aabb|aabb"),
    (
        "narrow phase",
        r"narrow_phase|NarrowPhase|contact_manifold|manifold|parry3d::query|pair_update|"
        r"support_map|Cuboid|ConvexPolyhedron|clip|contact_pair|ContactPair",
    ),
    ("solver", r"solver|Solver|constraint|Constraint|island|Island|solve|impulse|Impulse"),
    ("network (policy)", r"sgemm|openblas|zoo_core::nn|burn"),
    (
        "pipeline bookkeeping (step_inner, mass properties, maps)",
        r"step_inner|user_changes|mass_properties|MassProperties|MassProps|HashMap|hashmap|FilterMap|"
        r"predict_position",
    ),
    ("zoo env (obs, reward, actuation)", r"zoo_envs|zoo_core|zoo::"),
    ("memory, libc", r"memmove|memset|memcpy|malloc|free|_mi_|mi_|libc"),
]


def sh(cmd, **kw):
    return subprocess.run(cmd, check=True, text=True, capture_output=True, **kw)


def ensure_perf():
    if shutil.which("perf"):
        return
    print("installing linux-perf ...", file=sys.stderr)
    subprocess.run(["apt-get", "install", "-y", "-qq", "linux-perf"], check=True)


def ensure_mujoco():
    py = VENV / "bin" / "python"
    if subprocess.run([str(py), "-c", "import mujoco"], capture_output=True).returncode != 0:
        print(f"creating {VENV} with mujoco ...", file=sys.stderr)
        sh([sys.executable, "-m", "venv", str(VENV)])
        sh([str(VENV / "bin" / "pip"), "install", "-q", "mujoco", "numpy"])
    pkg = Path(sh([str(py), "-c", "import mujoco, os; print(os.path.dirname(mujoco.__file__))"]).stdout.strip())
    lib = sorted(pkg.glob("libmujoco.so.*"))[0]
    exe = ROOT / "target" / "mj_stages"
    src = ROOT / "benches" / "mujoco_stages.c"
    if not exe.exists() or exe.stat().st_mtime < src.stat().st_mtime:
        sh(["cc", "-O2", f"-I{pkg / 'include'}", str(src), str(lib), f"-Wl,-rpath,{pkg}", "-lm", "-o", str(exe)])
    return exe


def mujoco_stages(exe, steps):
    out = sh(["taskset", "-c", "0", str(exe), str(MJ_DIR / "bimanual.xml"), str(steps)]).stdout
    t = {}
    for line in out.splitlines():
        name, value, *_ = line.split()
        t[name] = float(value)
    return t


def zoo_stages(steps, extra, env="bimanual-catch"):
    """(the bench's own line, µs per env step by stage): each stage's perf samples at FREQ per
    CPU second, over the env steps (process start-up, a few ms, included)."""
    zoo = ROOT / "target" / "release" / "zoo"
    data = ROOT / "target" / "stages.perf"
    cmd = ["taskset", "-c", "0", str(zoo), "bench", "--env", env, "--steps", str(steps), *extra]
    rec = sh(["perf", "record", "-q", "-e", "cpu-clock", "-F", str(FREQ), "-o", str(data), "--", *cmd])
    line = next((l for l in (rec.stderr + rec.stdout).splitlines() if "env steps" in l), "")
    rep = sh(["perf", "report", "-i", str(data), "-n", "--no-children", "--sort", "symbol", "--stdio", "--percent-limit", "0"]).stdout
    samples = {name: 0 for name, _ in STAGES}
    samples["other"] = 0
    for l in rep.splitlines():
        m = re.match(r"\s*[0-9.]+%\s+([0-9]+)\s+\[[.k]\]\s+(.*)$", l)
        if not m:
            continue
        n, sym = int(m.group(1)), m.group(2)
        stage = next((name for name, pat in STAGES if re.search(pat, sym)), "other")
        samples[stage] += n
    return line.strip(), {k: 1e6 * v / FREQ / steps for k, v in samples.items()}


def print_zoo(title, line, stages):
    print(f"\n{title}: {line}")
    print("| zoo stage | µs per env step |\n|---|---|")
    for name, v in sorted(stages.items(), key=lambda kv: -kv[1]):
        print(f"| {name} | {v:.1f} |")
    print(f"| whole env step (sum) | {sum(stages.values()):.1f} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--policy", help="a bimanual-catch-sa or bimanual-catch run: zoo also in its states")
    ap.add_argument("--set", action="append", default=[], help="zoo physics override, KEY=VALUE")
    args = ap.parse_args()
    ensure_perf()
    exe = ensure_mujoco()
    sh(["cargo", "build", "--release", "-q"], cwd=ROOT)
    sets = [x for s in args.set for x in ("--set", s)]
    mj = mujoco_stages(exe, args.steps)
    line, zoo = zoo_stages(args.steps, sets)
    mj_rows = [
        ("kinematics (pos_kinematics)", mj["pos_kinematics"]),
        ("inertia (pos_inertia)", mj["pos_inertia"]),
        ("collision: broad phase", mj["col_broad"]),
        ("collision: narrow phase", mj["col_narrow"]),
        ("constraint making (pos_make, pos_project)", mj["pos_make"] + mj["pos_project"]),
        ("velocity (bias forces), actuation", mj["velocity"] + mj["actuation"]),
        ("solver (constraint)", mj["constraint"]),
        ("integration (advance)", mj["advance"]),
        ("whole step (2 x mj_step)", mj["step"]),
    ]
    print(
        f"MuJoCo, one core: {mj['untimed_env_steps_per_cpu_s']:.0f} env steps per CPU second "
        f"({1e6 / mj['untimed_env_steps_per_cpu_s']:.1f} µs); with its timers on "
        f"{mj['env_steps_per_cpu_s']:.0f}, stages scaled to CPU time"
    )
    print("| MuJoCo stage | µs per env step |\n|---|---|")
    for name, v in mj_rows:
        print(f"| {name} | {v:.1f} |")
    print_zoo(f"zoo, one core ({' '.join(args.set) or 'default physics'})", line, zoo)
    if args.policy:
        import tomllib

        run_env = tomllib.loads((Path(args.policy) / "config.toml").read_text())["train"]["env"]
        pline, pz = zoo_stages(args.steps // 4, sets + ["--policy", args.policy], run_env)
        print_zoo(f"zoo in the states of {args.policy} (policy inference included)", pline, pz)


if __name__ == "__main__":
    main()
