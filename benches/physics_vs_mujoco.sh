#!/usr/bin/env bash
# zoo's bimanual-catch physics beside MuJoCo's model of the same scene (shared/bench/mujoco), in one
# sitting: machine speed drifts on a shared machine, ratios measured back to back hold.
#
#   benches/physics_vs_mujoco.sh            # 3 rounds; ROUNDS=N to change
#   COMPONENTS=1 benches/physics_vs_mujoco.sh   # also what two non-default switches buy
#
# Prints, per round, one env on one core (zoo `zoo bench --env bimanual-catch`, MuJoCo
# `bench_rollout.py bimanual.xml 40 1`: native rollout loop, one thread) and their ratio, then the
# 64-env VecEnv on 1 and on 2 threads (pinned with taskset) and that ratio. Creates its own Python
# venv with the `mujoco` package (target/mujoco-venv) when it is missing.
#
# With COMPONENTS=1 each round of the one-env loop also times zoo with the robots' Coriolis forces
# integrated explicitly (`env.physics.semi_implicit_coriolis = false`, an option: it gains energy,
# see physics_tests.rs), with soft CCD on the thrown object instead of the default full CCD
# (`env.physics.ccd = false, soft_ccd = 0.1`, an option: it learns slower, see
# docs/src/catch-env.md), and with no anti-tunnelling at all, each against the same round's
# MuJoCo rate. Those are other physics (the
# episodes differ: see the episode counts), not zoo's defaults.
# benches/physics_stages.py splits both engines' step into stages.
set -euo pipefail
cd "$(dirname "$0")/.."
MJ_DIR=${MUJOCO_BENCH_DIR:-../shared/bench/mujoco}
VENV=${MUJOCO_VENV:-target/mujoco-venv}
ROUNDS=${ROUNDS:-3}
# zoo's bench is deterministic: every run of a binary replays the same episodes, so a short run
# measures one fixed set of ~70 episodes. 20,000 steps (~490 episodes of random throws) average
# over the episode mix; 3,000 steps (the old default) read 1-3 % faster than 20,000 here.
STEPS=${STEPS:-20000}

if [ ! -f "$MJ_DIR/bench_rollout.py" ]; then
  echo "physics_vs_mujoco: no $MJ_DIR/bench_rollout.py (set MUJOCO_BENCH_DIR)" >&2
  exit 2
fi
if ! "$VENV/bin/python" -c "import mujoco" 2>/dev/null; then
  echo "creating $VENV with mujoco ..." >&2
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q mujoco numpy
fi
cargo build --release --workspace -q
ZOO=target/release/zoo

# "...: N env steps/s wall, ..." -> N
zoo_rate() { sed -n 's/.*steps: \([0-9.]*\) env steps\/s wall.*/\1/p'; }
# "..., N episodes" -> N
zoo_episodes() { sed -n 's/.*, \([0-9]*\) episodes.*/\1/p'; }
# "...: N env-steps/s (median ..." -> N
mj_rate() { sed -n 's/.*: \([0-9.]*\) env-steps\/s.*/\1/p'; }
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", a / b }'; }

echo "one env, one core (env step = 2 x 1/120 s, 44 random torques; env steps/s, wall)"
for r in $(seq 1 "$ROUNDS"); do
  z_out=$(taskset -c 0 "$ZOO" bench --env bimanual-catch --steps "$STEPS" 2>&1)
  z=$(echo "$z_out" | zoo_rate)
  m=$(taskset -c 0 "$VENV/bin/python" "$MJ_DIR/bench_rollout.py" "$MJ_DIR/bimanual.xml" 40 1 2>&1 | mj_rate)
  echo "  round $r: zoo $z ($(echo "$z_out" | zoo_episodes) episodes)  MuJoCo $m  zoo/MuJoCo $(ratio "$z" "$m")x"
  if [ "${COMPONENTS:-0}" = 1 ]; then
    for variant in "explicit Coriolis|--set env.physics.semi_implicit_coriolis=false" \
      "soft CCD|--set env.physics.ccd=false --set env.physics.soft_ccd=0.1" \
      "no anti-tunnelling|--set env.physics.ccd=false --set env.physics.soft_ccd=0"; do
      name=${variant%%|*}
      # shellcheck disable=SC2086 # the overrides are separate words
      out=$(taskset -c 0 "$ZOO" bench --env bimanual-catch --steps "$STEPS" ${variant#*|} 2>&1)
      v=$(echo "$out" | zoo_rate)
      echo "    $name: zoo $v ($(echo "$out" | zoo_episodes) episodes)  x$(ratio "$v" "$z") of the default  zoo/MuJoCo $(ratio "$v" "$m")x"
    done
  fi
done

echo "64-env VecEnv (env steps/s, wall, all envs)"
for r in $(seq 1 "$ROUNDS"); do
  one=$(taskset -c 0 "$ZOO" bench --env bimanual-catch --num-envs 64 --steps 60 2>&1 | zoo_rate)
  two=$(taskset -c 0,1 "$ZOO" bench --env bimanual-catch --num-envs 64 --steps 60 2>&1 | zoo_rate)
  echo "  round $r: 1 thread $one  2 threads $two  scaling $(ratio "$two" "$one")x"
done
