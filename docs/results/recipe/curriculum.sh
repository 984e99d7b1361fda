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
# Changes to the repository root; RECIPE_RUNS (the runs, default runs/recipe) and ZOO_BIN (the
# binary, default target/release/zoo) as in common.sh, which also has the helpers used here.
. "$(dirname "$0")/common.sh"
name=$1; stage1=${2:-750000}
dir=$R/$name
if [ ! -f "$dir/config.toml" ]; then
  # Today's SA recipe: p8's with 10 epochs, one core, a checkpoint every 10 iterations.
  recipe_sets ppo 1 10
  zoo_train --algo ppo --env bimanual-catch-sa --steps "$stage1" --seed "${SEED:-1}" --quiet \
    "${sets[@]}" --set ppo.epochs=10 --set 'env.objects=["brick"]' --out "$dir"
elif grep -q '^steps = '"$stage1"'$' "$dir/config.toml"; then
  # Interrupted in stage 1: finish it (a finished run resumes to an immediate end).
  zoo_train --resume "$dir" --quiet
fi
# Stage 2 (also the resume of an interrupted stage 2: the same overrides again).
echo "stage 2: all 15 objects from $(last_step) env steps" >> "$dir.log"
zoo_train --exec --resume "$dir" --steps 2000000 --set "env.objects=$all" --quiet
