//! Correctness tests of the bimanual catch (tracker issue 3, item 4). Run in release.

use super::config::CatchConfig;
use super::env::{BimanualCatch, GOAL};
use super::obs::layout;
use super::sim::{CATCHER_DOFS, GRAVITY, ROBOT_DOFS, TABLE_TOP, staging_position};
use crate::physics::{RobotOptions, load_robot};
use rand::{Rng as _, SeedableRng};
use rapier3d::prelude::PhysicsWorld;
use std::path::Path;
use zoo_core::env::{Done, EnvOut};
use zoo_core::rng::Rng;
use zoo_core::{MultiAgentEnv, Registry, ZooError};

fn registry() -> Registry {
    Registry::from_parts(vec![], vec![], vec![]).unwrap()
}

fn env_with(cfg: CatchConfig, ma: bool) -> BimanualCatch {
    BimanualCatch::new(&cfg, ma, &registry()).unwrap()
}

fn env(ma: bool) -> BimanualCatch {
    env_with(
        if ma {
            CatchConfig::default()
        } else {
            CatchConfig::single_agent()
        },
        ma,
    )
}

/// Output buffers of one env (shared with the sibling test modules).
pub(super) struct Bufs {
    pub(super) obs: Vec<f32>,
    pub(super) state: Vec<f32>,
    pub(super) rew: Vec<f32>,
    pub(super) info: Vec<f32>,
}

impl Bufs {
    pub(super) fn new(e: &BimanualCatch) -> Self {
        let s = e.spec();
        Self {
            obs: vec![0.0; s.total_obs_dim()],
            state: vec![0.0; s.state.flat_dim()],
            rew: vec![0.0; s.num_agents()],
            info: vec![0.0; s.info.len()],
        }
    }
    pub(super) fn out(&mut self) -> EnvOut<'_> {
        EnvOut {
            obs: &mut self.obs,
            state: &mut self.state,
            rewards: &mut self.rew,
            info: &mut self.info,
        }
    }

    /// The info scalar called `name` of the last step.
    pub(super) fn info(&self, e: &BimanualCatch, name: &str) -> f32 {
        info(e, self, name)
    }
}

fn info(e: &BimanualCatch, b: &Bufs, name: &str) -> f32 {
    let i = e
        .spec()
        .info
        .iter()
        .position(|s| s.name == name)
        .unwrap_or_else(|| panic!("no info {name}"));
    b.info[i]
}

fn near(a: [f32; 3], b: [f32; 3], tol: f32) -> bool {
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= tol)
}

/// Puts the robots exactly at the default pose (no noise) and parks the object far away at rest.
fn hold_default(e: &mut BimanualCatch) {
    let q = e.default_pose();
    e.sim_mut().reset(&q);
    e.refresh();
}

#[test]
fn forward_kinematics_at_zero_matches_mission() {
    let mut world = PhysicsWorld::new();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/urdf/ur3_allegro_left.urdf");
    let mut robot = load_robot(&mut world, &path, &RobotOptions::default()).unwrap();
    let n = robot.num_joints();
    let mut q = vec![0.0; n];
    // Fingers at 0 where allowed (the thumb's joint_12 is clamped to 0.263 by its limit).
    robot.set_joint_state(&mut world, &q, &vec![0.0; n]);
    robot.joint_positions(&world, &mut q);
    let t = robot
        .frame_pose(&world, "left_wrist_3_link")
        .unwrap()
        .translation;
    assert!(
        near([t.x, t.y, t.z], [0.45690, 0.19425, 0.06655], 1e-4),
        "tool0 at q=0: {t:?}"
    );
    assert_eq!(n, ROBOT_DOFS);
}

#[test]
fn default_pose_puts_grip_sites_where_the_chain_says() {
    let mut e = env(true);
    hold_default(&mut e);
    let s = e.scene();
    assert!(
        near(s.grip_pos[0], [-0.0673, 0.3626, 1.3288], 2e-4),
        "left grip {:?}",
        s.grip_pos[0]
    );
    assert!(
        near(s.grip_pos[1], [-0.0851, -0.3524, 1.2743], 2e-4),
        "right grip {:?}",
        s.grip_pos[1]
    );
    // The thumb rotation joint is clamped into its limit.
    assert!((s.q[18] - 0.263).abs() < 1e-6 && (s.q[ROBOT_DOFS + 18] - 0.263).abs() < 1e-6);
}

#[test]
fn zero_torque_robot_stays_still() {
    let mut e = env(true);
    hold_default(&mut e);
    let q0 = e.scene().q;
    for _ in 0..120 {
        e.sim_mut().step(&[0.0; CATCHER_DOFS]);
    }
    e.refresh();
    let drift = e
        .scene()
        .q
        .iter()
        .zip(&q0)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(drift < 1e-4, "zero-torque drift {drift} rad over 2 s");
}

#[test]
fn positive_torque_moves_joint_positively_and_limits_hold() {
    let mut e = env(true);
    let (lo, hi) = e.sim().position_limits();
    let vmax = e.sim().velocity_limits();
    // Left index flexion (joint_1, catcher index 7), left elbow (2), right wrist_3 (27).
    for (i, tau) in [(7usize, 0.7f32), (2, 10.0), (27, 6.0)] {
        hold_default(&mut e);
        let q0 = e.scene().q[i];
        let mut t = [0.0; CATCHER_DOFS];
        t[i] = tau;
        e.sim_mut().step(&t);
        e.refresh();
        assert!(
            e.scene().q[i] > q0 && e.scene().qd[i] > 0.0,
            "joint {i} did not move positively"
        );
        for _ in 0..240 {
            e.sim_mut().step(&t);
            e.refresh();
            let s = e.scene();
            // Limits are hard: a joint that ends a substep past one is projected back onto it.
            assert!(
                s.q[i] <= hi[i] + 1e-5 && s.q[i] >= lo[i] - 1e-5,
                "joint {i} past its limits: {}",
                s.q[i]
            );
            for (k, (v, m)) in s.qd.iter().zip(&vmax).enumerate() {
                assert!(v.abs() <= m * (1.0 + 1e-5), "joint {k} at {v} rad/s > {m}");
            }
        }
        if i == 7 {
            assert!(
                (e.scene().q[i] - hi[i]).abs() < 5e-3,
                "finger should end at its upper limit"
            );
        }
    }
}

