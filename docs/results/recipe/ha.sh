#!/bin/bash
# (Run with /work/recipe/zoo-bin, a copy of target/release/zoo taken when the run started or was resumed.)
# HAPPO alpha 0.7 with the p8 recipe (minibatch 512), one core. Resumes.
Z=/work/recipe/zoo-bin
dir=/work/recipe/ha-mb512
if [ -f $dir/config.toml ]; then
  exec $Z train --resume $dir --quiet >> $dir.log 2>&1
fi
exec $Z train --algo happo --env bimanual-catch --steps 8000000 --seed 1 --quiet \
  --set train.num_envs=64 --set train.threads=1 --set train.checkpoint_every=10 --set train.eval_episodes=16 \
  --set 'happo.hidden=[256, 128]' --set happo.minibatch_size=512 --set happo.init=orthogonal \
  --set env.alpha=0.7 --out $dir >> $dir.log 2>&1
