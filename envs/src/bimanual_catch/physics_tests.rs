//! Regression tests of the catch scene's multibody dynamics against a trajectory recorded with the
//! unpatched rapier 0.36.1 (tracker issue 10): the vendored rapier's tree-sparse mass matrix and
//! factorisation must reproduce what the original dense computation gave.
//!
//! The fixture `envs/tests/fixtures/torque_trajectory.txt` holds the 44 joint positions after each
//! of 150 env steps from the default pose (no reset noise, no object in play) under a fixed random
//! torque sequence. It was written once by
//! `ZOO_RECORD_FIXTURE=1 cargo test --release --workspace -- torque_trajectory` on the unpatched
//! engine (rapier3d 0.36.1 from crates.io), before any change to the physics. (Recording now
//! writes the vendored engine's dense reference path, which the first test shows to be identical.)
//!
//! That trajectory is chaotic: the fingers (links of 10–70 g under ±0.35 N·m) slam between their
//! velocity and position limits and the hands touch. Measured with the unpatched computation
//! itself, moving the initial pose by 1e-7 rad (a few ulp) moves the joints by more than 1e-4 rad
//! from step 48 on and by 4e-3 rad at step 54. So the tests ask (1) that the dense reference path
//! of the vendored engine reproduces the fixture bit for bit, and (2) that the tree-sparse path
//! stays within 1e-4 rad of it for at least as long as that 1e-7 rad perturbation of the original
//! does; the divergence profile after that horizon is printed.

use super::config::CatchConfig;
use super::env::BimanualCatch;
use super::sim::CATCHER_DOFS;
use rand::{Rng as _, SeedableRng};
use rapier3d::dynamics::{AugmentedMassFactor, JointAxesMask, JointAxis};
use rapier3d::na;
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

/// Joint positions after each env step (`STEPS` rows of 44), with the dense reference dynamics or
/// the tree-sparse ones, from the default pose moved by `perturb` rad (alternating signs).
fn trajectory(dense: bool, perturb: f32) -> Vec<[f32; CATCHER_DOFS]> {
    let mut cfg = CatchConfig::default();
    cfg.physics.dense_multibody_dynamics = dense;
    // The unpatched engine that recorded the fixture ran rapier's BVH optimizer and its full CCD
    // (the default then; since issue 33 the default is soft CCD, other physics of the object,
    // which plays no part here: no object is in play, but CCD also sweeps the fast robot links
    // against the table, and that changes the rounding).
    cfg.physics.bvh_optimization = true;
    cfg.physics.ccd = true;
    cfg.physics.soft_ccd = 0.0;
    trajectory_with(cfg, perturb)
}

/// [`trajectory`] under the scene config `cfg`.
fn trajectory_with(cfg: CatchConfig, perturb: f32) -> Vec<[f32; CATCHER_DOFS]> {
    let registry = Registry::from_parts(vec![], vec![], vec![]).unwrap();
    let mut e = BimanualCatch::new(&cfg, true, &registry).unwrap();
    let mut q0 = e.default_pose();
    for (k, q) in q0.iter_mut().enumerate() {
        *q += if k % 2 == 0 { perturb } else { -perturb };
    }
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

fn read_fixture() -> Vec<Vec<f32>> {
    let path = fixture_path();
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (record it with ZOO_RECORD_FIXTURE=1)",
            path.display()
        )
    });
    let rows: Vec<Vec<f32>> = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), STEPS, "fixture rows");
    assert!(
        rows.iter().all(|r| r.len() == CATCHER_DOFS),
        "fixture columns"
    );
    rows
}

/// Per step, the largest joint-position difference to the fixture, rad.
fn deviation(rows: &[[f32; CATCHER_DOFS]], fixture: &[Vec<f32>]) -> Vec<f32> {
    rows.iter()
        .zip(fixture)
        .map(|(a, b)| {
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f32::max)
        })
        .collect()
}