#[test]
fn velocity_limits_hold_under_random_actions() {
    let mut e = env(true);
    let mut b = Bufs::new(&e);
    let vmax = e.sim().velocity_limits();
    let mut rng = Rng::seed_from_u64(9);
    e.reset(Some(1), b.out());
    let mut act = vec![0.0; 50];
    let mut at_limit = 0;
    for _ in 0..600 {
        act.iter_mut()
            .for_each(|a| *a = rng.random_range(-1.0..1.0));
        if e.step(&act, b.out()).any() {
            e.reset(None, b.out());
        }
        for (k, (v, m)) in e.scene().qd.iter().zip(&vmax).enumerate() {
            assert!(v.abs() <= m * (1.0 + 1e-5), "joint {k}: {v} rad/s");
            at_limit += usize::from(v.abs() > 0.99 * m);
        }
    }
    assert!(
        at_limit > 0,
        "random full torques should reach some velocity limit"
    );
}

#[test]
fn thrown_object_follows_the_ballistic_path() {
    let mut e = env(true);
    hold_default(&mut e);
    let (p0, v0) = ([0.58f32, 0.0, 1.5], [-0.5f32, 0.3, 2.0]);
    e.sim_mut()
        .activate_object(2, p0, [0.0, 0.0, 0.0, 1.0], v0, [1.0, 2.0, 3.0]);
    for n in 1..=18 {
        e.sim_mut().step(&[0.0; CATCHER_DOFS]);
        e.refresh();
        let t = n as f32 / 60.0;
        let want = [
            p0[0] + v0[0] * t,
            p0[1] + v0[1] * t,
            p0[2] + v0[2] * t - 0.5 * GRAVITY * t * t,
        ];
        let got = e.scene().obj_pos[2];
        assert!(
            near(got, want, 1e-3),
            "t = {t}: {got:?} vs ballistic {want:?}"
        );
    }
}

#[test]
fn fingertip_pressed_on_object_registers_contact() {
    let mut e = env(true);
    hold_default(&mut e);
    assert_eq!(e.scene().tip_contacts, [0, 0]);
    // Press the cube's face 2 mm into the left index fingertip (sphere r 0.012), from above.
    let tip = e.sim().link_position("left_link_3_tip").unwrap();
    let c = [tip[0], tip[1], tip[2] + 0.012 + 0.025 - 0.002];
    e.sim_mut()
        .activate_object(2, c, [0.0, 0.0, 0.0, 1.0], [0.0; 3], [0.0; 3]);
    e.sim_mut().step(&[0.0; CATCHER_DOFS]);
    e.refresh();
    assert!(
        e.scene().tip_contacts[0] >= 1,
        "tip contacts {:?}",
        e.scene().tip_contacts
    );
    assert_eq!(e.scene().tip_contacts[1], 0);
    // The partner is the object: the diagnostic split counts the same fingertips.
    assert_eq!(e.scene().tip_object_contacts, e.scene().tip_contacts);
}

#[test]
fn fingertips_touching_the_other_robot_are_not_object_contacts() {
    let mut e = env(true);
    let mut b = Bufs::new(&e);
    e.reset(Some(2), b.out());
    // Swing the left arm, held horizontal, around its base into the right robot, with the cube in
    // the air far from both hands, until a left fingertip touches something.
    let mut found = false;
    for k in 0..64 {
        let q = left_arm_swung(&e, k);
        e.sim_mut().reset(&q);
        e.sim_mut()
            .activate_object(2, [0.6, 0.0, 1.8], [0.0, 0.0, 0.0, 1.0], [0.0; 3], [0.0; 3]);
        e.sim_mut().step(&[0.0; CATCHER_DOFS]);
        e.refresh();
        let s = e.scene();
        assert_eq!(
            s.tip_object_contacts,
            [0, 0],
            "pose {k}: {:?}",
            s.tip_contacts
        );
        if s.tip_contacts[0] > 0 {
            found = true;
            break;
        }
    }
    assert!(found, "no pose put a left fingertip on anything");
}

/// The default pose with the left arm held horizontal and turned about its base to step `k` of
/// 64 (0.1 rad apart, from -π): the sweep that brings it into the right robot.
fn left_arm_swung(e: &BimanualCatch, k: usize) -> [f32; CATCHER_DOFS] {
    let mut q = e.default_pose();
    q[0] = -std::f32::consts::PI + k as f32 * 0.1;
    q[1] = 0.0;
    q[2] = 0.0;
    q
}

#[test]
fn arm_arm_contact_registers() {
    let mut e = env(true);
    hold_default(&mut e);
    e.sim_mut().step(&[0.0; CATCHER_DOFS]);
    e.refresh();
    assert_eq!(
        e.scene().arm_contacts,
        [0, 0],
        "the default pose touches nothing"
    );
    // Swing the left arm, held horizontal, around its base until it hits the right robot.
    let mut found = false;
    for k in 0..64 {
        let q = left_arm_swung(&e, k);
        e.sim_mut().reset(&q);
        e.sim_mut().step(&[0.0; CATCHER_DOFS]);
        e.refresh();
        if e.scene().arm_contacts[0] > 0 && e.scene().arm_contacts[1] > 0 {
            found = true;
            break;
        }
    }
    assert!(found, "no arm-arm contact found");
}

