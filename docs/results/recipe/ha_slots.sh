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
# Changes to the repository root; RECIPE_RUNS (the runs, default runs/recipe) and ZOO_BIN (the
# binary, default target/release/zoo) as in common.sh, which also has the helpers used here.
. "$(dirname "$0")/common.sh"
total=${1:-40000000}
dir=$R/ha-slots
resume_if_started --steps "$total"
new_run --exec happo "$total" 1 0 --set 'happo.slot_encoder=[64, 32]' --set env.alpha=0.7
