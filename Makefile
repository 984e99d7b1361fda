# zoo: the two commands of the README, plus a few helpers.
.PHONY: run test bench setup lint features

setup:
	@scripts/setup.sh

# The main job: a short run of the paper's method (HAPPO, catcher + thrower) on the catch env.
run: setup
	cargo run --release -- train --algo happo --env bimanual-catch --steps 4096

# The test suite (release: tests simulate and train), then the Python package's (python/test.sh).
test: setup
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
