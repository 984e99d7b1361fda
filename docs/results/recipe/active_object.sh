#!/bin/bash
# Seventh sitting: is it the observation's per-object slots that make 15 objects so much harder
# than one? The brick alone (long_brick.sh) learned to catch, 20.8 % success at 12.3M env steps,
# but that policy scores like `still` on the other 14 objects (it reads the brick's slot only, and
# each object has its own input channels in MISSION §8's layout). This run trains p8's recipe (the
# brick runs' settings: 64 envs x 32 steps, [256, 128], minibatch 512, 5 epochs, orthogonal init,
# seed 1) on all 15 objects with `env.obs_active_object = true`: the thrown object's block
# (position, orientation, object - grip sites) appended to the observation, one set of channels for
# every object. A task deviation, diagnostic only: never a recipe or a comparison arm.
#
# usage: active_object.sh [TOTAL]   (TOTAL defaults to 40000000; rerun the same command to resume)
# Ran runs/recipe/zoo-bin10, a copy of target/release/zoo with the option.
set -e
# Folders are relative to the repository root (the script changes to it): RECIPE_RUNS, default
# runs/recipe, holds the runs; ZOO_BIN, default target/release/zoo, is the binary.
here=$(cd "$(dirname "$0")" && pwd)
cd "$here/../../.."
R=${RECIPE_RUNS:-runs/recipe}
total=${1:-40000000}
Z=${ZOO_BIN:-target/release/zoo}
dir=$R/active-object
if [ -f "$dir/config.toml" ]; then
  exec $Z train --resume "$dir" --steps "$total" --quiet >> "$dir.log" 2>&1
fi
exec $Z train --algo ppo --env bimanual-catch-sa --steps "$total" --seed 1 --quiet \
  --set train.num_envs=64 --set 'ppo.hidden=[256, 128]' --set ppo.minibatch_size=512 \
  --set ppo.init=orthogonal --set train.threads=0 --set train.checkpoint_every=20 \
  --set train.eval_episodes=16 --set env.obs_active_object=true --out "$dir" >> "$dir.log" 2>&1
