#!/bin/bash
# Keeps a copy of each run's checkpoint at every 500th iteration (1.024M env steps) in
# /work/recipe/snap/<run>-<iter>, for evaluations along the curve.
while true; do
  for run in p8-orth-mb512 ha-mb512 p8s2-orth-mb512; do
    d=/work/recipe/$run
    [ -d $d/checkpoints ] || continue
    for c in $d/checkpoints/iter-*; do
      [ -d "$c" ] || continue
      it=$(basename $c | sed 's/iter-0*//')
      [ -z "$it" ] && continue
      if [ $((it % 500)) -eq 0 ]; then
        s=/work/recipe/snap/$run-$it
        if [ ! -d $s ]; then
          sleep 5
          mkdir -p $s/checkpoints && cp $d/config.toml $d/metrics_units.csv $s/ && cp -r $c $s/checkpoints/ && echo -n $(basename $c) > $s/checkpoints/latest
        fi
      fi
    done
  done
  sleep 20
done
