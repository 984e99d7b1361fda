//! Rewards as lists of named, weighted terms.
//!
//! An env defines a context type `C` (what a reward can look at after a step) and a list of
//! [`RewardTerm<C>`]s. A [`RewardSet`] holds the enabled terms with weights from config
//! (`[env.rewards] hand_dist = 5.0`), evaluates the weighted sum and keeps each term's weighted
//! contribution for logging, so the logged terms always add up to the reward.

use crate::config::ConfigError;
use dyn_clone::DynClone;
use std::collections::BTreeMap;

/// One named reward term: a function of an env's per-step context.
pub trait RewardTerm<C: ?Sized>: Send + Sync + DynClone {
    /// Term name (the key of its weight in config and of its column in the logs).
    fn name(&self) -> &str;
    /// The unweighted value of the term for this step.
    fn value(&self, ctx: &C) -> f32;
}

dyn_clone::clone_trait_object!(<C: ?Sized> RewardTerm<C>);

/// A term defined by a name and a plain function; the usual way to write a term.
pub struct FnTerm<C: ?Sized> {
    name: &'static str,
    f: fn(&C) -> f32,
}

impl<C: ?Sized> FnTerm<C> {
    /// A term named `name` computing `f`.
    #[must_use]
    pub fn new(name: &'static str, f: fn(&C) -> f32) -> Self {
        Self { name, f }
    }
}

impl<C: ?Sized> Clone for FnTerm<C> {
    fn clone(&self) -> Self {
        Self {
            name: self.name,
            f: self.f,
        }
    }
}

impl<C: ?Sized + 'static> RewardTerm<C> for FnTerm<C> {
    fn name(&self) -> &str {
        self.name
    }
    fn value(&self, ctx: &C) -> f32 {
        (self.f)(ctx)
    }
}

/// The enabled reward terms of an env with their weights.
#[derive(Clone)]
pub struct RewardSet<C: ?Sized> {
    terms: Vec<Box<dyn RewardTerm<C>>>,
    weights: Vec<f32>,
    values: Vec<f32>,
}

impl<C: ?Sized + 'static> RewardSet<C> {
    /// Builds the set from the available terms and the weights of a config table.
    ///
    /// Every available term is kept (so the log layout does not depend on the weights); a weight of
    /// zero disables a term's contribution. A weight naming no available term is an error listing
    /// the valid names; so is a non-finite weight.
    pub fn from_weights(
        available: Vec<Box<dyn RewardTerm<C>>>,
        weights: &BTreeMap<String, f64>,
        config_path: &str,
    ) -> Result<Self, ConfigError> {
        let names: Vec<String> = available.iter().map(|t| t.name().to_string()).collect();
        for (key, w) in weights {
            if !names.contains(key) {
                return Err(ConfigError::UnknownKey {
                    key: format!("{config_path}.{key}"),
                    valid: names,
                });
            }
            if !w.is_finite() {
                return Err(ConfigError::Invalid {
                    key: format!("{config_path}.{key}"),
                    reason: format!("a reward weight must be finite, got {w}"),
                });
            }
        }
        let weights: Vec<f32> = available
            .iter()
            .map(|t| weights.get(t.name()).copied().unwrap_or(0.0) as f32)
            .collect();
        let n = available.len();
        Ok(Self {
            terms: available,
            weights,
            values: vec![0.0; n],
        })
    }

    /// Term names, in log order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.terms.iter().map(|t| t.name())
    }

    /// Number of terms.
    #[must_use]
    pub fn len(&self) -> usize {
        self.terms.len()
    }

    /// Whether the set has no terms.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.terms.is_empty()
    }

    /// The weight of each term, in log order.
    #[must_use]
    pub fn weights(&self) -> &[f32] {
        &self.weights
    }

    /// Evaluates every term on `ctx`, stores the weighted contributions and returns their sum.
    pub fn evaluate(&mut self, ctx: &C) -> f32 {
        let mut total = 0.0;
        for ((term, w), v) in self
            .terms
            .iter()
            .zip(&self.weights)
            .zip(self.values.iter_mut())
        {
            *v = if *w == 0.0 { 0.0 } else { w * term.value(ctx) };
            total += *v;
        }
        total
    }

    /// The weighted contribution of each term at the last [`RewardSet::evaluate`].
    #[must_use]
    pub fn values(&self) -> &[f32] {
        &self.values
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Ctx {
        a: f32,
        b: f32,
    }

    fn set(weights: &[(&str, f64)]) -> Result<RewardSet<Ctx>, ConfigError> {
        let terms: Vec<Box<dyn RewardTerm<Ctx>>> = vec![
            Box::new(FnTerm::new("a", |c: &Ctx| c.a)),
            Box::new(FnTerm::new("b", |c: &Ctx| c.b)),
        ];
        let w = weights.iter().map(|(k, v)| (k.to_string(), *v)).collect();
        RewardSet::from_weights(terms, &w, "env.rewards")
    }

    #[test]
    fn weighted_sum_and_breakdown() {
        let mut s = set(&[("a", 2.0), ("b", -0.5)]).unwrap();
        let r = s.evaluate(&Ctx { a: 1.0, b: 4.0 });
        assert_eq!(r, 0.0);
        assert_eq!(s.values(), &[2.0, -2.0]);
        assert_eq!(s.names().collect::<Vec<_>>(), vec!["a", "b"]);
    }

    #[test]
    fn unknown_term_is_an_error_listing_valid_ones() {
        let err = set(&[("c", 1.0)]).err().unwrap().to_string();
        assert!(err.contains("env.rewards.c"), "{err}");
        assert!(err.contains("a, b"), "{err}");
    }
}
