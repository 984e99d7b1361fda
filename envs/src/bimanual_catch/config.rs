//! The `[env]` section of `bimanual-catch` and `bimanual-catch-sa`.

use super::sim::PhysicsConfig;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use zoo_core::ConfigError;

/// The 15 object names in slot order (the default enabled set).
pub const OBJECT_NAMES: [&str; 15] = [
    "gymball",
    "bowling_ball",
    "cube",
    "board",
    "kettle",
    "bottle",
    "cup",
    "bucket",
    "pen",
    "pot",
    "scissors",
    "banana",
    "meat_can",
    "mug",
    "brick",
];

/// The env's configuration. Every default is MISSION's value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CatchConfig {
    /// Episode limit in steps of 1/60 s (truncation).
    pub max_episode_steps: usize,
    /// The enabled objects (names from `objects.toml`); each episode draws one uniformly.
    pub objects: Vec<String>,
    /// Object masses: `reference` (MISSION §6's) or `realistic`.
    pub masses: String,
    /// Throws: `adversarial` (the thrower's Δv, Δω are added; the env's first throw is uniform) or
    /// `uniform`.
    pub throw: String,
    /// Noise scale ns of the uniform throw (evaluation also uses 1.2 and 1.5).
    pub noise_scale: f64,
    /// alpha of `r_total = alpha·r_catch + (1 − alpha)·r_throw` (alpha0 when decaying); in [0, 1].
    pub alpha: f64,
    /// Final alpha of the linear decay; in [0, 1].
    pub alpha_final: f64,
    /// Training iterations E of the decay `alpha0 − (alpha0 − alpha_f)·min(e, E)/E`; 0 = fixed alpha.
    pub alpha_decay_iterations: u64,
    /// Terminate when the object is more than this above the table top, m (multi-agent only).
    pub max_height: f64,
    /// Append joint velocities (44) and the 15 objects' linear and angular velocities (15 x 6) to
    /// every observation and the state (a documented deviation: the reference has none).
    pub obs_velocities: bool,
    /// Append the thrown object's own block (position 3, orientation 4, object − left grip site 3,
    /// object − right grip site 3; the same values as its slot) to every observation and the
    /// state, after the velocities: one set of input channels whichever object is thrown, where
    /// the task's layout gives each object its own. A documented deviation (the reference's
    /// observation has only the per-object slots), for diagnostics; never used by a preset.
    pub obs_active_object: bool,
    /// Left robot URDF; empty = zoo's built-in `assets/urdf/ur3_allegro_left.urdf`.
    pub urdf_left: String,
    /// Right robot URDF; empty = the built-in one.
    pub urdf_right: String,
    /// Objects file; empty = the built-in `assets/objects.toml`.
    pub objects_file: String,
    /// Solver settings.
    pub physics: PhysicsConfig,
    /// Catcher reward-term weights (r_catch).
    pub rewards: BTreeMap<String, f64>,
    /// Thrower reward-term weights (r_throw; multi-agent only).
    pub thrower_rewards: BTreeMap<String, f64>,
}

impl Default for CatchConfig {
    fn default() -> Self {
        Self {
            max_episode_steps: 150,
            objects: OBJECT_NAMES.iter().map(|s| (*s).to_string()).collect(),
            masses: "reference".into(),
            throw: "adversarial".into(),
            noise_scale: 1.0,
            alpha: 0.7,
            alpha_final: 0.7,
            alpha_decay_iterations: 0,
            max_height: 3.0,
            obs_velocities: false,
            obs_active_object: false,
            urdf_left: String::new(),
            urdf_right: String::new(),
            objects_file: String::new(),
            physics: PhysicsConfig::default(),
            rewards: BTreeMap::from([
                ("hand_dist".to_string(), 5.0),
                ("goal".to_string(), 1.0),
                ("finger_contact".to_string(), 0.5),
                ("arm_contact".to_string(), -0.5),
                ("catcher_action".to_string(), -0.001),
            ]),
            thrower_rewards: BTreeMap::from([
                ("object_velocity".to_string(), 0.8),
                ("thrower_action".to_string(), 0.2),
            ]),
        }
    }
}

/// Keys of the `[env]` section that only the two-agent env has.
pub const MULTI_AGENT_KEYS: [&str; 5] = [
    "alpha",
    "alpha_final",
    "alpha_decay_iterations",
    "max_height",
    "thrower_rewards",
];

impl CatchConfig {
    /// The single-agent defaults: uniform throws.
    #[must_use]
    pub fn single_agent() -> Self {
        Self {
            throw: "uniform".into(),
            ..Self::default()
        }
    }

    /// Checks the values (names are checked against the objects file when the env is built).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let invalid = |key: &str, reason: String| ConfigError::Invalid {
            key: format!("env.{key}"),
            reason,
        };
        for (key, v) in [("alpha", self.alpha), ("alpha_final", self.alpha_final)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(invalid(key, format!("must be in [0, 1], got {v}")));
            }
        }
        if self.max_episode_steps == 0 {
            return Err(invalid("max_episode_steps", "must be at least 1".into()));
        }
        if !self.noise_scale.is_finite() || self.noise_scale < 0.0 {
            return Err(invalid(
                "noise_scale",
                format!("must be a finite number >= 0, got {}", self.noise_scale),
            ));
        }
        if !self.max_height.is_finite() || self.max_height <= 0.0 {
            return Err(invalid(
                "max_height",
                format!("must be a positive number, got {}", self.max_height),
            ));
        }
        if !matches!(self.masses.as_str(), "reference" | "realistic") {
            return Err(invalid(
                "masses",
                format!(
                    "expected \"reference\" or \"realistic\", got \"{}\"",
                    self.masses
                ),
            ));
        }
        if !matches!(self.throw.as_str(), "adversarial" | "uniform") {
            return Err(invalid(
                "throw",
                format!(
                    "expected \"adversarial\" or \"uniform\", got \"{}\"",
                    self.throw
                ),
            ));
        }
        if self.objects.is_empty() {
            return Err(invalid(
                "objects",
                "at least one object must be enabled".into(),
            ));
        }
        let p = &self.physics;
        if p.substeps == 0 || p.pgs_iterations == 0 {
            return Err(invalid(
                "physics",
                "substeps and pgs_iterations must be at least 1".into(),
            ));
        }
        if !p.prediction_distance.is_finite() || p.prediction_distance < 0.0 {
            return Err(invalid(
                "physics.prediction_distance",
                "must be a finite number >= 0".into(),
            ));
        }
        if !p.soft_ccd.is_finite() || p.soft_ccd < 0.0 {
            return Err(invalid(
                "physics.soft_ccd",
                "must be a finite distance >= 0 m (0 turns soft CCD off)".into(),
            ));
        }
        if !p.friction.is_finite() || p.friction < 0.0 {
            return Err(invalid(
                "physics.friction",
                "must be a finite number >= 0".into(),
            ));
        }
        Ok(())
    }

    /// alpha at training iteration `e`.
    #[must_use]
    pub fn alpha_at(&self, e: u64) -> f32 {
        if self.alpha_decay_iterations == 0 {
            return self.alpha as f32;
        }
        let frac = e.min(self.alpha_decay_iterations) as f64 / self.alpha_decay_iterations as f64;
        (self.alpha - (self.alpha - self.alpha_final) * frac) as f32
    }
}
