#!/bin/bash
# Fifth sitting's probe: an object curriculum inside the comparison's 2M-step budget. Today's SA
# recipe (assets/experiments/cpu.toml: 64 envs x 32 steps, [256, 128], minibatch 512, 10 epochs,
# orthogonal init, one core) trains on the brick alone for the first STAGE1 env steps (q6 learned
# to reach it), then on all 15 objects (the task) up to 2M. The evaluation is the task's: 500
# uniform throws of all 15 objects at ns 1.0.
#
# usage: SEED=N curriculum.sh NAME [STAGE1]   (STAGE1 defaults to 750000; resumes either stage)
# Ran runs/recipe/zoo-bin5, a copy of target/release/zoo, so a rebuild does not move the binary.
set -e
# Folders are relative to the repository root (the script changes to it): RECIPE_RUNS, default
# runs/recipe, holds the runs; ZOO_BIN, default target/release/zoo, is the binary.
here=$(cd "$(dirname "$0")" && pwd)
cd "$here/../../.."
R=${RECIPE_RUNS:-runs/recipe}
name=$1; stage1=${2:-750000}
Z=${ZOO_BIN:-target/release/zoo}
dir=$R/$name
all='["gymball", "bowling_ball", "cube", "board", "kettle", "bottle", "cup", "bucket", "pen", "pot", "scissors", "banana", "meat_can", "mug", "brick"]'
if [ ! -f "$dir/config.toml" ]; then
  $Z train --algo ppo --env bimanual-catch-sa --steps "$stage1" --seed "${SEED:-1}" --quiet \
    --set train.num_envs=64 --set 'ppo.hidden=[256, 128]' --set ppo.minibatch_size=512 \
    --set ppo.epochs=10 --set ppo.init=orthogonal --set train.threads=1 \
    --set train.checkpoint_every=10 --set train.eval_episodes=16 \
    --set 'env.objects=["brick"]' --out "$dir" >> "$dir.log" 2>&1
elif grep -q '^steps = '"$stage1"'$' "$dir/config.toml"; then
  # Interrupted in stage 1: finish it (a finished run resumes to an immediate end).
  $Z train --resume "$dir" --quiet >> "$dir.log" 2>&1
fi
# Stage 2 (also the resume of an interrupted stage 2: the same overrides again).
echo "stage 2: all 15 objects from $(tail -n 1 "$dir/metrics.csv" | cut -d, -f2) env steps" >> "$dir.log"
exec $Z train --resume "$dir" --steps 2000000 --set "env.objects=$all" --quiet >> "$dir.log" 2>&1
