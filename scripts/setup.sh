#!/usr/bin/env bash
# Installs what zoo needs beyond the Rust toolchain, from Debian packages:
#   libopenblas-dev    the system BLAS the default tensor backend (burn-ndarray) and zoo's fused
#                      network kernels link
#   fonts-dejavu-core  DejaVu Sans, the font of the figures `zoo compare` / `zoo pbt --report` draw
# Idempotent; run by `make run` / `make test`.
set -euo pipefail
if ! command -v cargo >/dev/null 2>&1; then
  echo "zoo needs a Rust toolchain (1.95 or newer): see https://rustup.rs" >&2
  exit 1
fi
missing=()
if ! ldconfig -p 2>/dev/null | grep -q 'libopenblas\.so '; then
  missing+=(libopenblas-dev)
fi
if [ -z "${ZOO_FONT:-}" ] && [ ! -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ]; then
  missing+=(fonts-dejavu-core)
fi
if [ "${#missing[@]}" -gt 0 ]; then
  echo "installing ${missing[*]} ..." >&2
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi
