#!/usr/bin/env bash
# Installs what zoo needs beyond the Rust toolchain: the system OpenBLAS (Debian's libopenblas-dev),
# which the default tensor backend (burn-ndarray) links. Idempotent; run by `make run` / `make test`.
set -euo pipefail
if ! command -v cargo >/dev/null 2>&1; then
  echo "zoo needs a Rust toolchain (1.95 or newer): see https://rustup.rs" >&2
  exit 1
fi
if ! ldconfig -p 2>/dev/null | grep -q 'libopenblas\.so '; then
  echo "installing libopenblas-dev (system BLAS for the tensor backend)..." >&2
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libopenblas-dev >/dev/null
fi
