#!/bin/bash
# Evaluates a run (or snapshot) trained on a subset of the objects on the task's 15: copies it to
# EVALS/NAME-15obj (EVALS: default runs/recipe/evals, relative to the repository root) with `env.objects` set to all 15 in the copy's config.toml, then
# runs the protocol (500 uniform throws, ns 1.0, seed 12345, deterministic) there.
#
# usage: [EVALS=DIR] eval_on_15.sh RUN_DIR [ZOO_BIN]   (ZOO_BIN defaults to target/release/zoo; the
# recipe's evaluations used runs/recipe/zoo-bin12, a copy at commit ae74094)
set -e
src=$(cd "${1:?usage: eval_on_15.sh RUN_DIR [ZOO_BIN]}" && pwd)
# A ZOO_BIN given is taken from the current folder; the default, like EVALS, from the repository root.
Z=${2:-}
case $Z in */*) Z=$(cd "$(dirname "$Z")" && pwd)/$(basename "$Z") ;; esac
cd "$(dirname "$0")/../.."
Z=${Z:-target/release/zoo}
dst=${EVALS:-runs/recipe/evals}/$(basename "$src")-15obj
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
