#!/bin/bash
# usage: probe.sh NAME STEPS [--set ...]   (resumes if the run exists)
name=$1; steps=$2; shift 2
Z=/work/main/target/release/zoo
if [ -f /work/recipe/$name/config.toml ]; then
  exec $Z train --resume /work/recipe/$name --quiet >> /work/recipe/$name.log 2>&1
fi
exec $Z train --algo ppo --env bimanual-catch-sa --steps $steps --seed 1 --quiet \
  --set train.num_envs=64 --set 'ppo.hidden=[256, 128]' --set ppo.minibatch_size=1024 \
  --set train.checkpoint_every=10 --set train.eval_episodes=16 "$@" --out /work/recipe/$name >> /work/recipe/$name.log 2>&1
