#!/bin/bash
# Eighth sitting: the task-faithful form of the seventh sitting's diagnostic. `active-object`
# showed that one shared set of input channels for the thrown object lets the reaching generalise
# over the 15 objects (~5x p8's return), where MISSION §8's layout gives every object its own 13
# channels. This run keeps MISSION's observation unchanged and shares the weights instead: a slot
# encoder (`ppo.slot_encoder = [64, 32]`: one MLP 13 + 15 one-hot -> 64 -> 32 applied to each of the
# 15 object slots the env declares, mean-pooled, beside the 58 robot channels), with p8's recipe
# otherwise (64 envs x 32 steps, [256, 128] shared trunk, minibatch 512, 5 epochs, orthogonal init,
# seed 1) on both cores. A network choice, not a task change: it may be used in comparison arms.
#
# usage: slots.sh [TOTAL]   (TOTAL defaults to 40000000; rerun the same command to resume)
# Ran runs/recipe/zoo-bin11, a copy of target/release/zoo at commit 9dc2675.
set -e
# Folders are relative to the repository root (the script changes to it): RECIPE_RUNS, default
# runs/recipe, holds the runs; ZOO_BIN, default target/release/zoo, is the binary.
here=$(cd "$(dirname "$0")" && pwd)
cd "$here/../../.."
R=${RECIPE_RUNS:-runs/recipe}
total=${1:-40000000}
Z=${ZOO_BIN:-target/release/zoo}
dir=$R/slots
if [ -f "$dir/config.toml" ]; then
  exec $Z train --resume "$dir" --steps "$total" --quiet >> "$dir.log" 2>&1
fi
exec $Z train --algo ppo --env bimanual-catch-sa --steps "$total" --seed 1 --quiet \
  --set train.num_envs=64 --set 'ppo.hidden=[256, 128]' --set ppo.minibatch_size=512 \
  --set ppo.init=orthogonal --set 'ppo.slot_encoder=[64, 32]' --set train.threads=0 \
  --set train.checkpoint_every=20 --set train.eval_episodes=16 --out "$dir" >> "$dir.log" 2>&1
