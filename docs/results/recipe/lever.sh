#!/bin/bash
# Eleventh sitting: levers against the fingertip plateau. Two of the encoder recipe's three runs
# (tenth sitting: `slots-s2`, seed 2, and `kl02-slots`) settled within 2M env steps on
# fingertips touching anything but the object, while `slots` (seed 1) brought the hands to the
# object. A run here is `slots`' recipe (64 envs x 32 steps, [256, 128] shared trunk, slot
# encoder [64, 32], minibatch 512, 5 epochs, orthogonal init, MISSION's KL threshold 0.008) plus
# the learner settings given after NAME (`--set ppo.KEY=VALUE ...`): hyperparameters of the
# learner, never of the task (observation, actions, reward terms and weights, throws unchanged).
# The eleventh sitting's runs (one core each, two side by side; README "The eleventh sitting"):
#   lever.sh ls1-s2 --set ppo.log_std_init=-1.0;  lever.sh sep-s2 --set ppo.network=separate
#   SEED=3 TOTAL=2000000 lever.sh base-s3;  SEED=4 TOTAL=2000000 lever.sh base-s4  (no --set:
#   `slots`' recipe itself on two more seeds)
# The twelfth sitting's run (README "The twelfth sitting"), with the binary that has slot_pool:
#   SEED=1 ZOO_BIN=runs/recipe/zoo-bin13 lever.sh present-s1 --set ppo.slot_pool=present
#   (one core to 2.23M env steps, then resumed with THREADS=0, both cores)
#
# usage: [SEED=S] [THREADS=N] [TOTAL=T] lever.sh NAME [--set KEY=VALUE ...]
#   SEED: the root seed of a new run, default 2 (the seed that plateaued with `slots`' recipe).
#   THREADS: `train.threads`, default 1 (0 = both cores); on a resume it replaces the run's own.
#   TOTAL: env-step budget, default 40000000; rerun the same command to resume runs/recipe/NAME
#   (the run's own config.toml then holds its settings; the --set arguments are not reapplied).
#   ZOO_BIN: the zoo binary, default target/release/zoo; the runs used runs/recipe/zoo-bin12, a
#   copy of target/release/zoo at commit ae74094 (the binary of the tenth and eleventh sittings).
# kl_slots.sh (tenth sitting) is this script with seed 1 and `--set ppo.kl_threshold=KL`.
set -e
# Changes to the repository root; RECIPE_RUNS (the runs, default runs/recipe) and ZOO_BIN (the
# binary, default target/release/zoo) as in common.sh, which also has the helpers used here.
. "$(dirname "$0")/common.sh"
name=$1
shift
total=${TOTAL:-40000000}
threads=${THREADS:-1}
seed=${SEED:-2}
dir=$R/$name
resume_if_started --steps "$total" --set train.threads="$threads"
new_run --exec ppo "$total" "$seed" "$threads" --set 'ppo.slot_encoder=[64, 32]' "$@"
