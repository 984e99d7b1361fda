#!/bin/bash
# The 2-hour CPU recipe runs (SA and HA alpha 0.7 side by side, one core each). Resumes.
# usage: run.sh sa|ha|sa-kl0.02
# Folders are relative to the repository root (the script changes to it): RECIPE_LONG, default
# runs/long, holds the runs; ZOO_BIN, default target/release/zoo, is the binary.
here=$(cd "$(dirname "$0")" && pwd)
cd "$here/../../.."
Z=${ZOO_BIN:-target/release/zoo}
name=$1
dir=${RECIPE_LONG:-runs/long}/$name
if [ -f $dir/config.toml ]; then
  exec $Z train --resume $dir --quiet >> $dir.log 2>&1
fi
common="--set train.num_envs=64 --set train.threads=1 --set train.checkpoint_every=20 --set train.eval_episodes=16"
case $name in
  sa) exec $Z train --algo ppo --env bimanual-catch-sa --steps 16000000 --seed 1 --quiet $common \
        --set 'ppo.hidden=[256, 128]' --set ppo.minibatch_size=1024 --set ppo.init=orthogonal \
        --out $dir >> $dir.log 2>&1 ;;
  ha) exec $Z train --algo happo --env bimanual-catch --steps 14000000 --seed 1 --quiet $common \
        --set 'happo.hidden=[256, 128]' --set happo.minibatch_size=1024 --set happo.init=orthogonal \
        --set env.alpha=0.7 --out $dir >> $dir.log 2>&1 ;;
  sa-kl0.02) exec $Z train --algo ppo --env bimanual-catch-sa --steps 8000000 --seed 1 --quiet $common \
        --set 'ppo.hidden=[256, 128]' --set ppo.minibatch_size=1024 --set ppo.init=orthogonal \
        --set ppo.kl_threshold=0.02 --out $dir >> $dir.log 2>&1 ;;
esac
# (appended) the SA variant with a looser KL target, started after `sa` stopped at 5.1M steps
