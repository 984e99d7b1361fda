#!/usr/bin/env python3
"""Keeps absolute folders of the development machine out of committed files.

Scripts and reports must quote folders relative to the repository (`runs/recipe`,
`target/release/zoo`) or take them as arguments, so that a user can rerun them as written. This
check reads every file `git ls-files` lists (text files only: a file with a NUL byte in its first
8 KiB is skipped) and fails, naming file and line, on an absolute path under one of the
development machine's roots: `work`, `root`, `home/NAME` and `Users/NAME`, each after a leading
slash. A relative reference such as `../shared/` is not absolute and passes.

usage: scripts/check_paths.py [--list]   (run from anywhere inside the repository; exit 1 on a hit)
--list prints every hit and exits 0, for a look without failing.
"""
import re
import subprocess
import sys
from pathlib import Path

# A root preceded by a character that can end a path component would be a relative path
# (`../shared/work/x`) or a URL part (`example.org/work/`): only a root at a word boundary counts.
ROOTS = ["work", "root", r"home/[^/\s'\"`]+", r"Users/[^/\s'\"`]+"]
PATTERN = re.compile(r"(?<![\w.~/-])/(?:" + "|".join(ROOTS) + r")/")


def main() -> int:
    list_only = "--list" in sys.argv[1:]
    top = Path(
        subprocess.run(
            ["git", "rev-parse", "--show-toplevel"], check=True, capture_output=True, text=True
        ).stdout.strip()
    )
    files = subprocess.run(
        ["git", "ls-files", "-z"], cwd=top, check=True, capture_output=True
    ).stdout.split(b"\0")
    hits = []
    for name in files:
        if not name:
            continue
        path = top / name.decode()
        if not path.is_file():  # deleted in the work tree, or a submodule
            continue
        data = path.read_bytes()
        if b"\0" in data[:8192]:
            continue
        for number, line in enumerate(data.decode("utf-8", "replace").splitlines(), 1):
            if PATTERN.search(line):
                hits.append(f"{name.decode()}:{number}: {line.strip()[:160]}")
    for hit in hits:
        print(hit)
    if hits and not list_only:
        print(
            f"check_paths: {len(hits)} line(s) quote an absolute folder of the development machine; "
            "quote it relative to the repository (runs/..., target/release/zoo) or take it as an argument",
            file=sys.stderr,
        )
        return 1
    print(f"check_paths: {len(files) - 1} tracked files, no absolute development-machine paths")
    return 0


if __name__ == "__main__":
    sys.exit(main())
