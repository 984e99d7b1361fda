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
# Changes to the repository root; RECIPE_RUNS (the runs, default runs/recipe) and ZOO_BIN (the
# binary, default target/release/zoo) as in common.sh, which also has the helpers used here.
. "$(dirname "$0")/common.sh"
total=${1:-40000000}
dir=$R/slots
resume_if_started --steps "$total"
new_run --exec ppo "$total" 1 0 --set 'ppo.slot_encoder=[64, 32]'
