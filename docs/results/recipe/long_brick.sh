#!/bin/bash
# Seventh sitting: does the grasp come with more steps when the object is one? q6-brick-only (third
# sitting: p8's recipe, i.e. 64 envs x 32 steps, [256, 128], minibatch 512, 5 epochs, orthogonal
# init, seed 1, trained on the brick alone, `env.objects = ["brick"]`: a task deviation, diagnostic
# only) reached 19.10 (5.7x `still` on the brick) with 0.4 % success at 2M env steps: the hands
# meet the brick and do not hold it. This continues a copy of its 2M checkpoint on both cores
# (train.threads = 0) to TOTAL env steps, everything else unchanged.
#
# usage: long_brick.sh [TOTAL]   (TOTAL defaults to 40000000; rerun the same command to resume)
# Ran runs/recipe/zoo-bin9, a copy of target/release/zoo at commit 16220e6, so a rebuild does
# not move the binary. Snapshots for evaluations along the curve: snap.sh long-brick 2000.
set -e
# Changes to the repository root; RECIPE_RUNS (the runs, default runs/recipe) and ZOO_BIN (the
# binary, default target/release/zoo) as in common.sh, which also has the helpers used here.
. "$(dirname "$0")/common.sh"
total=${1:-40000000}
dir=$R/long-brick
continue_copy "$R/q6-brick-only" "$total"