#[test]
fn dropped_object_terminates_at_its_failure_height() {
    let mut e = env(true);
    let mut b = Bufs::new(&e);
    e.reset(Some(2), b.out());
    // Past the table's +x edge (0.4025), so the cube falls freely past its failure height.
    let threshold = e.failure_height(2);
    hold_default(&mut e);
    e.sim_mut().activate_object(
        2,
        [0.6, 0.0, TABLE_TOP + 0.2],
        [0.0, 0.0, 0.0, 1.0],
        [0.0; 3],
        [0.0; 3],
    );
    force_object(&mut e, 2);
    let mut prev = 0.2;
    for _ in 0..60 {
        let d: Done = e.step(&[0.0; 50], b.out());
        let h = e.scene().obj_pos[2][2] - TABLE_TOP;
        if d.terminated {
            assert!(
                h < threshold && prev >= threshold,
                "terminated at h = {h}, previous {prev}, threshold {threshold}"
            );
            assert_eq!(info(&e, &b, "success"), 0.0);
            return;
        }
        assert!(
            h >= threshold,
            "h = {h} below {threshold} without termination"
        );
        prev = h;
    }
    panic!("the dropped cube never terminated the episode");
}

/// Makes `slot` the episode's object and drops any pending throw (test helper).
fn force_object(e: &mut BimanualCatch, slot: usize) {
    e.force_episode_object(slot);
}

#[test]
fn observation_slots_carry_the_right_values() {
    let mut e = env(true);
    let mut b = Bufs::new(&e);
    e.reset(Some(5), b.out());
    let s = e.scene().clone();
    let o = &b.obs;
    assert_eq!(o.len(), 253 + 254);
    assert_eq!(&o[layout::LEFT_ARM_Q..layout::LEFT_ARM_Q + 6], &s.q[0..6]);
    assert_eq!(
        &o[layout::RIGHT_ARM_Q..layout::RIGHT_ARM_Q + 6],
        &s.q[22..28]
    );
    assert_eq!(
        &o[layout::LEFT_FINGER_Q..layout::LEFT_FINGER_Q + 16],
        &s.q[6..22]
    );
    assert_eq!(
        &o[layout::RIGHT_FINGER_Q..layout::RIGHT_FINGER_Q + 16],
        &s.q[28..44]
    );
    let active = e.object_id();
    for k in 0..15 {
        let p = &o[layout::OBJ_POS + 3 * k..layout::OBJ_POS + 3 * k + 3];
        let q = &o[layout::OBJ_QUAT + 4 * k..layout::OBJ_QUAT + 4 * k + 4];
        if k == active {
            assert!(p[2] > TABLE_TOP, "active object above the table");
        } else {
            assert_eq!(
                p,
                &staging_position(k),
                "parked slot {k} at its staging pose"
            );
            assert_eq!(q, &[0.0, 0.0, 0.0, 1.0]);
        }
        for d in 0..3 {
            assert_eq!(
                o[layout::OBJ_MINUS_LEFT + 3 * k + d],
                p[d] - s.grip_pos[0][d]
            );
            assert_eq!(
                o[layout::OBJ_MINUS_RIGHT + 3 * k + d],
                p[d] - s.grip_pos[1][d]
            );
        }
    }
    assert_eq!(&o[layout::LEFT_GRIP..layout::LEFT_GRIP + 3], &s.grip_pos[0]);
    assert_eq!(
        &o[layout::LEFT_GRIP + 3..layout::LEFT_GRIP + 7],
        &s.grip_quat[0]
    );
    assert_eq!(
        &o[layout::RIGHT_GRIP..layout::RIGHT_GRIP + 3],
        &s.grip_pos[1]
    );
    assert_eq!(
        &o[layout::RIGHT_GRIP + 3..layout::RIGHT_GRIP + 7],
        &s.grip_quat[1]
    );
    // Reset noise: every joint within 0.02 rad of the default pose (or clamped at a limit).
    let d = e.default_pose();
    assert!(
        s.q.iter()
            .zip(&d)
            .all(|(a, b)| (a - b).abs() <= 0.02 + 1e-6)
    );
    // Thrower = catcher + flag; the flag is 1 on the first observation only; state = thrower obs.
    assert_eq!(&o[253..506], &o[..253]);
    assert_eq!(o[506], 1.0);
    assert_eq!(&b.state[..], &o[253..]);
    e.step(&[0.0; 50], b.out());
    assert_eq!(b.obs[506], 0.0);
    // The grip-site quaternion is unit length.
    let g = &b.obs[layout::LEFT_GRIP + 3..layout::LEFT_GRIP + 7];
    assert!((g.iter().map(|x| x * x).sum::<f32>() - 1.0).abs() < 1e-5);
}

fn rollout(e: &mut BimanualCatch, seed: u64, steps: usize) -> Vec<u32> {
    let mut b = Bufs::new(e);
    let mut rng = Rng::seed_from_u64(seed);
    let mut trace = Vec::new();
    e.reset(Some(seed), b.out());
    let mut act = vec![0.0; e.spec().total_act_dim()];
    for _ in 0..steps {
        act.iter_mut()
            .for_each(|a| *a = rng.random_range(-1.0..1.0));
        let d = e.step(&act, b.out());
        trace.extend(
            b.obs
                .iter()
                .chain(&b.rew)
                .chain(&b.info)
                .map(|v| v.to_bits()),
        );
        if d.any() {
            e.reset(None, b.out());
            trace.extend(b.obs.iter().map(|v| v.to_bits()));
        }
    }
    trace
}

#[test]
fn same_seed_gives_bit_identical_trajectories() {
    let (mut a, mut b) = (env(true), env(true));
    let ta = rollout(&mut a, 11, 400);
    assert_eq!(ta, rollout(&mut b, 11, 400), "two envs, same seed");
    assert_eq!(ta, rollout(&mut a, 11, 400), "the same env reseeded");
    assert_ne!(ta, rollout(&mut b, 12, 400), "another seed differs");
}

#[test]
fn save_and_load_resume_exactly() {
    let mut e = env(true);
    let mut b = Bufs::new(&e);
    let _ = rollout(&mut e, 3, 37);
    let saved = e.save_state().expect("bimanual-catch saves its state");
    let mut act = vec![0.0; 50];
    let mut run = |e: &mut BimanualCatch, b: &mut Bufs| {
        let mut rng = Rng::seed_from_u64(77);
        let mut t = Vec::new();
        for _ in 0..60 {
            act.iter_mut()
                .for_each(|a| *a = rng.random_range(-1.0..1.0));
            if e.step(&act, b.out()).any() {
                e.reset(None, b.out());
            }
            t.extend(b.obs.iter().chain(&b.rew).map(|v| v.to_bits()));
        }
        t
    };
    let first = run(&mut e, &mut b);
    let mut other = env(true);
    other.load_state(&saved).unwrap();
    assert_eq!(
        first,
        run(&mut other, &mut b),
        "a fresh env loaded from the state continues identically"
    );
}

