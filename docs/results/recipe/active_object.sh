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
# Changes to the repository root; RECIPE_RUNS (the runs, default runs/recipe) and ZOO_BIN (the
# binary, default target/release/zoo) as in common.sh, which also has the helpers used here.
. "$(dirname "$0")/common.sh"
total=${1:-40000000}
dir=$R/active-object
resume_if_started --steps "$total"
new_run --exec ppo "$total" 1 0 --set env.obs_active_object=true
