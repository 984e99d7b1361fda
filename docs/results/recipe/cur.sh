#!/bin/bash
# Twelfth sitting: does a grasp learned on one object carry over to the 15 when the network reads
# the objects through shared channels? The fifth sitting's curriculum (the brick alone, then all
# 15; `curriculum.sh`) ran on MISSION's observation with a plain MLP: each object has its own 13
# channels there, so what was learned on the brick's channels could not reach the other objects'.
# `long-brick` (seventh sitting) took off on the brick alone after ~10M env steps (20.8 % success at
# 12.3M).
#
# A run is p8's recipe (64 envs x 32 steps, [256, 128] shared trunk, minibatch 512, 5 epochs,
# orthogonal init, MISSION's KL threshold), seed 1, both cores, plus the settings after NAME that
# give the objects shared channels, trained on the brick alone (`env.objects = ["brick"]`) up to
# STAGE1 env steps, then on all 15 objects up to TOTAL. The object curriculum is a training-only
# deviation, never a comparison arm; the evaluation is on all 15 objects (500 uniform throws,
# `zoo eval --noise-scales 1.0`). The twelfth sitting's runs (README "The twelfth sitting"):
#   cur.sh cur-slots --set 'ppo.slot_encoder=[64, 32]'   (on the task's observation; stopped in
#     stage 1 at 2.35M: the encoder learned the brick no faster than the 15 objects)
#   cur.sh cur-active --set env.obs_active_object=true   (a diagnostic: the thrown object's block
#     appended to the observation, as in `active-object`; both cores to 4.34M, then
#     THREADS=1 STAGE1=8000000, stopped in stage 1 at 6.62M to free the cores)
#
# usage: [SEED=S] [THREADS=N] [STAGE1=N] [TOTAL=T] cur.sh NAME [--set KEY=VALUE ...]
#   SEED 1, THREADS 0 (both cores), STAGE1 12000000, TOTAL 40000000 by default. Rerun the same
#   command to resume either stage (the run's config.toml then holds its settings; the --set
#   arguments are not reapplied). To switch early, stop the run (SIGTERM) and rerun with a
#   smaller STAGE1. ZOO_BIN: the binary, default target/release/zoo (the runs
#   used runs/recipe/zoo-bin12, a copy at commit ae74094).
set -e
# Changes to the repository root; RECIPE_RUNS (the runs, default runs/recipe) and ZOO_BIN (the
# binary, default target/release/zoo) as in common.sh, which also has the helpers used here.
. "$(dirname "$0")/common.sh"
name=$1
shift
stage1=${STAGE1:-12000000}
total=${TOTAL:-40000000}
threads=${THREADS:-0}
dir=$R/$name
if [ ! -f "$dir/config.toml" ]; then
  new_run ppo "$stage1" "${SEED:-1}" "$threads" --set 'env.objects=["brick"]' "$@"
elif grep -q '^objects = \["brick"\]$' "$dir/config.toml" && [ "$(last_step)" -lt "$stage1" ]; then
  # Interrupted in stage 1: finish it.
  zoo_train --resume "$dir" --steps "$stage1" --set train.threads="$threads" --quiet
fi
# Stage 2, or its resume (the same overrides again).
echo "stage 2: all 15 objects from $(last_step) env steps" >> "$dir.log"
zoo_train --exec --resume "$dir" --steps "$total" --set "env.objects=$all" \
  --set train.threads="$threads" --quiet