#[test]
fn specs_of_both_envs() {
    let e = env(true);
    let s = e.spec();
    assert_eq!(s.agents.len(), 2);
    assert_eq!(
        (
            s.agents[0].name.as_str(),
            s.agents[0].observation.flat_dim(),
            s.agents[0].action.flat_dim()
        ),
        ("catcher", 253, 44)
    );
    assert_eq!(
        (
            s.agents[1].name.as_str(),
            s.agents[1].observation.flat_dim(),
            s.agents[1].action.flat_dim()
        ),
        ("thrower", 254, 6)
    );
    assert_eq!(s.state.flat_dim(), 254);
    assert_eq!(s.max_episode_steps, 150);
    let names: Vec<&str> = s.info.iter().map(|i| i.name.as_str()).collect();
    for n in [
        "reward/hand_dist",
        "reward/goal",
        "reward/finger_contact",
        "reward/arm_contact",
        "reward/catcher_action",
        "reward/object_velocity",
        "reward/thrower_action",
        "success",
        "object_id",
        "contact/tips_any",
        "contact/tips_object",
    ] {
        assert!(names.contains(&n), "{n} missing from {names:?}");
    }
    let sa = env(false);
    assert_eq!(sa.spec().agents.len(), 1);
    assert_eq!(sa.spec().agents[0].observation.flat_dim(), 253);
    let v = env_with(
        CatchConfig {
            obs_velocities: true,
            ..CatchConfig::default()
        },
        true,
    );
    assert_eq!(v.spec().agents[0].observation.flat_dim(), 253 + 44 + 90);
    assert_eq!(v.spec().agents[1].observation.flat_dim(), 253 + 44 + 90 + 1);
    let a = env_with(
        CatchConfig {
            obs_velocities: true,
            obs_active_object: true,
            ..CatchConfig::default()
        },
        true,
    );
    assert_eq!(a.spec().agents[0].observation.flat_dim(), 253 + 134 + 13);
    assert_eq!(
        a.spec().agents[1].observation.flat_dim(),
        253 + 134 + 13 + 1
    );
}

#[test]
fn the_active_object_block_repeats_the_thrown_objects_slot() {
    for velocities in [false, true] {
        let make = |active: bool| {
            env_with(
                CatchConfig {
                    obs_velocities: velocities,
                    obs_active_object: active,
                    ..CatchConfig::default()
                },
                false,
            )
        };
        let (mut e, mut plain) = (make(true), make(false));
        let (mut b, mut pb) = (Bufs::new(&e), Bufs::new(&plain));
        let start = 253 + if velocities { 134 } else { 0 };
        let mut objects = std::collections::BTreeSet::new();
        for seed in 0..12 {
            e.reset(Some(seed), b.out());
            plain.reset(Some(seed), pb.out());
            for t in 0..3 {
                let o = &b.obs;
                assert_eq!(o.len(), start + 13);
                // Everything before the block is the observation without the option.
                assert_eq!(&o[..start], &pb.obs[..], "seed {seed} step {t}");
                let k = e.object_id();
                objects.insert(k);
                let block = &o[start..start + 13];
                let slot = |off: usize, n: usize| &o[off + n * k..off + n * k + n];
                assert_eq!(
                    &block[0..3],
                    slot(layout::OBJ_POS, 3),
                    "seed {seed} step {t}"
                );
                assert_eq!(&block[3..7], slot(layout::OBJ_QUAT, 4));
                assert_eq!(&block[7..10], slot(layout::OBJ_MINUS_LEFT, 3));
                assert_eq!(&block[10..13], slot(layout::OBJ_MINUS_RIGHT, 3));
                assert!(
                    block[0..3] != staging_position(k),
                    "the thrown object is not parked"
                );
                e.step(&[0.1; 44], b.out());
                plain.step(&[0.1; 44], pb.out());
            }
        }
        assert!(objects.len() > 3, "several objects thrown: {objects:?}");
    }
}

#[test]
fn rewards_combine_with_alpha_and_terms_add_up() {
    let mut e = env_with(
        CatchConfig {
            alpha: 0.6,
            ..CatchConfig::default()
        },
        true,
    );
    let mut b = Bufs::new(&e);
    e.reset(Some(4), b.out());
    let mut a = vec![0.0; 50];
    a[44..].copy_from_slice(&[0.5, -0.2, 0.1, 0.3, 0.0, -0.4]);
    e.step(&a, b.out());
    let (rc, rt) = (info(&e, &b, "r_catch"), info(&e, &b, "r_throw"));
    assert!((b.rew[0] - (0.6 * rc + 0.4 * rt)).abs() < 1e-6 && b.rew[0] == b.rew[1]);
    let sum: f32 = [
        "hand_dist",
        "goal",
        "finger_contact",
        "arm_contact",
        "catcher_action",
    ]
    .iter()
    .map(|n| info(&e, &b, &format!("reward/{n}")))
    .sum();
    assert!((sum - rc).abs() < 1e-5);
    // Throwing step: sigma = +1.
    let ta = 0.5 * (0.5f32 * 0.5 + 0.2 * 0.2 + 0.1 * 0.1).sqrt().tanh()
        + 0.5 * (0.3f32 * 0.3 + 0.4 * 0.4).sqrt().tanh();
    assert!((info(&e, &b, "reward/thrower_action") - 0.2 * ta).abs() < 1e-6);
    e.step(&a, b.out());
    assert!(
        (info(&e, &b, "reward/thrower_action") + 0.2 * ta).abs() < 1e-6,
        "sigma = -1 after the throw"
    );
    // Goal and alpha decay.
    assert_eq!(GOAL, [-0.0375, 0.0, 1.437]);
    let mut d = env_with(
        CatchConfig {
            alpha: 1.0,
            alpha_final: 0.7,
            alpha_decay_iterations: 100,
            ..CatchConfig::default()
        },
        true,
    );
    d.set_training_iteration(50);
    assert!((d.alpha() - 0.85).abs() < 1e-6);
    d.set_training_iteration(500);
    assert!((d.alpha() - 0.7).abs() < 1e-6);
}

