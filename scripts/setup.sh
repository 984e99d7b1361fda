#!/usr/bin/env bash
# Installs what zoo needs beyond the Rust toolchain, from Debian packages:
#   libopenblas-dev    the system BLAS the default tensor backend (burn-ndarray) and zoo's fused
#                      network kernels link
#   fonts-dejavu-core  DejaVu Sans, the font of the figures `zoo compare` / `zoo pbt --report` draw
# With `--mpi` (for the cargo feature `mpi`, one run over MPI: docs/src/distributed.md), also
#   libopenmpi-dev, openmpi-bin   Debian's OpenMPI, which rsmpi links and `mpirun` launches
#   libclang-dev                  libclang, which rsmpi's build (bindgen) reads mpi.h with
# Idempotent; run by `make run` / `make test` (without `--mpi`: the default build needs no MPI).
set -euo pipefail
mpi=0
for arg in "$@"; do
  case "$arg" in
    --mpi) mpi=1 ;;
    *) echo "scripts/setup.sh: unknown option $arg (known: --mpi)" >&2; exit 2 ;;
  esac
done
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
if [ "$mpi" = 1 ]; then
  command -v mpirun >/dev/null 2>&1 || missing+=(openmpi-bin)
  [ -f /usr/lib/x86_64-linux-gnu/openmpi/include/mpi.h ] || [ -f /usr/include/mpi.h ] ||
    dpkg -s libopenmpi-dev >/dev/null 2>&1 || missing+=(libopenmpi-dev)
  # libclang itself (libclang.so or libclang-N.so), not libclang-cpp, which bindgen cannot use
  # and which other packages bring.
  ldconfig -p 2>/dev/null | grep -Eq '[[:space:]]libclang(-[0-9][0-9.]*)?\.so' ||
    dpkg -s libclang-dev >/dev/null 2>&1 || missing+=(libclang-dev)
fi
if [ "${#missing[@]}" -gt 0 ]; then
  echo "installing ${missing[*]} ..." >&2
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi
