#!/bin/bash
# Thirteenth sitting: the paper's method beside `present-s1` (issue 11, part 3: "HAPPO at alpha 0.7
# with the same recipe and budget beside it"). HAPPO on `bimanual-catch` (catcher + thrower,
# r_total = 0.7 r_catch + 0.3 r_throw) with `ha_slots.sh`'s recipe (64 envs x 32 steps, [256, 128]
# per network, slot encoder [64, 32] for each actor and the critic, minibatch 512, 5 epochs,
# orthogonal init, MISSION's KL threshold) plus the learner settings after NAME (`--set
# happo.KEY=VALUE ...`): hyperparameters of the learner, never of the task. The thirteenth
# sitting's run (README "The thirteenth sitting"), both cores, stopped at its 2-hour mark:
#   SEED=1 THREADS=0 ZOO_BIN=runs/recipe/zoo-bin14 ha_lever.sh ha-present-s1 \
#     --set happo.slot_pool=present
#
# usage: [SEED=S] [THREADS=N] [TOTAL=T] [ALPHA=A] ha_lever.sh NAME [--set KEY=VALUE ...]
#   SEED: root seed, default 1. THREADS: `train.threads`, default 0 (both cores); on a resume it
#   replaces the run's own. ALPHA: `env.alpha`, default 0.7 (MISSION's fixed alpha). TOTAL:
#   env-step budget, default 40000000; rerun the same command to resume runs/recipe/NAME (its
#   config.toml then holds its settings; the --set arguments are not reapplied). ZOO_BIN: the zoo
#   binary, default target/release/zoo; the run used runs/recipe/zoo-bin14, a copy of
#   target/release/zoo at commit c92de9a (the first with `happo.slot_pool`).
set -e
# Changes to the repository root; RECIPE_RUNS (the runs, default runs/recipe) and ZOO_BIN (the
# binary, default target/release/zoo) as in common.sh, which also has the helpers used here.
. "$(dirname "$0")/common.sh"
name=$1
shift
total=${TOTAL:-40000000}
threads=${THREADS:-0}
dir=$R/$name
resume_if_started --steps "$total" --set train.threads="$threads"
new_run --exec happo "$total" "${SEED:-1}" "$threads" --set 'happo.slot_encoder=[64, 32]' \
  --set env.alpha="${ALPHA:-0.7}" "$@"
