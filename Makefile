# zoo: the two commands of the README, plus a few helpers.
.PHONY: run test bench setup lint features docs

setup:
	@scripts/setup.sh

# The main job: a short run of the paper's method (HAPPO, catcher + thrower) on the catch env.
run: setup
	cargo run --release -- train --algo happo --env bimanual-catch --steps 4096

# The test suite (release: tests simulate and train), then the Python package's (python/test.sh).
# First, that no committed file quotes an absolute folder of the development machine (scripts/check_paths.py).
test: setup
	python3 scripts/check_paths.py
	cargo test --release --workspace
	python/test.sh

bench: setup
	cargo bench --bench nn

# Every build (make run, make test, cargo test -p X, cargo bench) resolves the same dependency features
# (workspace-hack/); reads cargo's unit graph, compiles nothing.
features:
	python3 scripts/workspace_hack.py --check

lint:
	cargo fmt --all -- --check
	cargo clippy --release --workspace --all-targets -- -D warnings

# The guide (docs/, an mdBook): built into docs/book/, its Rust examples compiled and run against the
# release build of zoo-envs (`mdbook test`; scripts/doctest_deps.py builds it, a no-op after
# `make run` or `make test`), its internal links checked (scripts/check_links.py).
# scripts/mdbook.sh installs mdBook with cargo when it is missing.
docs: setup
	scripts/mdbook.sh build docs
	scripts/mdbook.sh test docs -L "$$(python3 scripts/doctest_deps.py)"
	python3 scripts/check_links.py