#[test]
fn torque_trajectory_dense_reference_reproduces_the_unpatched_engine() {
    let rows = trajectory(true, 0.0);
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
        let path = fixture_path();
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, text).unwrap();
        return;
    }
    let fixture = read_fixture();
    let dev = deviation(&rows, &fixture);
    let worst = dev.iter().copied().fold(0.0, f32::max);
    assert_eq!(
        worst, 0.0,
        "the dense reference path no longer reproduces the unpatched engine"
    );
    // The trajectory must actually move (a frozen robot would match a frozen fixture).
    let moved = rows[STEPS - 1]
        .iter()
        .zip(&rows[0])
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(
        moved > 0.3,
        "the torque sequence barely moved the robot ({moved} rad)"
    );
}

#[test]
fn torque_trajectory_tree_path_tracks_the_unpatched_engine() {
    let fixture = read_fixture();
    let tree = deviation(&trajectory(false, 0.0), &fixture);
    let perturbed = deviation(&trajectory(true, 1e-7), &fixture);
    let horizon = |d: &[f32]| d.iter().position(|&x| x > 1e-4).unwrap_or(STEPS);
    let (h_tree, h_pert) = (horizon(&tree), horizon(&perturbed));
    for t in (0..STEPS).step_by(10) {
        eprintln!(
            "step {t:3}: tree-sparse {:.2e} rad, original with 1e-7 rad initial offset {:.2e} rad",
            tree[t], perturbed[t]
        );
    }
    eprintln!(
        "within 1e-4 rad for {h_tree} steps (tree-sparse) vs {h_pert} (1e-7 rad perturbation of \
         the original); at step {h_pert} the tree path is {:.2e} rad off",
        tree[h_pert.min(STEPS - 1)]
    );
    assert!(
        h_pert >= 30,
        "the reference itself is unpredictable after {h_pert} steps"
    );
    assert!(
        h_tree >= h_pert,
        "the tree-sparse path leaves 1e-4 rad of the fixture at step {h_tree}, before a 1e-7 rad \
         perturbation of the original does (step {h_pert})"
    );
}

/// The non-default explicit Coriolis integration (`env.physics.semi_implicit_coriolis = false`)
/// takes effect, keeps the fixture's torque sequence finite (`trajectory_with` asserts it), and
/// integrates the same dynamics: one env step apart from the recording by far less than the motion
/// of that step, and in the recording's neighbourhood for the first steps.
#[test]
fn explicit_coriolis_option_integrates_the_same_dynamics() {
    let fixture = read_fixture();
    let mut cfg = CatchConfig::default();
    cfg.physics.semi_implicit_coriolis = false;
    // As the fixture was recorded (see `trajectory`).
    cfg.physics.bvh_optimization = true;
    cfg.physics.ccd = true;
    cfg.physics.soft_ccd = 0.0;
    let explicit = trajectory_with(cfg, 0.0);
    let dev = deviation(&explicit, &fixture);
    let tree = deviation(&trajectory(false, 0.0), &fixture);
    let start = BimanualCatch::new(
        &CatchConfig::default(),
        true,
        &Registry::from_parts(vec![], vec![], vec![]).unwrap(),
    )
    .unwrap()
    .default_pose();
    let first_motion = fixture[0]
        .iter()
        .zip(&start)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    for t in [0, 1, 2, 5, 10, 20, 50] {
        eprintln!(
            "step {t:3}: explicit {:.2e} rad, semi-implicit tree {:.2e} rad",
            dev[t], tree[t]
        );
    }
    eprintln!("first step moves {first_motion:.2e} rad");
    assert!(
        dev.iter().zip(&tree).any(|(a, b)| a != b),
        "the option changed nothing"
    );
    assert!(
        dev[0] < 1e-3 * first_motion.max(1e-3),
        "one step apart by {:.2e} rad for a motion of {first_motion:.2e} rad",
        dev[0]
    );
    // And in the recording's neighbourhood for the first 10 steps: within 5 % of how far the
    // joints have moved from the start, and 0.02 rad (measured: at most 2.9 % at step 6, 1.2e-2
    // rad by step 10; the margin is ~1.7x).
    for t in 1..=10 {
        let motion = fixture[t]
            .iter()
            .zip(&start)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(
            dev[t] < 0.05 * motion && dev[t] < 0.02,
            "step {t}: {:.2e} rad from the recording, motion {motion:.2e} rad",
            dev[t]
        );
    }
}

