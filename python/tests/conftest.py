"""Shared helpers of the zoo package's tests: where the Rust binaries they compare against live."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def target_dir() -> Path:
    """The workspace's cargo target dir (``CARGO_TARGET_DIR`` if set)."""
    return Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))


def rust_binary(rel: str) -> Path:
    """A release binary of the workspace, built by ``cargo test --release --workspace``."""
    path = target_dir() / "release" / rel
    if not path.exists():
        pytest.fail(f"{path} is missing: build it with `cargo build --release --workspace --all-targets`")
    return path


def run_zoo(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """Runs the ``zoo`` CLI."""
    return subprocess.run([str(rust_binary("zoo")), *args], cwd=cwd, capture_output=True, text=True)
