#!/bin/bash
# Ninth sitting: the paper's method beside `slots` (issue 11, part 3: "HAPPO at alpha 0.7 with the
# same recipe and budget beside it"). HAPPO on `bimanual-catch` (catcher + thrower, r_total =
# 0.7 r_catch + 0.3 r_throw), with the SA recipe of `slots.sh`: 64 envs x 32 steps, [256, 128] per
# network, minibatch 512, 5 epochs, orthogonal init, and a slot encoder [64, 32] for each actor and
# for the critic (which reads the state's 15 object slots); seed 1, both cores.
#
# usage: ha_slots.sh [TOTAL]   (TOTAL defaults to 40000000; rerun the same command to resume)
# Ran runs/recipe/zoo-bin12, a copy of target/release/zoo taken when the run started.
set -e
# Folders are relative to the repository root (the script changes to it): RECIPE_RUNS, default
# runs/recipe, holds the runs; ZOO_BIN, default target/release/zoo, is the binary.
here=$(cd "$(dirname "$0")" && pwd)
cd "$here/../../.."
R=${RECIPE_RUNS:-runs/recipe}
total=${1:-40000000}
Z=${ZOO_BIN:-target/release/zoo}
dir=$R/ha-slots
if [ -f "$dir/config.toml" ]; then
  exec $Z train --resume "$dir" --steps "$total" --quiet >> "$dir.log" 2>&1
fi
exec $Z train --algo happo --env bimanual-catch --steps "$total" --seed 1 --quiet \
  --set train.num_envs=64 --set 'happo.hidden=[256, 128]' --set happo.minibatch_size=512 \
  --set happo.init=orthogonal --set 'happo.slot_encoder=[64, 32]' --set env.alpha=0.7 \
  --set train.threads=0 --set train.checkpoint_every=20 --set train.eval_episodes=16 \
  --out "$dir" >> "$dir.log" 2>&1