/// `‖a − b‖ / ‖b‖` (Frobenius).
fn rel(a: &na::DMatrix<f32>, b: &na::DMatrix<f32>) -> f32 {
    (a - b).norm() / b.norm()
}

#[test]
fn tree_sparse_dynamics_match_the_dense_computation_at_random_states() {
    let registry = Registry::from_parts(vec![], vec![], vec![]).unwrap();
    let mut e = BimanualCatch::new(&CatchConfig::default(), true, &registry).unwrap();
    let (lo, hi) = e.sim().position_limits();
    let vmax = e.sim().velocity_limits();
    let dt = 1.0 / 120.0;
    let mut rng = Rng::seed_from_u64(7);
    // Worst over all states: M, the semi-implicit matrix, the normwise backward error of the tree
    // solve against the dense M (and of the dense LU solve, for scale), the free accelerations.
    let mut worst = [0.0f32; 7];
    for _trial in 0..25 {
        let mut q = [0.0; CATCHER_DOFS];
        for (k, x) in q.iter_mut().enumerate() {
            // Arms over ±3.1 rad (their ±2π range wraps), fingers over their whole range.
            *x = rng.random_range(lo[k].max(-3.1)..hi[k].min(3.1));
        }
        e.sim_mut().reset(&q);
        // One world step computes the bodies' mass properties (rapier does it lazily); with zero
        // torque and velocity the robots stay at `q`.
        e.sim_mut().step(&[0.0; CATCHER_DOFS]);
        for idx in e.sim().robot_multibodies() {
            let world = e.sim_mut().world_mut();
            let mb = world.multibody_joints.get_multibody_mut(idx).unwrap();
            let n = mb.ndofs();
            assert_eq!(n, 22);
            for (k, v) in mb.generalized_velocity_mut().iter_mut().enumerate() {
                // Up to the velocity limits (arm DoFs come first in the multibody).
                let m = if k < 6 { vmax[0] } else { vmax[6] };
                *v = rng.random_range(-m..m);
            }
            let b = na::DVector::from_fn(n, |_, _| rng.random_range(-1.0f32..1.0));

            mb.set_dense_dynamics(true);
            mb.update_dynamics(dt, &mut world.bodies);
            assert!(matches!(
                mb.inv_augmented_mass(),
                AugmentedMassFactor::Lu(_)
            ));
            let (m_d, acc_d) = (mb.augmented_mass().clone(), mb.acc_augmented_mass().clone());
            let a_d = mb.generalized_acceleration().into_owned();
            let mut x_d = b.clone();
            mb.inv_augmented_mass().solve_mut(&mut x_d);

            mb.set_dense_dynamics(false);
            mb.update_dynamics(dt, &mut world.bodies);
            assert!(
                matches!(mb.inv_augmented_mass(), AugmentedMassFactor::TreeLdl(_)),
                "the tree-sparse path was not taken"
            );
            let (m_t, acc_t) = (mb.augmented_mass().clone(), mb.acc_augmented_mass().clone());
            let a_t = mb.generalized_acceleration().into_owned();
            let mut x_t = b.clone();
            mb.inv_augmented_mass().solve_mut(&mut x_t);

            // With a motor on every joint (as zoo's actuation sets them), the tree factor holds
            // M⁻¹ explicitly for the motor rows: its columns against the dense LU's.
            for l in 0..mb.num_links() {
                let link = mb.link_mut(l).unwrap();
                if link.joint.ndofs() == 1 {
                    link.joint
                        .data
                        .set_motor_velocity(JointAxis::AngX, 0.0, 1.0);
                }
            }
            mb.update_dynamics(dt, &mut world.bodies);
            let AugmentedMassFactor::TreeLdl(ldl) = mb.inv_augmented_mass() else {
                panic!("the tree-sparse path was not taken with motors");
            };
            assert!(ldl.has_inverse(), "22 motor rows did not form M⁻¹");
            let lu = na::LU::new(m_d.clone());
            let mut inv_col = vec![0.0f32; n];
            let (mut inv_backward, mut inv_forward) = (0.0f32, 0.0f32);
            for k in 0..n {
                ldl.inverse_column(k, &mut inv_col);
                let x = na::DVector::from_column_slice(&inv_col);
                let mut e_k = na::DVector::zeros(n);
                e_k[k] = 1.0;
                inv_backward =
                    inv_backward.max((&m_d * &x - &e_k).norm() / (m_d.norm() * x.norm() + 1.0));
                let mut x_lu = e_k.clone();
                lu.solve_mut(&mut x_lu);
                inv_forward = inv_forward.max((&x - &x_lu).norm() / x_lu.norm());
            }
            for l in 0..mb.num_links() {
                let link = mb.link_mut(l).unwrap();
                link.joint.data.motor_axes = JointAxesMask::empty();
            }

            let backward =
                |x: &na::DVector<f32>| (&m_d * x - &b).norm() / (m_d.norm() * x.norm() + b.norm());
            let errs = [
                rel(&m_t, &m_d),
                rel(&acc_t, &acc_d),
                backward(&x_t),
                backward(&x_d),
                (&a_t - &a_d).norm() / a_d.norm().max(1e-6),
                inv_backward,
                inv_forward,
            ];
            for (w, e) in worst.iter_mut().zip(errs) {
                *w = w.max(e);
            }
        }
    }
    eprintln!(
        "worst over 50 robot states: M {:.2e}, semi-implicit matrix {:.2e}, backward error of the \
         tree solve {:.2e} (dense LU {:.2e}), free accelerations {:.2e}; explicit M⁻¹ columns: \
         backward error {:.2e}, against the dense LU's {:.2e}",
        worst[0], worst[1], worst[2], worst[3], worst[4], worst[5], worst[6]
    );
    for (i, bound, what) in [
        (0, 1e-5, "mass matrix relative error"),
        (1, 1e-5, "semi-implicit matrix relative error"),
        (2, 1e-5, "backward error of the tree solve"),
        (4, 1e-3, "free accelerations differ by"),
        (5, 1e-5, "backward error of the explicit M⁻¹ columns"),
        (
            6,
            1e-3,
            "explicit M⁻¹ columns differ from the dense LU's by",
        ),
    ] {
        assert!(worst[i] <= bound, "{what} {:.2e}", worst[i]);
    }
}

