#!/bin/bash
# The figures of this folder, from the runs' own metrics.csv. The run directories are those the
# scripts here write: RECIPE_RUNS (default runs/recipe) and RECIPE_LONG (default runs/long, run.sh),
# and CMP_2M (default runs/compare-cpu2m: the 2M-step comparison's --out), relative to the
# repository root, or absolute. ZOO: the binary, default target/release/zoo. usage: figures.sh
set -euo pipefail
root=$(cd "$(dirname "$0")/../../.." && pwd)
cd "$root"
Z=${ZOO:-target/release/zoo}
R=${RECIPE_RUNS:-runs/recipe} L=${RECIPE_LONG:-runs/long}
cd docs/results/recipe
# Relative folders are the repository root's; the plots are written here (figures/).
[[ $R == /* ]] || R=$root/$R
[[ $L == /* ]] || L=$root/$L
if [[ $Z == */* && $Z != /* ]]; then Z=$root/$Z; fi
$Z plot --smooth 20 --out figures --metric return_mean --metric env/success \
  --run p4-orth=$R/p4-orth-logstd0 \
  --run sa=$L/sa --run sa-kl0.02=$L/sa-kl0.02 --run p7-256envs-mb1024=$R/p7-orth-256envs-mb1024 \
  --run p8-mb512=$R/p8-orth-mb512 --run p8s2-mb512-seed2=$R/p8s2-orth-mb512 \
  --run p9-mb256=$R/p9-orth-mb256 --run p10-mb512-bounds0.01=$R/p10-orth-mb512-bounds0.01
$Z plot --smooth 20 --out figures/ha --metric env/r_catch --metric env/r_throw --metric env/success \
  --run ha-mb1024=$L/ha --run ha-mb512=$R/ha-mb512
$Z plot --smooth 20 --out figures/diagnostics --metric losses/bounds_loss --metric charts/learning_rate \
  --metric losses/explained_variance --metric env/reward/catcher_action \
  --run sa=$L/sa --run p8-mb512=$R/p8-orth-mb512 --run p10-mb512-bounds0.01=$R/p10-orth-mb512-bounds0.01
# p8-first2M: p8-orth-mb512's metrics.csv cut at 2.1M env steps (the probes' length).
$Z plot --smooth 20 --out figures/third --metric return_mean --metric env/success \
  --metric env/reward/hand_dist --metric env/reward/catcher_action \
  --run p8-mb512-first-2M=$R/p8-first2M --run q1-separate=$R/q1-separate --run q2-obsvel=$R/q2-obsvel \
  --run q3-horizon128=$R/q3-horizon128 --run q4-epochs10=$R/q4-epochs10 \
  --run q5-wide512=$R/q5-wide512 --run q6-brick-only=$R/q6-brick-only \
  --run q4s2-epochs10-seed2=$R/q4s2-epochs10 --run q6s2-brick-only-seed2=$R/q6s2-brick-only
# The fourth sitting: the comparison's SA seeds (10 epochs, 2M; CMP_2M) and seed 3 to 6M.
C=${CMP_2M:-runs/compare-cpu2m}
[[ $C == /* ]] || C=$root/$C
C=$C/runs/SA
$Z plot --smooth 20 --out figures/fourth --metric return_mean --metric env/success \
  --run q4-epochs10=$R/q4-epochs10 --run q4s2-epochs10-seed2=$R/q4s2-epochs10 \
  --run cmp-sa-seed1=$C/seed1 --run cmp-sa-seed2=$C/seed2 --run r1-sa-seed3-to-6M=$R/r1-sa3-6M
# The fifth sitting: the object curriculum (brick alone to 0.75M, then all 15) beside SA seeds 1 and 3.
$Z plot --smooth 20 --out figures/fifth --metric return_mean --metric env/success \
  --metric env/reward/hand_dist --metric env/reward/finger_contact \
  --run cur-brick-then-15-s1=$R/cur-s1 --run cur-brick-then-15-s2=$R/cur-s2 \
  --run cmp-sa-seed1=$C/seed1 --run cmp-sa-seed3=$C/seed3
# The sixth sitting: SA seed 3 to 9.75M (adaptive schedule), then a copy with a linear schedule
# restarted at 3e-4 (both curves share the first 9.75M).
$Z plot --smooth 50 --out figures/sixth --metric return_mean --metric env/success \
  --metric env/reward/hand_dist --metric env/reward/finger_contact --metric charts/learning_rate \
  --run long-sa3-adaptive=$R/long-sa3 --run long-sa3-linear-from-9.75M=$R/long-sa3-lin
# The seventh sitting: the brick alone (a task deviation, diagnostic only) continued from q6's 2M
# to the end of the sitting on both cores, beside q6's second seed (2M).
$Z plot --smooth 50 --out figures/seventh --metric return_mean --metric env/success \
  --metric episode_length --metric env/reward/hand_dist --metric env/reward/finger_contact \
  --run long-brick=$R/long-brick --run q6s2-brick-only-seed2=$R/q6s2-brick-only
# ... and all 15 objects with the thrown object's block appended (a task deviation, diagnostic
# only) beside p8, the same recipe on the task's observation.
$Z plot --smooth 50 --out figures/seventh/objects15 --metric return_mean --metric env/success \
  --metric episode_length --metric env/reward/hand_dist --metric env/reward/finger_contact \
  --run active-object=$R/active-object --run p8-mb512=$R/p8-orth-mb512
# The eighth sitting: the slot encoder on the task's observation (slots.sh) beside the seventh
# sitting's shared-channel diagnostic and p8, the same recipe without either.
$Z plot --smooth 50 --out figures/eighth --metric return_mean --metric env/success \
  --metric episode_length --metric env/reward/hand_dist --metric env/reward/finger_contact \
  --metric charts/learning_rate \
  --run slots=$R/slots --run active-object=$R/active-object --run p8-mb512=$R/p8-orth-mb512
# The ninth sitting: HAPPO alpha 0.7 with the slots recipe (ha_slots.sh) beside `slots` (SA). Only
# the terms both log: HA's training throws are its thrower's, SA's uniform ones. ($R/slots here is
# the committed runs/slots: its config.toml and the unzipped metrics.csv.gz.)
$Z plot --smooth 50 --out figures/ninth --metric env/success --metric episode_length \
  --metric env/reward/hand_dist --metric env/reward/finger_contact \
  --run ha-slots=$R/ha-slots --run slots=$R/slots
# The tenth sitting: `slots`' recipe with the KL threshold raised (kl_slots.sh: 0.02 and 0.05, seed
# 1) and its second seed (slots-s2), beside `slots` (seed 1). ($R/slots: the committed runs/slots.)
$Z plot --smooth 50 --out figures/tenth --metric return_mean --metric env/success \
  --metric env/reward/hand_dist --metric env/reward/finger_contact --metric charts/learning_rate \
  --run slots=$R/slots --run kl02-slots=$R/kl02-slots --run kl05-slots=$R/kl05-slots \
  --run slots-s2-seed2=$R/slots-s2

# The eleventh sitting: `slots`' recipe on seed 2 (the seed that settled on the fingertip plateau,
# slots-s2) with one learner lever each (lever.sh): an initial log-std of -1 (ls1-s2) and separate
# actor and critic networks (sep-s2), beside slots (seed 1) and slots-s2.
$Z plot --smooth 50 --out figures/eleventh --metric return_mean --metric env/success \
  --metric env/reward/hand_dist --metric env/reward/finger_contact --metric env/contact/tips_any \
  --metric charts/action_std \
  --run slots=$R/slots --run slots-s2-seed2=$R/slots-s2 --run ls1-s2=$R/ls1-s2 \
  --run sep-s2=$R/sep-s2

# The twelfth sitting: `slots`' recipe with the encoder pooling over the present objects
# (present-s1, ppo.slot_pool = "present", seed 1) beside `slots` (mean pooling, seed 1) and the
# diagnostic with the thrown object's block appended (active-object); then the brick-only first
# stages of cur.sh (cur-slots: mean-pooling encoder; cur-active: the appended block) beside
# q6-brick-only (plain MLP). ($R/slots, $R/active-object, $R/q6-brick-only: the committed runs'
# config.toml and unzipped metrics.csv.gz.)
$Z plot --smooth 50 --out figures/twelfth --metric return_mean --metric env/success \
  --metric episode_length --metric env/reward/hand_dist --metric env/reward/finger_contact \
  --run present-s1=$R/present-s1 --run slots=$R/slots --run active-object=$R/active-object
$Z plot --smooth 50 --out figures/twelfth/brick --metric return_mean --metric env/reward/hand_dist \
  --run cur-slots=$R/cur-slots --run cur-active=$R/cur-active --run q6-brick-only=$R/q6-brick-only
# The thirteenth sitting: HAPPO alpha 0.7 with the encoder pooling over the present objects
# (ha-present-s1, ha_lever.sh, happo.slot_pool = "present", seed 1, 2 h) beside present-s1 (SA, the
# same recipe, 2 h) and ha-slots (HAPPO with mean pooling, ninth sitting). Only the terms both
# algorithms log: HA's training throws are its thrower's, SA's uniform ones. ($R/present-s1 and
# $R/ha-slots: the run directories, or the committed runs' config.toml and unzipped metrics.csv.gz.)
$Z plot --smooth 50 --out figures/thirteenth --metric env/success --metric episode_length \
  --metric env/reward/hand_dist --metric env/reward/finger_contact \
  --run ha-present-s1=$R/ha-present-s1 --run present-s1=$R/present-s1 --run ha-slots=$R/ha-slots
