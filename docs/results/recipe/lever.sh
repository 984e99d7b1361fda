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
# Folders are relative to the repository root (the script changes to it): RECIPE_RUNS, default
# runs/recipe, holds the runs; ZOO_BIN, default target/release/zoo, is the binary.
here=$(cd "$(dirname "$0")" && pwd)
cd "$here/../../.."
R=${RECIPE_RUNS:-runs/recipe}
name=$1
shift
total=${TOTAL:-40000000}
threads=${THREADS:-1}
seed=${SEED:-2}
Z=${ZOO_BIN:-target/release/zoo}
dir=$R/$name
if [ -f "$dir/config.toml" ]; then
  exec $Z train --resume "$dir" --steps "$total" --set train.threads="$threads" --quiet \
    >> "$dir.log" 2>&1
fi
exec $Z train --algo ppo --env bimanual-catch-sa --steps "$total" --seed "$seed" --quiet \
  --set train.num_envs=64 --set 'ppo.hidden=[256, 128]' --set ppo.minibatch_size=512 \
  --set ppo.init=orthogonal --set 'ppo.slot_encoder=[64, 32]' \
  --set train.threads="$threads" --set train.checkpoint_every=20 --set train.eval_episodes=16 \
  "$@" --out "$dir" >> "$dir.log" 2>&1
