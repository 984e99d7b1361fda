//! Built-in presets: per (algorithm, env) settings layered over the plugins' defaults, before a
//! `--config` file and `--set` overrides. Their TOML lives in `assets/presets/<algo>/<env>.toml`.

/// `(algo, env, path, text)` of every built-in preset.
pub const PRESETS: &[(&str, &str, &str, &str)] = &[
    (
        "ppo",
        "cartpole",
        "assets/presets/ppo/cartpole.toml",
        include_str!("../assets/presets/ppo/cartpole.toml"),
    ),
    (
        "ppo",
        "pendulum",
        "assets/presets/ppo/pendulum.toml",
        include_str!("../assets/presets/ppo/pendulum.toml"),
    ),
];

/// The preset for `algo` on `env`, if any: `(path, text)`.
#[must_use]
pub fn preset(algo: &str, env: &str) -> Option<(&'static str, &'static str)> {
    PRESETS
        .iter()
        .find(|p| p.0 == algo && p.1 == env)
        .map(|p| (p.2, p.3))
}
