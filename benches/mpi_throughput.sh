#!/usr/bin/env bash
# One training run over MPI against one process (issue 34's target: 2 ranks x 1 thread at least
# 0.9x the training throughput of 1 process x 2 threads). The catch, the CPU recipe of the SA arm
# (assets/experiments/cpu.toml: PPO, [256, 128] ELU, orthogonal init, slot encoder [64, 32] over the
# objects present), from reset, STEPS env steps per run, no final evaluation; the two set-ups have
# the same samples per update: 1 process x 64 envs with minibatch 512 and 2 threads, against 2
# ranks x 32 envs with minibatch 256 each and 1 thread each (`mpirun --mca mpi_yield_when_idle 1`).
# They alternate for ROUNDS rounds in one sitting; each line gives the mean of `charts/SPS` over
# iterations 2 to 40 and the load average after the run, and the ratio of the round.
#
# usage: benches/mpi_throughput.sh [ROUNDS]   (needs `cargo build --release --features mpi`)
#   ZOO_BIN: the binary (default target/release/zoo); STEPS: env steps per run (default 81920);
#   OUT: scratch folder for the runs (default a fresh temporary folder, removed afterwards).
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-3}
Z=${ZOO_BIN:-target/release/zoo}
steps=${STEPS:-81920}
out=${OUT:-$(mktemp -d)}
[ -n "${OUT:-}" ] || trap 'rm -rf "$out"' EXIT
common=(train --algo ppo --env bimanual-catch-sa --steps "$steps" --quiet
  --set 'ppo.hidden=[256, 128]' --set ppo.init=orthogonal --set 'ppo.slot_encoder=[64, 32]'
  --set ppo.slot_pool=present --set train.eval_episodes=0 --set train.checkpoint_every=1000000)
sps() {
  python3 - "$1" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1] + "/metrics.csv")))[1:40]
print(f"{sum(float(r['charts/SPS']) for r in rows) / len(rows):.1f}")
PY
}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
for r in $(seq 1 "$rounds"); do
  "$Z" "${common[@]}" --set train.num_envs=64 --set ppo.minibatch_size=512 --set train.threads=2 \
    --out "$out/one-$r" > /dev/null
  one=$(sps "$out/one-$r")
  echo "round $r: 1 process x 2 threads: $one env steps/s (load $(cut -d' ' -f1 /proc/loadavg))"
  mpirun --oversubscribe --mca mpi_yield_when_idle 1 -np 2 "$Z" "${common[@]}" \
    --set train.num_envs=32 --set ppo.minibatch_size=256 --set train.threads=1 \
    --out "$out/two-$r" > /dev/null
  two=$(sps "$out/two-$r")
  echo "round $r: 2 ranks x 1 thread:    $two env steps/s (load $(cut -d' ' -f1 /proc/loadavg))"
  python3 -c "print(f'round $r: ratio {$two / $one:.2f}x')"
done
