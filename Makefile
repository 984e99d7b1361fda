# zoo: the two commands of the README, plus a few helpers.
.PHONY: run test bench setup lint

setup:
	@scripts/setup.sh

# The main job: a short training run on the default env.
run: setup
	cargo run --release -- train --algo ppo --env cartpole --steps 20000

# The test suite (release: tests simulate and train).
test: setup
	cargo test --release --workspace

bench: setup
	cargo bench --bench nn

lint:
	cargo fmt --all -- --check
	cargo clippy --release --workspace --all-targets -- -D warnings
