//! Empty: cargo only resolves `[build-dependencies]` (the host crates listed in Cargo.toml) for a
//! package that has a build script.

fn main() {}
