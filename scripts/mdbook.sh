#!/usr/bin/env bash
# Runs mdBook (the guide in docs/: `scripts/mdbook.sh build docs`), installing it first if missing.
# Installed with `cargo install --locked` at a pinned version: the mdBook project's own documented
# way to build it from source, reproducible through the crate's committed Cargo.lock, from
# crates.io (which CI reaches). Without the `serve` and `watch` features (an HTTP server and a file
# watcher, not needed to build), which cuts the build to about half the crates. The binary lands in
# cargo's bin folder (~/.cargo/bin) and is reused while its version matches.
set -euo pipefail
VERSION=0.5.4
BIN="${CARGO_HOME:-$HOME/.cargo}/bin/mdbook"
if ! { [ -x "$BIN" ] && "$BIN" --version 2>/dev/null | grep -q "v$VERSION\$"; }; then
  echo "installing mdbook $VERSION (cargo install, a few minutes) ..." >&2
  cargo install mdbook --locked --version "$VERSION" --no-default-features --features search --quiet
fi
exec "$BIN" "$@"
