//! Built-in presets: per (algorithm, env) settings layered over the plugins' defaults, before a
//! `--config` file and `--set` overrides. Their TOML lives in `assets/presets/<algo>/<env>.toml`.

macro_rules! preset {
    ($algo:literal, $env:literal) => {
        (
            $algo,
            $env,
            concat!("assets/presets/", $algo, "/", $env, ".toml"),
            include_str!(concat!("../assets/presets/", $algo, "/", $env, ".toml")),
        )
    };
}

/// `(algo, env, path, text)` of every built-in preset.
pub const PRESETS: &[(&str, &str, &str, &str)] = &[
    preset!("ppo", "cartpole"),
    preset!("ppo", "pendulum"),
    preset!("happo", "mpe-spread"),
    preset!("mappo", "mpe-spread"),
];

/// The preset for `algo` on `env`, if any: `(path, text)`.
#[must_use]
pub fn preset(algo: &str, env: &str) -> Option<(&'static str, &'static str)> {
    PRESETS
        .iter()
        .find(|p| p.0 == algo && p.1 == env)
        .map(|p| (p.2, p.3))
}

#[cfg(test)]
mod tests {
    /// Every preset parses and names only sections its algorithm and env use.
    #[test]
    fn presets_parse() {
        for (algo, _, path, text) in super::PRESETS {
            let t: toml::Table = text.parse().unwrap_or_else(|e| panic!("{path}: {e}"));
            assert!(
                t.keys().all(|k| k == "train" || k == "env" || k == algo),
                "{path}"
            );
        }
    }
}
