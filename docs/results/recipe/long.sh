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
# Changes to the repository root; RECIPE_RUNS (the runs, default runs/recipe) and ZOO_BIN (the
# binary, default target/release/zoo) as in common.sh, which also has the helpers used here.
. "$(dirname "$0")/common.sh"
total=${1:-40000000}
dir=$R/long-sa3
continue_copy "$R/r1-sa3-6M" "$total"
