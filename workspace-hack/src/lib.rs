//! No code. zoo-core (so every workspace member) depends on this crate, whose dependency lists
//! name the third-party crates that some build of the workspace would otherwise compile with
//! fewer features (a dev-dependency or one member asking for more), each with the union of the
//! features any build enables. So `cargo test -p X`, `cargo build --release` (`make run`),
//! `cargo test --release --workspace` and `cargo bench` resolve the same features and reuse one
//! another's artifacts instead of rebuilding burn. The lists are written by
//! `scripts/workspace_hack.py` (cargo-hakari's "workspace-hack" pattern, without the tool).