/// Kinetic energy of the two robots' links, J.
fn robot_kinetic_energy(e: &BimanualCatch) -> f64 {
    let world = e.sim().world();
    let mut energy = 0.0f64;
    for idx in e.sim().robot_multibodies() {
        let mb = world.multibody_joints.get_multibody(idx).unwrap();
        for link in mb.links() {
            energy += f64::from(world.bodies[link.rigid_body_handle()].kinetic_energy());
        }
    }
    energy
}

/// The robots swinging freely for `seconds` from the default pose with random joint velocities
/// (up to half the limits, seed `seed`): zero torque, no contact (every robot collider in no collision group),
/// no joint limits, no gravity (MISSION §2: gravity is off on every robot link), rapier world
/// steps of 1/120 s. Energy is conserved by the equations of motion, so its change is the
/// integrator's. Returns the largest and the final relative change of the kinetic energy.
fn free_swing_energy_drift(
    semi_implicit_coriolis: bool,
    speed: f32,
    seconds: f32,
    seed: u64,
) -> (f64, f64) {
    let mut cfg = CatchConfig::default();
    cfg.physics.semi_implicit_coriolis = semi_implicit_coriolis;
    let registry = Registry::from_parts(vec![], vec![], vec![]).unwrap();
    let mut e = BimanualCatch::new(&cfg, true, &registry).unwrap();
    let q0 = e.default_pose();
    e.sim_mut().reset(&q0);
    e.sim_mut().step(&[0.0; CATCHER_DOFS]);
    let vmax = e.sim().velocity_limits();
    let colliders = e.sim().robot_colliders();
    let mut rng = Rng::seed_from_u64(seed);
    for idx in e.sim().robot_multibodies() {
        let world = e.sim_mut().world_mut();
        for &c in &colliders {
            world.colliders[c].set_collision_groups(rapier3d::geometry::InteractionGroups::none());
        }
        let mb = world.multibody_joints.get_multibody_mut(idx).unwrap();
        for l in 0..mb.num_links() {
            let data = &mut mb.link_mut(l).unwrap().joint.data;
            data.limit_axes = JointAxesMask::empty();
            data.motor_axes = JointAxesMask::empty();
        }
        for (k, v) in mb.generalized_velocity_mut().iter_mut().enumerate() {
            // Arm DoFs come first in the multibody.
            let m = speed * if k < 6 { vmax[0] } else { vmax[6] };
            *v = rng.random_range(-m..m);
        }
    }
    // The links' velocities follow the joints' after one world step.
    e.sim_mut().world_mut().step();
    let e0 = robot_kinetic_energy(&e);
    let mut worst = 0.0f64;
    let steps = (seconds * 120.0).round() as usize;
    let mut last = e0;
    for step in 0..steps {
        e.sim_mut().world_mut().step();
        last = robot_kinetic_energy(&e);
        if std::env::var("ZOO_DEBUG_ENERGY").is_ok() && step % 60 == 0 {
            eprintln!("{step}: {last:.6e} J");
        }
        if !last.is_finite() || last > 100.0 * e0 {
            eprintln!(
                "the free swing blew up at world step {step} (semi-implicit {semi_implicit_coriolis}; E0 {e0:.3e} J)"
            );
            return (f64::INFINITY, f64::INFINITY);
        }
        worst = worst.max((last - e0).abs() / e0);
    }
    (worst, (last - e0) / e0)
}

