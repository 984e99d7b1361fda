#!/usr/bin/env bash
# Builds the `zoo` Python package into a venv and runs its tests (python/tests); `make test` runs it
# after `cargo test --release --workspace`, whose compiled crates the package's build reuses.
#   ZOO_PYTHON   the interpreter to build the venv from (default: python3)
#   ZOO_VENV     the venv (default: target/python-venv; kept between runs)
# Installs from PyPI: maturin, numpy, gymnasium, pettingzoo, pytest (python/requirements-test.txt).
set -euo pipefail
cd "$(dirname "$0")/.."
py="${ZOO_PYTHON:-python3}"
venv="${ZOO_VENV:-target/python-venv}"
if [ ! -x "$venv/bin/python" ]; then
  if ! "$py" -m venv "$venv"; then
    echo "python/test.sh: '$py -m venv' failed: the Python tests need Python 3.9+ with venv (Debian: python3-venv)" >&2
    exit 1
  fi
fi
export PATH="$PWD/$venv/bin:$PATH"  # the venv's maturin
"$venv/bin/python" -m pip install -q --disable-pip-version-check -r python/requirements-test.txt
# --no-build-isolation: build with the venv's maturin (no fresh build env per run).
"$venv/bin/python" -m pip install -q --disable-pip-version-check --no-build-isolation --force-reinstall --no-deps ./python
"$venv/bin/python" -m pytest -q python/tests "$@"
