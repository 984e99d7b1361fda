#!/usr/bin/env python3
"""Keeps third-party features identical in every build of the workspace (issue 12).

Cargo resolves features per build: `cargo test -p zoo-core`, `cargo build --release` (the `zoo`
binary, no dev-dependencies), `cargo test --release --workspace` and `cargo bench` each see a
different set of crates asking for features of shared dependencies (serde's `rc`, bitflags' `serde`,
criterion's `ciborium/default`, ...). A crate built with other features is another build of it, and
every crate above it (burn included) is rebuilt. `workspace-hack/` (the cargo-hakari pattern, written
by hand) depends on each such crate with the union of the features any build of the workspace
enables, and zoo-core depends on it, so every build resolves the same features.

    scripts/workspace_hack.py          # rewrite workspace-hack/Cargo.toml's dependency lists
    scripts/workspace_hack.py --check  # exit 1 if some build would compile a dependency differently

It reads cargo's unit graph (`--unit-graph`, which is unstable: RUSTC_BOOTSTRAP=1 lets stable cargo
print it; nothing is compiled) for the builds below and compares every third-party unit's features.
"""

import json
import os
import subprocess
import sys
from collections import defaultdict

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HACK = os.path.join(ROOT, "workspace-hack", "Cargo.toml")
MEMBERS = ["zoo", "zoo-core", "zoo-envs", "zoo-algos", "zoo-plugin-ippo",
           "zoo-plugin-point-goal", "zoo-plugin-object-spin-penalty"]
FULL = ["build", "--release", "--workspace", "--all-targets"]
BUILDS = [["build", "--release"], ["build", "--release", "--workspace"],
          ["test", "--release", "--workspace", "--no-run"], ["bench", "--no-run"]]
for m in MEMBERS:
    BUILDS += [["build", "--release", "-p", m], ["test", "--release", "-p", m, "--no-run"]]
BEGIN, END = "# BEGIN generated", "# END generated"


def units(args):
    env = dict(os.environ, RUSTC_BOOTSTRAP="1")
    out = subprocess.run(["cargo", *args, "--unit-graph", "-Z", "unstable-options"], cwd=ROOT,
                         env=env, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"cargo {' '.join(args)}: {out.stderr}")
    return json.loads(out.stdout)["units"]


def features(args):
    """{(name, version, host?): feature set} of every third-party library unit."""
    f = {}
    for u in units(args):
        if not u["pkg_id"].startswith("registry+") or u["mode"] != "build":
            continue
        if not set(u["target"]["kind"]) & {"lib", "rlib", "proc-macro"}:
            continue
        name, version = u["pkg_id"].split("#")[-1].rsplit("@", 1)
        # Build scripts and proc-macros and their dependencies (host units) build at opt-level 0.
        host = u["profile"]["opt_level"] == "0" and "proc-macro" not in u["target"]["kind"]
        f[(name, version, host)] = frozenset(u["features"])
    return f


def differing():
    full = features(FULL)
    diff = defaultdict(list)
    for b in BUILDS:
        for k, fs in features(b).items():
            if full.get(k) != fs:
                diff[k].append((" ".join(b), sorted(fs)))
    return full, diff


def main():
    check = "--check" in sys.argv
    full, diff = differing()
    if check:
        for (name, version, host), where in sorted(diff.items()):
            side = "host" if host else "target"
            print(f"{name} {version} ({side}): {sorted(full.get((name, version, host), []))}")
            for b, fs in where:
                print(f"    `cargo {b}`: {fs}")
        print(f"{len(diff)} dependencies built with other features in some build"
              if diff else "every build resolves the same features")
        sys.exit(1 if diff else 0)
    text = open(HACK).read()
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    keep = set(parse_listed(text)) | {k for k in diff}
    sections = {False: [], True: []}
    for (name, version, host) in sorted(keep):
        fs = full.get((name, version, host))
        if fs is None:
            continue
        feats = sorted(x for x in fs if x != "default")
        default = "default" in fs
        key = name.replace(".", "_")
        sections[host].append(
            f'{key}-{version.replace(".", "_")} = {{ package = "{name}", version = "{version}"'
            + ("" if default else ", default-features = false")
            + (f", features = {json.dumps(feats)}" if feats else "") + " }")
    body = "\n[dependencies]\n" + "\n".join(sections[False]) + "\n\n[build-dependencies]\n" + \
        "\n".join(sections[True]) + "\n"
    open(HACK, "w").write(head + BEGIN + "\n" + body + END + tail)
    print(f"wrote {HACK}: {len(sections[False])} target and {len(sections[True])} host dependencies")


def parse_listed(text):
    """The (name, version, host) entries already in the generated block."""
    block = text.split(BEGIN, 1)[1].split(END, 1)[0]
    host = False
    for line in block.splitlines():
        if line.startswith("[build-dependencies]"):
            host = True
        elif 'package = "' in line:
            name = line.split('package = "')[1].split('"')[0]
            version = line.split('version = "')[1].split('"')[0]
            yield (name, version, host)


if __name__ == "__main__":
    main()
