#!/bin/bash
# Sixth sitting: how far the comparison's SA recipe goes with a long budget. The SA arm's recipe
# (assets/experiments/cpu.toml: 64 envs x 32 steps, [256, 128], minibatch 512, 10 epochs,
# orthogonal init), seed 3, continued from r1-sa3-6M (the fourth sitting's run, seed 3 trained to
# 6M env steps on one core) up to TOTAL env steps, now on both cores (train.threads = 0) with the
# chunked fused kernels (commit d3cfdc9). The task is unchanged (all 15 objects, MISSION's reward).
#
# usage: long.sh [TOTAL]   (TOTAL defaults to 40000000; rerun the same command to resume)
# Stopped by hand at 9.75M env steps (2026-12-17 08:12 UTC): the learning rate had decayed to 6e-6
# and the curve was flat since 4M; long_linear.sh continues a copy of that checkpoint.
# Ran runs/recipe/zoo-bin7, a copy of target/release/zoo, so a rebuild does not move the binary.
set -e
# Folders are relative to the repository root (the script changes to it): RECIPE_RUNS, default
# runs/recipe, holds the runs; ZOO_BIN, default target/release/zoo, is the binary.
here=$(cd "$(dirname "$0")" && pwd)
cd "$here/../../.."
R=${RECIPE_RUNS:-runs/recipe}
total=${1:-40000000}
Z=${ZOO_BIN:-target/release/zoo}
src=$R/r1-sa3-6M
dir=$R/long-sa3
# A copy of the source run: its config, metrics (so the curve continues) and latest checkpoint.
"$here/copy_run.sh" "$src" "$dir"
exec $Z train --resume "$dir" --steps "$total" --set train.threads=0 \
  --set train.checkpoint_every=20 --quiet >> "$dir.log" 2>&1
