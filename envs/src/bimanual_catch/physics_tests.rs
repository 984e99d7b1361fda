//! Regression tests of the catch scene's multibody dynamics against a trajectory recorded with the
//! unpatched rapier 0.36.1 (tracker issue 10): the vendored rapier's tree-sparse mass matrix and
//! factorisation must reproduce what the original dense computation gave.
//!
//! The fixture `envs/tests/fixtures/torque_trajectory.txt` holds the 44 joint positions after each
//! of 150 env steps from the default pose (no reset noise, no object in play) under a fixed random
//! torque sequence. It was written once by
//! `ZOO_RECORD_FIXTURE=1 cargo test --release --workspace -- torque_trajectory` on the unpatched
//! engine, before any change to the physics.

use super::config::CatchConfig;
use super::env::BimanualCatch;
use super::sim::CATCHER_DOFS;
use rand::{Rng as _, SeedableRng};
use std::path::PathBuf;
use zoo_core::Registry;
use zoo_core::rng::Rng;

/// Env steps in the fixture.
const STEPS: usize = 150;

fn fixture_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/torque_trajectory.txt")
}

/// The torque of step `t` (N·m, catcher order): uniform in ±0.5 × the effort limit, from a fixed
/// seed, so that the arms sweep a good part of their workspace in 2.5 s.
fn torques(rng: &mut Rng, efforts: &[f32; CATCHER_DOFS]) -> [f32; CATCHER_DOFS] {
    let mut t = [0.0; CATCHER_DOFS];
    for (x, e) in t.iter_mut().zip(efforts) {
        *x = 0.5 * e * rng.random_range(-1.0f32..1.0);
    }
    t
}

/// Joint positions after each env step (`STEPS` rows of 44).
fn trajectory() -> Vec<[f32; CATCHER_DOFS]> {
    let registry = Registry::from_parts(vec![], vec![], vec![]).unwrap();
    let mut e = BimanualCatch::new(&CatchConfig::default(), true, &registry).unwrap();
    let q0 = e.default_pose();
    e.sim_mut().reset(&q0);
    let efforts = e.sim().efforts();
    let mut rng = Rng::seed_from_u64(20261216);
    let mut rows = Vec::with_capacity(STEPS);
    for _ in 0..STEPS {
        let tau = torques(&mut rng, &efforts);
        e.sim_mut().step(&tau);
        e.refresh();
        assert!(!e.sim().is_unstable(), "the fixture trajectory blew up");
        rows.push(e.scene().q);
    }
    rows
}

#[test]
fn torque_trajectory_matches_the_unpatched_engine() {
    let rows = trajectory();
    let path = fixture_path();
    if std::env::var_os("ZOO_RECORD_FIXTURE").is_some() {
        let mut text = String::from(
            "# joint positions (rad, catcher order) after each of 150 env steps under a fixed random\n\
             # torque sequence; recorded with unpatched rapier3d 0.36.1 (see physics_tests.rs)\n",
        );
        for r in &rows {
            let line: Vec<String> = r.iter().map(|v| format!("{v:e}")).collect();
            text.push_str(&line.join(" "));
            text.push('\n');
        }
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, text).unwrap();
        return;
    }
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (record it with ZOO_RECORD_FIXTURE=1)", path.display()));
    let expected: Vec<Vec<f32>> = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(expected.len(), STEPS, "fixture rows");
    let mut worst = (0.0f32, 0, 0);
    for (t, (got, want)) in rows.iter().zip(&expected).enumerate() {
        assert_eq!(want.len(), CATCHER_DOFS, "fixture row {t}");
        for (k, (a, b)) in got.iter().zip(want).enumerate() {
            let d = (a - b).abs();
            if d > worst.0 {
                worst = (d, t, k);
            }
        }
    }
    eprintln!(
        "largest joint-position difference {:.3e} rad (step {}, joint {})",
        worst.0, worst.1, worst.2
    );
    assert!(
        worst.0 <= 1e-4,
        "joint {} at step {} differs by {:.3e} rad from the unpatched engine",
        worst.2,
        worst.1,
        worst.0
    );
    // The trajectory must actually move (a frozen robot would match a frozen fixture).
    let moved = rows[STEPS - 1]
        .iter()
        .zip(&rows[0])
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(moved > 0.3, "the torque sequence barely moved the robot ({moved} rad)");
}
