#!/bin/bash
# usage: probe.sh NAME STEPS [--set ...]   (resumes if the run exists)
# Folders are relative to the repository root (the script changes to it): RECIPE_RUNS, default
# runs/recipe, holds the runs; ZOO_BIN, default target/release/zoo, is the binary.
here=$(cd "$(dirname "$0")" && pwd)
cd "$here/../../.."
R=${RECIPE_RUNS:-runs/recipe}
name=$1; steps=$2; shift 2
Z=${ZOO_BIN:-target/release/zoo}
if [ -f $R/$name/config.toml ]; then
  exec $Z train --resume $R/$name --quiet >> $R/$name.log 2>&1
fi
exec $Z train --algo ppo --env bimanual-catch-sa --steps $steps --seed 1 --quiet \
  --set train.num_envs=64 --set 'ppo.hidden=[256, 128]' --set ppo.minibatch_size=1024 \
  --set train.checkpoint_every=10 --set train.eval_episodes=16 "$@" --out $R/$name >> $R/$name.log 2>&1
