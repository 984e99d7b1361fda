#!/usr/bin/env bash
# Times zoo's network benches and the PyTorch anchor (shared/bench/torch/torch_mlp.py) in one
# sitting, so their ratio is meaningful on a shared machine. Needs a Python with torch:
#   python3 -m venv /tmp/venv && /tmp/venv/bin/pip install torch numpy
# Usage: benches/torch_compare.sh [PYTHON] [TORCH_BENCH_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${1:-python3}
TB=${2:-../shared/bench/torch}
for round in 1; do
  echo "== round $round: PyTorch"
  "$PY" "$TB/torch_mlp.py" 2 4096 0
  "$PY" "$TB/torch_mlp.py" 2 16384 1
  echo "== round $round: zoo"
  ZOO_BENCH_THREADS=2 cargo bench --bench nn -- --noplot --output-format bencher 2>/dev/null | grep "^test "
done
