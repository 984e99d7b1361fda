#!/bin/bash
# Tenth sitting: does the adaptive rule's KL threshold hold `slots` back? In `slots` (eighth
# sitting) the rule kept the learning rate at 1.3-4.3e-5 from 1M env steps on (per-epoch KL
# 0.009-0.013 against MISSION's 0.008 threshold) and the action std only fell from 1.0 to 0.83 in
# 25M env steps. MISSION §11's threshold was set for minibatches of 16384; ours are 512, so more
# of each epoch's KL is minibatch noise. A run here is `slots`' recipe (64 envs x 32 steps,
# [256, 128] shared trunk, slot encoder [64, 32], minibatch 512, 5 epochs, orthogonal init) with
# the threshold KL: a hyperparameter of the learner, not a task change. With KL 0.008, MISSION's
# threshold, it is `slots`' recipe itself. The tenth sitting's runs:
#   kl_slots.sh kl02-slots 0.02; kl_slots.sh kl05-slots 0.05     (seed 1, one core each, side by side)
#   THREADS=0 kl_slots.sh kl05-slots 0.05                        (kl05 resumed on both cores)
#   SEED=2 THREADS=0 kl_slots.sh slots-s2 0.008                  (`slots`' second seed)
#
# usage: [SEED=S] [THREADS=N] kl_slots.sh NAME KL [TOTAL]
#   TOTAL: env-step budget, default 40000000; rerun the same command to resume runs/recipe/NAME
#   (RECIPE_RUNS, as in lever.sh).
#   THREADS: `train.threads`, default 1 (0 = both cores); on a resume it replaces the run's own.
#   SEED: the root seed of a new run, default 1.
# Runs lever.sh (same start-or-resume, same binary: ZOO_BIN, default target/release/zoo; the runs
# used runs/recipe/zoo-bin12, a copy of target/release/zoo at commit ae74094) with `--set ppo.kl_threshold=KL` and seed 1 by default.
set -e
name=$1
kl=$2
export TOTAL=${3:-40000000} SEED=${SEED:-1} THREADS=${THREADS:-1}
exec "$(dirname "$0")/lever.sh" "$name" --set ppo.kl_threshold="$kl"
