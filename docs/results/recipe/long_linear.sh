#!/bin/bash
# Sixth sitting, second part: is the plateau of the SA recipe the adaptive learning-rate schedule's?
# long-sa3 (the comparison's SA recipe, seed 3, continued from 6M; see long.sh) flattened at a
# training return of ~4.9 from 4M to 9.7M env steps while rl_games' adaptive KL rule had driven the
# learning rate to 6e-6 (from 5e-4). This continues a copy of its 9.75M checkpoint with a linear
# schedule restarted at 3e-4 (CleanRL's ppo_continuous_action default: learning_rate 3e-4,
# anneal_lr) down to 0 at TOTAL env steps; everything else (task, network, 10 epochs, minibatch
# 512, 64 envs x 32 steps) is the recipe's. Both cores.
#
# usage: long_linear.sh [TOTAL]   (TOTAL defaults to 35000000; rerun the same command to resume)
# Ran runs/recipe/zoo-bin8, a copy of target/release/zoo at commit 9eca7e1 or later: a
# hyperparameter set on resume (ppo.lr here) applies only from that commit on.
set -e
# Changes to the repository root; RECIPE_RUNS (the runs, default runs/recipe) and ZOO_BIN (the
# binary, default target/release/zoo) as in common.sh, which also has the helpers used here.
. "$(dirname "$0")/common.sh"
total=${1:-35000000}
dir=$R/long-sa3-lin
continue_copy "$R/long-sa3" "$total" --set ppo.lr_schedule=linear --set ppo.lr=0.0003
