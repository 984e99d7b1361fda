//! Seeds: every random stream in zoo derives from one root seed.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The random generator used throughout zoo (seedable, serialisable, portable).
pub type Rng = ChaCha8Rng;

/// SplitMix64 finaliser: a well-mixed 64-bit value from any 64-bit input.
#[must_use]
pub fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Derives the seed of sub-stream `stream`, index `index` from a root seed.
///
/// Streams keep different consumers apart (envs, network init, action sampling, shuffling).
#[must_use]
pub fn derive_seed(root: u64, stream: &str, index: u64) -> u64 {
    let mut h = splitmix64(root);
    for b in stream.bytes() {
        h = splitmix64(h ^ u64::from(b));
    }
    splitmix64(h ^ index.wrapping_mul(0xA24B_AED4_963E_E407))
}

/// A generator for sub-stream `stream`, index `index` of `root`.
#[must_use]
pub fn rng_for(root: u64, stream: &str, index: u64) -> Rng {
    Rng::seed_from_u64(derive_seed(root, stream, index))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_and_repeat() {
        assert_eq!(derive_seed(1, "env", 0), derive_seed(1, "env", 0));
        assert_ne!(derive_seed(1, "env", 0), derive_seed(1, "env", 1));
        assert_ne!(derive_seed(1, "env", 0), derive_seed(1, "init", 0));
        assert_ne!(derive_seed(1, "env", 0), derive_seed(2, "env", 0));
    }
}
