#!/usr/bin/env bash
# Evaluates every snapshot of a comparison's runs (`train.snapshots`, e.g. the 4M and 8M points of
# assets/experiments/cpu-12m.toml) with the spec's protocol: 500 uniform throws per noise scale 1.0,
# 1.2 and 1.5, deterministic actions, seed 12345, as `zoo compare` evaluates the runs themselves.
# Resumable: a snapshot with an eval.json is skipped. PBT members' snapshots are evaluated too
# (each member is a run under the arm's workspace).
#
#   docs/results/cpu-12m/snapshots.sh runs/compare-cpu-12m [THREADS]
#
# Prints one line per snapshot (run, budget, catcher reward and success at ns 1.0).
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUT=${1:?usage: snapshots.sh COMPARE_OUT [THREADS]}
THREADS=${2:-1}
ZOO=${ZOO_BIN:-target/release/zoo}
[ -x "$ZOO" ] || cargo build --release -q
[ -d "$OUT/runs" ] || { echo "snapshots.sh: no $OUT/runs (a zoo compare output folder)" >&2; exit 2; }
found=0
while IFS= read -r cfg; do
  snap=$(dirname "$cfg")
  found=$((found + 1))
  if [ ! -f "$snap/eval.json" ]; then
    "$ZOO" eval --run "$snap" --episodes 500 --noise-scales 1.0,1.2,1.5 --seed 12345 \
      --num-envs 64 --threads "$THREADS" > "$snap/eval.log" 2>&1 ||
      { echo "snapshots.sh: zoo eval failed for $snap (see $snap/eval.log)" >&2; exit 1; }
  fi
  python3 - "$snap" <<'PY'
import json, sys
snap = sys.argv[1]
info = json.load(open(f"{snap}/snapshot.json"))
ev = json.load(open(f"{snap}/eval.json"))
ns = next((r for r in ev.get("noise_scales", []) if abs(r["noise_scale"] - 1.0) < 1e-9), None)
if ns is None:
    print(f"{snap}: {info['env_steps']} env steps: no ns 1.0 in eval.json")
else:
    print(f"{snap}: {info['env_steps']} env steps: catcher reward {ns['catch_reward']['mean']:.2f}, success {100 * ns['success_rate']:.1f} %")
PY
done < <(find "$OUT/runs" -path '*/snapshots/*/config.toml' | sort)
echo "$found snapshot(s) under $OUT/runs"
