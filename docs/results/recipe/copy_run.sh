#!/bin/bash
# Starts DIR as a continuation of the run SRC, unless DIR already exists: copies SRC's config,
# metrics (so the curve continues) and latest checkpoint; `zoo train --resume DIR` then goes on
# from there. Run by long.sh, long_linear.sh and long_brick.sh.
#
# usage: copy_run.sh SRC DIR
set -e
src=$1 dir=$2
if [ ! -f "$dir/config.toml" ]; then
  mkdir -p "$dir/checkpoints"
  cp "$src/config.toml" "$src/metrics.csv" "$src/metrics_units.csv" "$dir/"
  latest=$(cat "$src/checkpoints/latest")
  cp -r "$src/checkpoints/$latest" "$dir/checkpoints/"
  cp "$src/checkpoints/latest" "$dir/checkpoints/"
fi
