#!/usr/bin/env bash
# Installs what the replay page's browser tests (tests/replay.rs, which runs this) need beyond
# scripts/setup.sh, and nothing that `make run` needs:
#   chromium           Debian's Chromium, driven headless by playwright-core (no browser download)
#   viewer/node_modules the viewer's npm packages at the versions viewer/package-lock.json pins
#                      (three, esbuild, playwright-core, gltf-validator), by `npm ci`
# Idempotent: installs only what is missing or out of date. Debian packages need root (CI runs
# as root) or sudo; exit 1 with a message otherwise.
set -euo pipefail
cd "$(dirname "$0")/.."
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
missing=()
command -v chromium >/dev/null 2>&1 || missing+=(chromium)
command -v npm >/dev/null 2>&1 || missing+=(nodejs npm)
if [ "${#missing[@]}" -gt 0 ]; then
  if [ -n "$SUDO" ] && ! sudo -n true 2>/dev/null; then
    echo "the browser tests need ${missing[*]}: install them (apt-get install ${missing[*]}) or run as root" >&2
    exit 1
  fi
  echo "installing ${missing[*]} ..." >&2
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi
# npm ci writes node_modules/.package-lock.json; a newer package-lock.json means a changed pin.
stamp=viewer/node_modules/.package-lock.json
if [ ! -f "$stamp" ] || [ viewer/package-lock.json -nt "$stamp" ]; then
  echo "installing the viewer's npm packages (npm ci in viewer/) ..." >&2
  (cd viewer && npm ci --no-audit --no-fund --loglevel=error)
fi
