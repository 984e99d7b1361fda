#!/bin/bash
# What the recipe scripts of this folder share; sourced, never run: `. "$(dirname "$0")/common.sh"`
# after `set -e`, by active_object.sh, slots.sh, ha_slots.sh, lever.sh, ha_lever.sh, cur.sh,
# curriculum.sh, long.sh, long_brick.sh and long_linear.sh.
#
# Sourcing it changes to the repository root (three levels above this folder) and sets
#   here  this folder, absolute (where copy_run.sh lies)
#   R     RECIPE_RUNS, default runs/recipe: the folder of the runs
#   Z     ZOO_BIN, default target/release/zoo: the zoo binary (word-split where used, as before)
#   all   the task's 15 objects, as a TOML list for `--set "env.objects=$all"`
# Folders are relative to the repository root, or absolute. The functions below act on the run
# folder $dir (the caller sets it, e.g. dir=$R/slots) and append zoo's output to $dir.log:
#
#   zoo_train [--exec] ARG...
#       $Z train ARG... >> "$dir.log" 2>&1; with --exec, exec'd: the script ends with zoo's status.
#   resume_if_started ARG...
#       If $dir/config.toml exists: exec `$Z train --resume "$dir" ARG... --quiet` (the script
#       ends there); otherwise nothing.
#   recipe_sets ALGO THREADS [CHECKPOINT_EVERY]
#       Sets the array `sets` to p8's recipe's overrides: --set train.num_envs=64,
#       'ALGO.hidden=[256, 128]', ALGO.minibatch_size=512, ALGO.init=orthogonal,
#       train.threads=THREADS, train.checkpoint_every=CHECKPOINT_EVERY (default 20),
#       train.eval_episodes=16 (each after its own --set).
#   new_run [--exec] ALGO STEPS SEED THREADS [ARG...]
#       Starts $dir with p8's recipe: `$Z train --algo ALGO --env ENV --steps STEPS --seed SEED
#       --quiet ${sets[@]} ARG... --out "$dir"`, ENV bimanual-catch-sa for ppo (SA) and
#       bimanual-catch for happo (HA), `sets` from `recipe_sets ALGO THREADS`.
#   continue_copy SRC STEPS [ARG...]
#       Makes $dir a copy of the run SRC unless it exists (copy_run.sh: config, metrics so the
#       curve continues, latest checkpoint), then exec's `$Z train --resume "$dir" --steps STEPS
#       --set train.threads=0 --set train.checkpoint_every=20 ARG... --quiet` (both cores).
#   last_step
#       Prints the env-step count of the last row of $dir/metrics.csv.
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
cd "$here/../../.."
R=${RECIPE_RUNS:-runs/recipe}
Z=${ZOO_BIN:-target/release/zoo}
all='["gymball", "bowling_ball", "cube", "board", "kettle", "bottle", "cup", "bucket", "pen", "pot", "scissors", "banana", "meat_can", "mug", "brick"]'

zoo_train() {
  if [ "$1" = --exec ]; then
    shift
    exec $Z train "$@" >> "$dir.log" 2>&1
  fi
  $Z train "$@" >> "$dir.log" 2>&1
}

resume_if_started() {
  if [ -f "$dir/config.toml" ]; then
    zoo_train --exec --resume "$dir" "$@" --quiet
  fi
}

recipe_sets() {
  sets=(--set train.num_envs=64 --set "$1.hidden=[256, 128]" --set "$1.minibatch_size=512"
    --set "$1.init=orthogonal" --set "train.threads=$2" --set "train.checkpoint_every=${3:-20}"
    --set train.eval_episodes=16)
}

new_run() {
  local mode=() env=bimanual-catch-sa
  if [ "$1" = --exec ]; then
    mode=(--exec)
    shift
  fi
  if [ "$1" = happo ]; then
    env=bimanual-catch
  fi
  recipe_sets "$1" "$4"
  zoo_train "${mode[@]}" --algo "$1" --env "$env" --steps "$2" --seed "$3" --quiet "${sets[@]}" \
    "${@:5}" --out "$dir"
}

continue_copy() {
  "$here/copy_run.sh" "$1" "$dir"
  zoo_train --exec --resume "$dir" --steps "$2" --set train.threads=0 \
    --set train.checkpoint_every=20 "${@:3}" --quiet
}

last_step() {
  tail -n 1 "$dir/metrics.csv" | cut -d, -f2
}
