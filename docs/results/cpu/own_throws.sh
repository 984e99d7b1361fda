#!/bin/bash
# Evaluates every HA run of a comparison under its own training throws: the MISSION's adversarial
# throw plus the trained thrower's deterministic action, at the run's own alpha (`zoo eval` without
# `--noise-scales`; 500 episodes, seed 12345). Each run is evaluated on a scratch copy of its config
# and latest checkpoint, so the comparison's own eval.json (the uniform-throw protocol) is left as it
# is. A run already evaluated in SCRATCH is skipped, so an interrupted call resumes. Prints one line
# per run: catcher reward (mean per-episode sum of r_catch) and success under the own throws, next to
# the protocol's ns 1.0 figures.
#
# usage: own_throws.sh ZOO CMP_DIR SCRATCH      e.g. own_throws.sh target/release/zoo runs/compare-cpu runs/own-throws
set -e
zoo=$1 cmp=$2 scratch=$3
if [ -z "$scratch" ]; then
  echo "usage: own_throws.sh ZOO CMP_DIR SCRATCH" >&2
  exit 2
fi
mkdir -p "$scratch"
for run in "$cmp"/runs/HA-*/seed*; do
  [ -f "$run/eval.json" ] || continue # not trained and evaluated yet
  name="$(basename "$(dirname "$run")")-$(basename "$run")"
  dir="$scratch/$name"
  if [ ! -f "$dir/eval.json" ]; then
    rm -rf "$dir"
    mkdir -p "$dir/checkpoints"
    cp "$run/config.toml" "$dir/"
    latest=$(cat "$run/checkpoints/latest")
    cp -r "$run/checkpoints/$latest" "$dir/checkpoints/"
    cp "$run/checkpoints/latest" "$dir/checkpoints/"
    "$zoo" eval --run "$dir" --episodes 500 --seed 12345 --threads 1 > "$dir.log" 2>&1
  fi
done
python3 - "$cmp" "$scratch" <<'EOF'
import json, pathlib, sys
cmp, scratch = map(pathlib.Path, sys.argv[1:])
print("| run | r_catch, own throws | success, own throws | r_catch, uniform ns 1.0 | success, uniform ns 1.0 |")
print("|---|---|---|---|---|")
for own in sorted(scratch.glob("HA-*/eval.json")):
    arm, seed = own.parent.name.rsplit("-seed", 1)
    o = json.loads(own.read_text())
    u = json.loads((cmp / "runs" / arm / f"seed{seed}" / "eval.json").read_text())
    ns = next(n for n in u["noise_scales"] if n["noise_scale"] == 1.0)
    uni = f"{ns['catch_reward']['mean']:.2f} | {100 * ns['success_rate']:.1f} %"
    print(f"| {arm} seed {seed} | {o['info_mean']['r_catch']:.2f} | {100 * o['info_mean']['success']:.1f} % | {uni} |")
EOF