#[test]
fn single_agent_env_rewards_r_catch_with_uniform_throws() {
    let mut e = env(false);
    let mut b = Bufs::new(&e);
    e.reset(Some(8), b.out());
    e.step(&[0.0; 44], b.out());
    let sum: f32 = e
        .spec()
        .info
        .iter()
        .zip(&b.info)
        .filter(|(s, _)| s.name.starts_with("reward/"))
        .map(|(_, v)| v)
        .sum();
    assert!((b.rew[0] - sum).abs() < 1e-5);
    // The object flies toward the robots (vx <= -1 m/s at the throw).
    assert!(e.scene().obj_linvel[e.object_id()][0] <= -0.99);
}

#[test]
fn enabled_subset_and_episode_success() {
    let mut e = env_with(
        CatchConfig {
            objects: vec!["gymball".into(), "board".into()],
            max_episode_steps: 5,
            ..CatchConfig::single_agent()
        },
        false,
    );
    let mut b = Bufs::new(&e);
    let mut seen = [false; 15];
    e.reset(Some(1), b.out());
    for _ in 0..40 {
        seen[e.object_id()] = true;
        // The gymball is never spawned below its failure height.
        let o = e.object_id();
        assert!(e.scene().obj_pos[o][2] - TABLE_TOP >= e.failure_height(o));
        let mut d = Done::default();
        for _ in 0..5 {
            d = e.step(&[0.0; 44], b.out());
            if d.any() {
                break;
            }
        }
        if d.truncated && !d.terminated {
            assert_eq!(info(&e, &b, "success"), 1.0);
        }
        e.reset(None, b.out());
    }
    assert!(
        seen[0] && seen[3] && seen.iter().filter(|s| **s).count() == 2,
        "{seen:?}"
    );
}

fn build_err(cfg: CatchConfig) -> String {
    match BimanualCatch::new(&cfg, true, &registry()) {
        Ok(_) => panic!("expected an error"),
        Err(e) => {
            let input = matches!(e, ZooError::Config(_));
            format!("{}{e}", if input { "config: " } else { "env: " })
        }
    }
}

