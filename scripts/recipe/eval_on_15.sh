#!/bin/bash
# Evaluates a run (or snapshot) trained on a subset of the objects on the task's 15: copies it to
# /work/recipe/evals/NAME-15obj with `env.objects` set to all 15 in the copy's config.toml, then
# runs the protocol (500 uniform throws, ns 1.0, seed 12345, deterministic) there.
#
# usage: eval_on_15.sh RUN_DIR [ZOO_BIN]   (ZOO_BIN defaults to /work/recipe/zoo-bin12)
set -e
src=${1%/}
Z=${2:-/work/recipe/zoo-bin12}
dst=/work/recipe/evals/$(basename "$src")-15obj
rm -rf "$dst"
mkdir -p "$dst"
cp "$src/config.toml" "$src/metrics_units.csv" "$dst/" 2>/dev/null || cp "$src/config.toml" "$dst/"
cp -r "$src/checkpoints" "$dst/"
all='["gymball", "bowling_ball", "cube", "board", "kettle", "bottle", "cup", "bucket", "pen", "pot", "scissors", "banana", "meat_can", "mug", "brick"]'
python3 - "$dst/config.toml" "$all" <<'PY'
import re, sys
path, objects = sys.argv[1], sys.argv[2]
text = open(path).read()
new, n = re.subn(r'^objects = \[[^\]]*\]', 'objects = ' + objects, text, count=1, flags=re.M)
if n != 1:
    sys.exit(f"{path}: no `objects = [...]` line to replace")
open(path, "w").write(new)
PY
"$Z" eval --run "$dst" --episodes 500 --noise-scales 1.0
