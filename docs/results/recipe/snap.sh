#!/bin/bash
# Keeps a copy of each run's checkpoint at every EVERY-th iteration (500: 1.024M env steps of 64
# envs x 32 steps) in runs/recipe/snap/<run>-<iter>, for evaluations along the curve.
#
# usage: snap.sh [RUN [EVERY]]   (no arguments: the second sitting's three runs, every 500)
# Folders are relative to the repository root (the script changes to it): RECIPE_RUNS, default
# runs/recipe, holds the runs and the snapshots.
here=$(cd "$(dirname "$0")" && pwd)
cd "$here/../../.."
R=${RECIPE_RUNS:-runs/recipe}
runs=${1:-"p8-orth-mb512 ha-mb512 p8s2-orth-mb512"}
every=${2:-500}
while true; do
  for run in $runs; do
    d=$R/$run
    [ -d $d/checkpoints ] || continue
    for c in $d/checkpoints/iter-*; do
      [ -d "$c" ] || continue
      it=$(basename $c | sed 's/iter-0*//')
      [ -z "$it" ] && continue
      if [ $((it % every)) -eq 0 ]; then
        s=$R/snap/$run-$it
        if [ ! -d $s ]; then
          sleep 5
          mkdir -p $s/checkpoints && cp $d/config.toml $d/metrics_units.csv $s/ && cp -r $c $s/checkpoints/ && echo -n $(basename $c) > $s/checkpoints/latest
        fi
      fi
    done
  done
  sleep 5
done