#[test]
fn bad_input_gives_clear_errors() {
    let e = build_err(CatchConfig {
        objects: vec!["cube".into(), "teapot".into()],
        ..CatchConfig::default()
    });
    assert!(
        e.starts_with("config:")
            && e.contains("env.objects")
            && e.contains("teapot")
            && e.contains("gymball"),
        "{e}"
    );
    let e = build_err(CatchConfig {
        alpha: 1.5,
        ..CatchConfig::default()
    });
    assert!(
        e.starts_with("config:") && e.contains("env.alpha") && e.contains("[0, 1]"),
        "{e}"
    );
    let e = build_err(CatchConfig {
        alpha_final: -0.1,
        ..CatchConfig::default()
    });
    assert!(e.contains("env.alpha_final"), "{e}");

    let dir = std::env::temp_dir().join(format!("zoo-catch-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let objects = dir.join("objects.toml");
    std::fs::write(
        &objects,
        "[[object]]\nname = \"cube\"\nslot = 2\nmass = \"heavy\"\n",
    )
    .unwrap();
    let e = build_err(CatchConfig {
        objects_file: objects.display().to_string(),
        ..CatchConfig::default()
    });
    assert!(e.contains("objects.toml") && e.contains("malformed"), "{e}");

    let good = include_str!("../../../assets/urdf/ur3_allegro_left.urdf");
    let urdf = dir.join("bad.urdf");
    std::fs::write(
        &urdf,
        good.replace(
            "<parent link=\"left_link_2\"/>",
            "<parent link=\"left_link_99\"/>",
        ),
    )
    .unwrap();
    let e = build_err(CatchConfig {
        urdf_left: urdf.display().to_string(),
        ..CatchConfig::default()
    });
    assert!(
        e.contains("bad.urdf") && e.contains("left_joint_3") && e.contains("left_link_99"),
        "{e}"
    );
    std::fs::write(
        &urdf,
        good.replace(
            "<capsule radius=\"0.045\" length=\"0.244\"/>",
            "<mesh filename=\"arm.stl\"/>",
        ),
    )
    .unwrap();
    let e = build_err(CatchConfig {
        urdf_left: urdf.display().to_string(),
        ..CatchConfig::default()
    });
    assert!(
        e.contains("bad.urdf") && e.contains("left_upper_arm_link") && e.contains("mesh"),
        "{e}"
    );
    std::fs::write(&urdf, good.replace("effort=\"28\"", "effort=\"nan\"")).unwrap();
    let e = build_err(CatchConfig {
        urdf_left: urdf.display().to_string(),
        ..CatchConfig::default()
    });
    assert!(
        e.contains("bad.urdf") && e.contains("left_elbow_joint") && e.contains("non-finite"),
        "{e}"
    );
    std::fs::write(&urdf, "<robot name=\"x\"><link name=\"a\"/>").unwrap();
    let e = build_err(CatchConfig {
        urdf_left: urdf.display().to_string(),
        ..CatchConfig::default()
    });
    assert!(
        e.contains("bad.urdf") && e.contains("not a valid URDF"),
        "{e}"
    );
    let e = build_err(CatchConfig {
        urdf_left: dir.join("missing.urdf").display().to_string(),
        ..CatchConfig::default()
    });
    assert!(
        e.contains("missing.urdf") && e.contains("cannot read"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn link_torques_and_velocity_constraint_agree_below_the_limit() {
    // The two actuation mechanisms give the same velocity change for a torque far from the limit.
    let (mut a, mut b) = (env(true), env(true));
    hold_default(&mut a);
    hold_default(&mut b);
    let mut t = [0.0; CATCHER_DOFS];
    t[1] = 5.0; // left shoulder_lift
    a.sim_mut().step_with_link_torques(&t);
    b.sim_mut().step(&t);
    a.refresh();
    b.refresh();
    let (va, vb) = (a.scene().qd[1], b.scene().qd[1]);
    assert!(
        va > 0.0 && (va - vb).abs() <= 0.02 * va.abs(),
        "link torques {va} vs constraint {vb}"
    );
}

#[test]
fn scene_primitives_cover_table_robots_and_object() {
    let mut e = env(true);
    let mut b = Bufs::new(&e);
    e.reset(Some(1), b.out());
    let p = e.scene_primitives();
    let orange = p.iter().filter(|p| p.color == [255, 140, 0]).count();
    assert!(
        orange >= 1 && p.len() > 60,
        "{} primitives, {orange} object parts",
        p.len()
    );
    assert!(
        p.iter()
            .all(|p| p.position.iter().chain(&p.rotation).all(|v| v.is_finite()))
    );
}

#[test]
fn scene_parts_name_every_primitive_and_keep_their_order_over_steps() {
    use super::sim::PartKind;
    let mut e = env(true);
    let mut b = Bufs::new(&e);
    e.reset(Some(1), b.out());
    let before = e.sim().scene_parts();
    let prims: Vec<_> = before.iter().map(|p| p.primitive).collect();
    assert_eq!(prims, e.scene_primitives());
    assert_eq!(before[0].name, "table");
    assert_eq!(before[0].kind, PartKind::Table);
    let arms: Vec<&str> = before
        .iter()
        .filter(|p| p.kind == PartKind::Arm)
        .map(|p| p.name.as_str())
        .collect();
    assert!(
        arms.iter()
            .any(|n| n.starts_with("left_") && n.ends_with("upper_arm_link"))
            && arms
                .iter()
                .any(|n| n.starts_with("right_") && n.ends_with("upper_arm_link")),
        "{arms:?}"
    );
    assert!(
        before
            .iter()
            .any(|p| p.kind == PartKind::Hand && p.name.contains("palm"))
    );
    let object = before
        .iter()
        .position(|p| p.kind == PartKind::Object)
        .unwrap();
    assert!(before[object..].iter().all(|p| p.kind == PartKind::Object));
    assert_eq!(before[object].name, format!("object_{}", e.object_id()));
    let act = vec![0.5; e.spec().total_act_dim()];
    e.step(&act, b.out());
    let after = e.sim().scene_parts();
    assert_eq!(after.len(), before.len());
    for (a, p) in after.iter().zip(&before) {
        assert_eq!(
            (&a.name, a.kind, a.primitive.shape),
            (&p.name, p.kind, p.primitive.shape)
        );
    }
    assert!(
        after
            .iter()
            .zip(&before)
            .any(|(a, p)| a.primitive.position != p.primitive.position),
        "nothing moved in a step"
    );
}

/// Random-action episodes on two threads (half each, seeds 1000 + thread): returns episodes,
/// exploded steps (non-finite state, joint velocity past its limit, object speed beyond 50 m/s),
/// terminated and time-limit episodes, and episodes per object slot.
fn random_episodes(episodes: u64) -> (u64, u64, u64, u64, [u64; 15]) {
    let threads = 2;
    let handles: Vec<_> = (0..threads)
        .map(|t| {
            std::thread::spawn(move || {
                let mut cfg = CatchConfig { physics: physics_from_env(), ..CatchConfig::default() };
                if let Ok(o) = std::env::var("ZOO_OBJECTS") {
                    cfg.objects = o.split(',').map(str::to_string).collect();
                }
                let mut e = env_with(cfg, true);
                let vmax = e.sim().velocity_limits();
                let mut b = Bufs::new(&e);
                let mut rng = Rng::seed_from_u64(1000 + t);
                let mut act = vec![0.0; 50];
                let (mut done, mut bad, mut terminated, mut success) = (0u64, 0u64, 0u64, 0u64);
                let mut per_object = [0u64; 15];
                e.reset(Some(t), b.out());
                while done < episodes / threads {
                    act.iter_mut()
                        .for_each(|a| *a = rng.random_range(-1.0..1.0));
                    let d = e.step(&act, b.out());
                    let s = e.scene();
                    let o = e.object_id();
                    let speed = s.obj_linvel[o].iter().map(|v| v * v).sum::<f32>().sqrt();
                    let finite = b.obs.iter().all(|v| v.is_finite());
                    let within = s.qd.iter().zip(&vmax).all(|(v, m)| v.abs() <= m * (1.0 + 1e-5));
                    if !(finite && within && speed < 50.0) {
                        bad += 1;
                        eprintln!(
                            "bad step: object {o} finite {finite} joint velocities within limits {within} speed {speed:.1} m/s, episode end {}",
                            d.any()
                        );
                    }
                    if d.any() {
                        done += 1;
                        per_object[o] += 1;
                        terminated += u64::from(d.terminated);
                        success += u64::from(d.truncated && !d.terminated);
                        e.reset(None, b.out());
                    }
                }
                (done, bad, terminated, success, per_object)
            })
        })
        .collect();
    let (mut done, mut bad, mut term, mut succ, mut per_object) = (0, 0, 0, 0, [0u64; 15]);
    for h in handles {
        let (d, b, t, s, p) = h.join().unwrap();
        (done, bad, term, succ) = (done + d, bad + b, term + t, succ + s);
        for (a, x) in per_object.iter_mut().zip(p) {
            *a += x;
        }
    }
    eprintln!(
        "{done} episodes: {bad} bad steps, {term} terminated, {succ} reached the time limit; per object {per_object:?}"
    );
    (done, bad, term, succ, per_object)
}

/// 500 random-action episodes over all 15 objects: no explosion (the default suite's check).
#[test]
fn random_episodes_over_all_objects_do_not_explode() {
    let (done, bad, _, _, per_object) = random_episodes(500);
    assert_eq!(done, 500);
    assert!(
        per_object.iter().all(|&n| n > 0),
        "not every object was thrown: {per_object:?}"
    );
    assert_eq!(bad, 0, "{bad} steps exploded in {done} episodes");
}

/// The broad-phase pairs of a world, each as its two colliders' indices in order, sorted; with
/// the number of those that have an active contact.
fn broad_phase_pairs(w: &PhysicsWorld) -> (Vec<(u32, u32)>, usize) {
    let mut pairs: Vec<(u32, u32)> = w
        .narrow_phase
        .contact_pairs()
        .map(|p| {
            let (a, b) = (
                p.collider1.into_raw_parts().0,
                p.collider2.into_raw_parts().0,
            );
            (a.min(b), a.max(b))
        })
        .collect();
    pairs.sort_unstable();
    let touching = w
        .narrow_phase
        .contact_pairs()
        .filter(|p| p.has_any_active_contact())
        .count();
    (pairs, touching)
}

/// Skipping rapier's broad-phase BVH optimizer (`env.physics.bvh_optimization = false`, the
/// default) finds the same pairs as running it: two envs, one each way, stepped in lockstep under
/// the same random actions and throws, hold the same broad-phase pairs after every step while
/// their joint positions agree to 1e-4 rad (they drift apart later, by the order in which the
/// solver meets the contacts).
#[test]
fn skipping_the_bvh_optimizer_keeps_the_broad_phase_pairs() {
    let make = |optimize: bool| {
        let mut cfg = CatchConfig::single_agent();
        cfg.physics.bvh_optimization = optimize;
        env_with(cfg, false)
    };
    let (mut a, mut b) = (make(true), make(false));
    let (mut ba, mut bb) = (Bufs::new(&a), Bufs::new(&b));
    let mut rng = Rng::seed_from_u64(7);
    let mut act = vec![0.0f32; a.spec().total_act_dim()];
    let (mut compared, mut with_contacts) = (0usize, 0usize);
    for episode in 0..20 {
        a.reset(Some(episode), ba.out());
        b.reset(Some(episode), bb.out());
        loop {
            act.iter_mut()
                .for_each(|x| *x = rng.random_range(-1.0..1.0));
            let (da, db) = (a.step(&act, ba.out()), b.step(&act, bb.out()));
            let drift = a
                .scene()
                .q
                .iter()
                .zip(&b.scene().q)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0f32, f32::max);
            if drift > 1e-4 || da.any() || db.any() {
                break;
            }
            let (pa, ta) = broad_phase_pairs(a.sim().world());
            let (pb, tb) = broad_phase_pairs(b.sim().world());
            assert_eq!(pa, pb, "episode {episode}: the broad-phase pairs differ");
            assert_eq!(ta, tb, "episode {episode}: the touching pairs differ");
            compared += 1;
            with_contacts += usize::from(ta > 0);
        }
    }
    eprintln!("{compared} steps compared, {with_contacts} with contacts");
    assert!(
        with_contacts >= 50,
        "only {with_contacts} compared steps had contacts ({compared} compared)"
    );
}

/// 10,000 random-action episodes: no explosion. Long:
/// `cargo test --release --workspace -- --ignored many_random`.
#[test]
#[ignore = "long: 10,000 episodes (about 3 minutes on 2 cores)"]
fn many_random_episodes_do_not_explode() {
    let episodes: u64 = std::env::var("ZOO_EPISODES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000);
    let (done, bad, ..) = random_episodes(episodes);
    assert_eq!(bad, 0, "{bad} steps exploded in {done} episodes");
}

/// Throughput of one env under the physics settings in `ZOO_PHYSICS` (TOML inline table), printed.
/// `ZOO_PHYSICS='{substeps = 2}' cargo test --release -p zoo-envs -- --ignored --nocapture throughput_probe`
#[test]
#[ignore = "measurement, prints env steps per second"]
fn throughput_probe() {
    let physics = physics_from_env();
    let steps: u64 = std::env::var("ZOO_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3000);
    let cfg = CatchConfig {
        physics: physics.clone(),
        ..CatchConfig::default()
    };
    let n: usize = std::env::var("ZOO_ENVS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let r = if n > 1 {
        let envs: Vec<Box<dyn MultiAgentEnv>> = (0..n)
            .map(|_| Box::new(env_with(cfg.clone(), true)) as Box<dyn MultiAgentEnv>)
            .collect();
        let mut v = zoo_core::VecEnv::new(envs, true);
        crate::bench::run_vec(&mut v, steps / n as u64, 1)
    } else {
        let mut e = env_with(cfg, true);
        crate::bench::run_single(&mut e, steps, 1)
    };
    eprintln!(
        "{physics:?}: {:.0} env steps/s wall, {:.0} per CPU second ({} episodes, {} terminated)",
        r.steps_per_sec(),
        r.steps_per_cpu_sec().unwrap_or(0.0),
        r.episodes,
        r.terminated
    );
}

/// Physics settings from `ZOO_PHYSICS` (an inline TOML table such as `{substeps = 4}`), else the
/// defaults.
fn physics_from_env() -> super::sim::PhysicsConfig {
    match std::env::var("ZOO_PHYSICS") {
        Ok(s) => toml::from_str(
            &s.trim()
                .trim_start_matches('{')
                .trim_end_matches('}')
                .replace(',', "\n"),
        )
        .expect("ZOO_PHYSICS: a table of [env.physics] keys"),
        Err(_) => super::sim::PhysicsConfig::default(),
    }
}

#[test]
#[ignore = "measurement, prints the size of a saved state"]
fn saved_state_size() {
    let mut e = env(true);
    let _ = rollout(&mut e, 3, 20);
    let s = e.save_state().unwrap();
    eprintln!("saved state: {} bytes", s.len());
}

/// `render_rgb` (the Python package's `render()`) is the scene drawn from `zoo replay`'s camera
/// (`Camera::bimanual_default`): the cube, placed at a point in the air, shows (orange: red over
/// green over blue, blue under a quarter of red, unlike the table's brown) at the pixel where
/// that camera projects the point, by a pinhole projection computed here from the camera's eye,
/// target and field of view (and not 6 cm beside it), and not there when the cube is placed at
/// another point.
#[test]
fn render_rgb_draws_the_scene_from_the_replay_camera() {
    use crate::render::Camera;
    let camera = Camera::bimanual_default();
    let mut e = env(false);
    let mut b = Bufs::new(&e);
    let sub = |a: [f32; 3], b: [f32; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let dot = |a: [f32; 3], b: [f32; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let cross = |a: [f32; 3], b: [f32; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let unit = |a: [f32; 3]| {
        let n = dot(a, a).sqrt();
        [a[0] / n, a[1] / n, a[2] / n]
    };
    // The pinhole camera: looking from the eye at the target, z up, the vertical field of view
    // spanning the image height; pixel (0, 0) at the top left.
    let forward = unit(sub(camera.target, camera.eye));
    let right = unit(cross(forward, [0.0, 0.0, 1.0]));
    let up = cross(right, forward);
    let focal = camera.height as f32 / 2.0 / (camera.fov_y_deg.to_radians() / 2.0).tan();
    let pixel_of = |p: [f32; 3]| {
        let d = sub(p, camera.eye);
        let z = dot(d, forward);
        let x = camera.width as f32 / 2.0 + focal * dot(d, right) / z;
        let y = camera.height as f32 / 2.0 - focal * dot(d, up) / z;
        (x as u32, y as u32)
    };
    let mut image_with_cube_at = |p: [f32; 3]| {
        e.reset(Some(1), b.out());
        e.sim_mut()
            .activate_object(2, p, [0.0, 0.0, 0.0, 1.0], [0.0; 3], [0.0; 3]);
        // One physics step moves the colliders to their bodies (the cube falls 1.4 mm).
        e.sim_mut().step(&[0.0; CATCHER_DOFS]);
        let img = e.render_rgb().expect("the catch env draws itself");
        assert_eq!((img.width, img.height), (camera.width, camera.height));
        img
    };
    let rgb = |img: &zoo_core::env::RgbImage, (x, y): (u32, u32)| {
        let i = 3 * (y * img.width + x) as usize;
        [img.rgb[i], img.rgb[i + 1], img.rgb[i + 2]]
    };
    let orange = |[r, g, b]: [u8; 3]| r > g && g > b && 4 * u32::from(b) < u32::from(r);
    let (a, c) = ([0.5f32, 0.35, 1.4], [-0.05f32, -0.55, 2.0]);
    let at_a = image_with_cube_at(a);
    let at_c = image_with_cube_at(c);
    let (pa, pc) = (pixel_of(a), pixel_of(c));
    assert!(
        pa.0.abs_diff(pc.0) + pa.1.abs_diff(pc.1) > 40,
        "{pa:?} and {pc:?} apart"
    );
    for (centre, p, img, other) in [(a, pa, &at_a, &at_c), (c, pc, &at_c, &at_a)] {
        assert!(
            orange(rgb(img, p)),
            "the cube is drawn at {p:?}: {:?}",
            rgb(img, p)
        );
        // 6 cm beside the centre, across the line of sight, is outside the cube (its corners
        // are 4.3 cm from the centre): the projection is right to a few pixels.
        for dir in [right, up] {
            for sign in [-0.06f32, 0.06] {
                let q = pixel_of([
                    centre[0] + sign * dir[0],
                    centre[1] + sign * dir[1],
                    centre[2] + sign * dir[2],
                ]);
                assert!(!orange(rgb(img, q)), "{q:?} beside the cube at {p:?}");
            }
        }
        assert!(
            !orange(rgb(other, p)),
            "with the cube elsewhere, {p:?} shows {:?}",
            rgb(other, p)
        );
    }
}

/// The declared object slots (`AgentSpec::slots`, read by slot encoders) are each object's
/// values: the thrown object's first 13 channels are its `obs_active_object` block, its last 6
/// its velocities, and a parked object's position is its staging pose; the 58 other channels are
/// the robots' joints and grip sites; the parked objects are the ones the slots' absence rule
/// names.
#[test]
fn the_declared_slots_are_the_objects_values() {
    for velocities in [false, true] {
        let mut e = env_with(
            CatchConfig {
                obs_velocities: velocities,
                obs_active_object: true,
                ..CatchConfig::default()
            },
            true,
        );
        for agent in &e.spec().agents {
            let slots = agent
                .slots
                .as_ref()
                .expect("the catch env declares its objects");
            assert_eq!(slots.count, 15);
            assert_eq!(slots.width(), if velocities { 19 } else { 13 });
            slots.check(agent.observation.flat_dim()).unwrap();
            let in_slots = slots.count * slots.width();
            let outside = 253 + if velocities { 134 } else { 0 } - in_slots;
            assert_eq!(outside, if velocities { 58 + 44 } else { 58 });
        }
        let slots = e.spec().agents[0].slots.clone().unwrap();
        let mut b = Bufs::new(&e);
        let start = 253 + if velocities { 134 } else { 0 };
        for seed in 0..4 {
            e.reset(Some(seed), b.out());
            e.step(&[0.1; 50], b.out());
            let k = e.object_id();
            let read = |j: usize| -> Vec<f32> { slots.channels(j).map(|c| b.obs[c]).collect() };
            let thrown = read(k);
            assert_eq!(&thrown[..13], &b.obs[start..start + 13], "seed {seed}");
            if velocities {
                let lin = 253 + 44 + 3 * k;
                let ang = 253 + 44 + 45 + 3 * k;
                assert_eq!(&thrown[13..16], &b.obs[lin..lin + 3]);
                assert_eq!(&thrown[16..19], &b.obs[ang..ang + 3]);
                assert!(thrown[13..16].iter().any(|v| *v != 0.0), "it flies");
            }
            let parked = (k + 1) % 15;
            assert_eq!(&read(parked)[..3], &staging_position(parked));
            // The absence rule shows the thrown object alone as present, step after step.
            for _ in 0..20 {
                let present: Vec<usize> = (0..15).filter(|&j| slots.present(&b.obs, j)).collect();
                assert_eq!(present, vec![k], "seed {seed}");
                if e.step(&[0.1; 50], b.out()).any() {
                    break;
                }
            }
        }
    }
}
