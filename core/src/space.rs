//! Observation and action spaces.

use serde::{Deserialize, Serialize};

/// A space of observations or actions, as in Gymnasium.
///
/// Values always travel as flat `f32` slices: a `Box` of `n` dimensions is `n` floats, a
/// `Discrete(n)` value is one float holding the integer index.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Space {
    /// A box in R^n with per-dimension bounds (which may be infinite).
    Box {
        /// Lower bound per dimension.
        low: Vec<f32>,
        /// Upper bound per dimension.
        high: Vec<f32>,
    },
    /// `n` choices `0..n`.
    Discrete(usize),
}

impl Space {
    /// A box of `dim` dimensions, each bounded by `[low, high]`.
    #[must_use]
    pub fn uniform_box(dim: usize, low: f32, high: f32) -> Self {
        Space::Box {
            low: vec![low; dim],
            high: vec![high; dim],
        }
    }

    /// An unbounded box of `dim` dimensions.
    #[must_use]
    pub fn unbounded(dim: usize) -> Self {
        Self::uniform_box(dim, f32::NEG_INFINITY, f32::INFINITY)
    }

    /// Number of floats a value of this space occupies in a flat buffer.
    #[must_use]
    pub fn flat_dim(&self) -> usize {
        match self {
            Space::Box { low, .. } => low.len(),
            Space::Discrete(_) => 1,
        }
    }

    /// Number of network outputs a policy over this space needs (mean per dimension, or logits).
    #[must_use]
    pub fn param_dim(&self) -> usize {
        match self {
            Space::Box { low, .. } => low.len(),
            Space::Discrete(n) => *n,
        }
    }

    /// Whether this is a discrete space.
    #[must_use]
    pub fn is_discrete(&self) -> bool {
        matches!(self, Space::Discrete(_))
    }

    /// Whether `value` (a flat slice) lies in the space.
    #[must_use]
    pub fn contains(&self, value: &[f32]) -> bool {
        match self {
            Space::Box { low, high } => {
                value.len() == low.len()
                    && value
                        .iter()
                        .zip(low.iter().zip(high))
                        .all(|(v, (l, h))| *v >= *l && *v <= *h)
            }
            Space::Discrete(n) => {
                value.len() == 1
                    && value[0] >= 0.0
                    && value[0].fract() == 0.0
                    && (value[0] as usize) < *n
            }
        }
    }

    /// A one-line description, e.g. `Box(4)` or `Discrete(2)`.
    #[must_use]
    pub fn describe(&self) -> String {
        match self {
            Space::Box { low, high } => {
                let lo = low.iter().cloned().fold(f32::INFINITY, f32::min);
                let hi = high.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
                format!("Box({}) in [{lo}, {hi}]", low.len())
            }
            Space::Discrete(n) => format!("Discrete({n})"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dims_and_contains() {
        let b = Space::uniform_box(3, -1.0, 1.0);
        assert_eq!(b.flat_dim(), 3);
        assert!(b.contains(&[0.0, 1.0, -1.0]));
        assert!(!b.contains(&[0.0, 1.1, -1.0]));
        let d = Space::Discrete(2);
        assert_eq!(d.flat_dim(), 1);
        assert_eq!(d.param_dim(), 2);
        assert!(d.contains(&[1.0]));
        assert!(!d.contains(&[2.0]));
        assert!(!d.contains(&[0.5]));
    }
}
