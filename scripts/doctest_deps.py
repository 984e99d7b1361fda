#!/usr/bin/env python3
"""Prepares the library folder `mdbook test` compiles the guide's Rust examples against.

Builds zoo-envs (and so zoo-core and their dependencies) in release, as `make run` / `make test` do
(the workspace resolves one feature set, so this reuses their artifacts), and links exactly the
artifacts of that build into target/doctest-deps/. A plain `-L target/release/deps` can hold
several builds of one crate (other feature sets, other tools' builds), and rustc then refuses
`extern crate zoo_core` as ambiguous. Prints the folder, for `mdbook test docs -L DIR`.

usage: scripts/doctest_deps.py
"""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    build = subprocess.run(
        ["cargo", "build", "--release", "-p", "zoo-envs", "--message-format=json"],
        cwd=ROOT, stdout=subprocess.PIPE, check=True, text=True,
    )
    files = []
    for line in build.stdout.splitlines():
        msg = json.loads(line)
        if msg.get("reason") != "compiler-artifact":
            continue
        for f in map(Path, msg["filenames"]):
            # The requested package's library is listed as its uplifted copy
            # (target/release/libzoo_envs.rlib, no hash) beside the hashed .rmeta in deps/:
            # take the hashed .rlib there, the name other crates' metadata refers to.
            if f.suffix == ".rmeta" and f.with_suffix(".rlib").exists():
                files.append(f.with_suffix(".rlib"))
            if f.parent.name == "deps" and f.suffix in (".rlib", ".rmeta", ".so"):
                files.append(f)
    files = sorted(set(files))
    out = ROOT / "target" / "doctest-deps"
    out.mkdir(parents=True, exist_ok=True)
    for old in out.iterdir():
        old.unlink()
    for f in files:
        (out / f.name).symlink_to(f)
    if not any(f.name.startswith("libzoo_envs-") for f in files):
        print("doctest_deps: the build listed no zoo-envs library", file=sys.stderr)
        return 1
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
