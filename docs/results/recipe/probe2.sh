#!/bin/bash
# Third sitting's probes: p8's recipe (64 envs x 32 steps, [256, 128], minibatch 512, orthogonal
# init, one core) with one change each, seed 1. Ran runs/recipe/zoo-bin3, a copy of
# target/release/zoo taken when the sitting began, so a rebuild does not move a run's binary.
# usage: [SEED=N] probe2.sh NAME STEPS [--set ...]   (seed 1 unless SEED is set; resumes if the run exists)
# Folders are relative to the repository root (the script changes to it): RECIPE_RUNS, default
# runs/recipe, holds the runs; ZOO_BIN, default target/release/zoo, is the binary.
here=$(cd "$(dirname "$0")" && pwd)
cd "$here/../../.."
R=${RECIPE_RUNS:-runs/recipe}
name=$1; steps=$2; shift 2
Z=${ZOO_BIN:-target/release/zoo}
dir=$R/$name
if [ -f $dir/config.toml ]; then
  exec $Z train --resume $dir --quiet >> $dir.log 2>&1
fi
exec $Z train --algo ppo --env bimanual-catch-sa --steps $steps --seed ${SEED:-1} --quiet \
  --set train.num_envs=64 --set 'ppo.hidden=[256, 128]' --set ppo.minibatch_size=512 \
  --set train.checkpoint_every=10 --set train.eval_episodes=16 --set ppo.init=orthogonal \
  --set train.threads=1 "$@" --out $dir >> $dir.log 2>&1