/// Why the robots' Coriolis forces stay semi-implicit by default (issue 33's condition for the
/// explicit form: "drifts no more in energy than the semi-implicit form"). Free swinging from 3
/// random states, 10 s: at a tenth of the velocity limits both forms hold the energy within a few
/// per cent (the explicit one gaining, the semi-implicit one losing); at half the limits the
/// semi-implicit form loses energy (it is dissipative) while the explicit one gains until the
/// motion blows up within seconds. A robot swinging freely must not speed up, so the explicit
/// form fails the condition and stays an option (`env.physics.semi_implicit_coriolis = false`).
#[test]
fn semi_implicit_coriolis_stays_the_default_because_the_explicit_form_gains_energy() {
    assert!(CatchConfig::default().physics.semi_implicit_coriolis);
    for (speed, seeds) in [(0.1f32, [1u64, 2, 3]), (0.5, [1, 2, 3])] {
        for seed in seeds {
            let (semi, semi_final) = free_swing_energy_drift(true, speed, 10.0, seed);
            let (expl, expl_final) = free_swing_energy_drift(false, speed, 10.0, seed);
            eprintln!(
                "speed {speed} x limits, seed {seed}: largest |dE|/E0 over 10 s: semi-implicit {semi:.3e} (final {semi_final:+.3e}), explicit {expl:.3e} (final {expl_final:+.3e})"
            );
            // The default never gains energy and never blows up.
            assert!(
                semi.is_finite() && semi_final <= 1e-3,
                "seed {seed}: semi-implicit {semi_final:+.3e}"
            );
            if speed >= 0.5 {
                assert!(
                    expl > semi,
                    "seed {seed}: the explicit form drifts {expl:.3e} <= semi-implicit {semi:.3e}: \
                     it may now meet issue 33's condition for becoming the default"
                );
            }
        }
    }
}
