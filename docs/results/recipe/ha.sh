#!/bin/bash
# (Run with runs/recipe/zoo-bin, a copy of target/release/zoo taken when the run started or was resumed.)
# HAPPO alpha 0.7 with the p8 recipe (minibatch 512), one core. Resumes.
# Folders are relative to the repository root (the script changes to it): RECIPE_RUNS, default
# runs/recipe, holds the runs; ZOO_BIN, default target/release/zoo, is the binary.
here=$(cd "$(dirname "$0")" && pwd)
cd "$here/../../.."
R=${RECIPE_RUNS:-runs/recipe}
Z=${ZOO_BIN:-target/release/zoo}
dir=$R/ha-mb512
if [ -f $dir/config.toml ]; then
  exec $Z train --resume $dir --quiet >> $dir.log 2>&1
fi
exec $Z train --algo happo --env bimanual-catch --steps 8000000 --seed 1 --quiet \
  --set train.num_envs=64 --set train.threads=1 --set train.checkpoint_every=10 --set train.eval_episodes=16 \
  --set 'happo.hidden=[256, 128]' --set happo.minibatch_size=512 --set happo.init=orthogonal \
  --set env.alpha=0.7 --out $dir >> $dir.log 2>&1
