//! Tests of the throw path (MISSION §7) and of the reward formulas (MISSION §10) against numbers
//! worked out here, not against the env's own sums. Run in release.

use super::config::CatchConfig;
use super::env::{BimanualCatch, GOAL};
use super::reward::{self, CatchCtx};
use super::sim::{CATCHER_DOFS, GRAVITY, TABLE_TOP};
use super::tests::Bufs;
use super::throw::{self, Throw};
use rand::{Rng as _, SeedableRng};
use zoo_core::rng::Rng;
use zoo_core::{MultiAgentEnv, Registry};

/// The cube's slot (edge 0.05 m).
const CUBE: usize = 2;

fn env() -> BimanualCatch {
    let registry = Registry::from_parts(vec![], vec![], vec![]).unwrap();
    BimanualCatch::new(&CatchConfig::default(), true, &registry).unwrap()
}

/// What `start_episode` draws from the env's generator, replayed: 44 joint-noise values, the
/// object's index among the enabled ones, then the throw (`uniform` or the adversarial base).
fn replay_episode(e: &BimanualCatch, rng: &mut Rng, adversarial: bool) -> (usize, Throw) {
    for _ in 0..CATCHER_DOFS {
        let _: f32 = rng.random_range(-0.02..0.02);
    }
    let object = e.objects()[rng.random_range(0..e.objects().len())].slot;
    let min_z = f64::from(TABLE_TOP + e.failure_height(object));
    let t = if adversarial {
        throw::adversarial_base(rng, min_z)
    } else {
        throw::uniform(rng, 1.0, min_z)
    };
    (object, t)
}

/// The object's state and the robots' joints after a step, bit for bit.
fn snapshot(e: &BimanualCatch) -> Vec<u32> {
    let s = e.scene();
    let o = e.object_id();
    s.obj_pos[o]
        .iter()
        .chain(&s.obj_quat[o])
        .chain(&s.obj_linvel[o])
        .chain(&s.obj_angvel[o])
        .chain(&s.q)
        .chain(&s.qd)
        .map(|v| v.to_bits())
        .collect()
}

/// The physics step of `env.step` with a zero catcher action (zero torques) after the throw
/// `linvel`, `angvel` is applied: the reference a thrown env is compared with.
fn throw_by_hand(e: &mut BimanualCatch, linvel: [f32; 3], angvel: [f32; 3]) {
    e.sim_mut().set_object_velocity(linvel, angvel);
    e.sim_mut().step(&[0.0; CATCHER_DOFS]);
    e.refresh();
}

fn near3(a: [f32; 3], b: [f32; 3], tol: f32) -> bool {
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn add_thrower_action_by_hand() {
    let base = Throw {
        pos: [0.6, 0.1, 1.5],
        quat: [0.0, 0.0, 0.0, 1.0],
        linvel: [-2.0, 0.0, 1.5],
        angvel: [0.25, -0.1, 0.0],
    };
    let t = throw::add_thrower_action(base, &[0.5, -1.0, 0.25, 0.1, -0.2, 1.0]);
    // v += 1.0 m/s per unit, ω += 10 rad/s per unit; the pose is untouched.
    assert_eq!(t.pos, base.pos);
    assert_eq!(t.quat, base.quat);
    assert!(near3(t.linvel, [-1.5, -1.0, 1.75], 1e-6), "{:?}", t.linvel);
    assert!(near3(t.angvel, [1.25, -2.1, 10.0], 1e-6), "{:?}", t.angvel);
}

/// The first throw after seeding is the uniform throw (the thrower's action on that step is not
/// added); the next episode's throw is the adversarial base plus the thrower's Δv = a[0..3] m/s
/// and Δω = 10·a[3..6] rad/s, with the action clamped to [−1, 1]. Each thrown env is compared
/// with a twin that applies the expected velocities by hand and steps the same physics.
#[test]
fn first_throw_is_uniform_later_throws_add_the_thrower_action() {
    let seed = 17;
    let (mut e, mut twin) = (env(), env());
    let (mut b, mut bt) = (Bufs::new(&e), Bufs::new(&twin));
    let mut rng = Rng::seed_from_u64(seed);

    // Episode 1: uniform.
    let (object, t1) = replay_episode(&e, &mut rng, false);
    e.reset(Some(seed), b.out());
    twin.reset(Some(seed), bt.out());
    assert_eq!(e.object_id(), object, "the replay draws the env's object");
    assert!(near3(e.scene().obj_pos[object], t1.pos, 1e-6));
    let thrower = [0.8f32, -0.6, 0.4, 0.5, -0.3, 0.2];
    let mut a = vec![0.0f32; CATCHER_DOFS + 6];
    a[CATCHER_DOFS..].copy_from_slice(&thrower);
    e.step(&a, b.out());
    throw_by_hand(&mut twin, t1.linvel, t1.angvel);
    assert_eq!(
        snapshot(&e),
        snapshot(&twin),
        "the first throw is the uniform one, without the thrower's action"
    );
    // A sanity check of the physics: one free-flight step later the object flies at the throw's
    // velocity (gravity takes g/60 off vz).
    let v = e.scene().obj_linvel[object];
    let want = [t1.linvel[0], t1.linvel[1], t1.linvel[2] - GRAVITY / 60.0];
    assert!(near3(v, want, 0.1), "{v:?} vs {want:?}");

    // Episode 2: adversarial base + the thrower's action (the 2.0 is clamped to 1.0).
    let (object, base) = replay_episode(&e, &mut rng, true);
    e.reset(None, b.out());
    twin.reset(None, bt.out());
    assert_eq!(e.object_id(), object);
    assert!(near3(e.scene().obj_pos[object], base.pos, 1e-6));
    assert_eq!(base.linvel[1], 0.0, "the adversarial base has vy = 0");
    let thrower = [0.3f32, 2.0, -0.5, 0.1, -0.2, 0.05];
    a[CATCHER_DOFS..].copy_from_slice(&thrower);
    let want = [
        base.linvel[0] + 0.3,
        1.0,
        base.linvel[2] - 0.5,
        base.angvel[0] + 1.0,
        base.angvel[1] - 2.0,
        base.angvel[2] + 0.5,
    ];
    let mut plain = env();
    let mut bp = Bufs::new(&plain);
    plain.reset(Some(seed), bp.out());
    plain.step(&[0.0; CATCHER_DOFS + 6], bp.out());
    plain.reset(None, bp.out());
    e.step(&a, b.out());
    throw_by_hand(
        &mut twin,
        [want[0], want[1], want[2]],
        [want[3], want[4], want[5]],
    );
    assert_eq!(
        snapshot(&e),
        snapshot(&twin),
        "base {base:?} + Δv, Δω of {thrower:?}"
    );
    // The base alone gives another throw: the action matters.
    throw_by_hand(&mut plain, base.linvel, base.angvel);
    assert_ne!(snapshot(&e), snapshot(&plain));
}

/// After the throwing step the thrower's action has no effect on the physics: two envs that
/// differ only in the thrower's actions from the second step on stay bit-identical (the
/// thrower's own reward term sees them, with σ = −1).
#[test]
fn thrower_action_is_ignored_after_the_throwing_step() {
    let (mut e, mut f) = (env(), env());
    let (mut b, mut bf) = (Bufs::new(&e), Bufs::new(&f));
    e.reset(Some(3), b.out());
    f.reset(Some(3), bf.out());
    // A second episode, so the throw is adversarial and the action on its first step counts.
    e.reset(None, b.out());
    f.reset(None, bf.out());
    let mut rng = Rng::seed_from_u64(9);
    let mut catcher = vec![0.0f32; CATCHER_DOFS + 6];
    let throw_action = [0.5f32, 0.5, -0.5, 0.2, 0.2, -0.2];
    catcher[CATCHER_DOFS..].copy_from_slice(&throw_action);
    e.step(&catcher, b.out());
    f.step(&catcher, bf.out());
    for step in 2..=20 {
        for v in &mut catcher[..CATCHER_DOFS] {
            *v = rng.random_range(-0.3..0.3);
        }
        let mut ae = catcher.clone();
        let mut af = catcher.clone();
        for k in 0..6 {
            ae[CATCHER_DOFS + k] = rng.random_range(-1.0..1.0);
            af[CATCHER_DOFS + k] = 0.0;
        }
        let (de, df) = (e.step(&ae, b.out()), f.step(&af, bf.out()));
        assert_eq!(snapshot(&e), snapshot(&f), "step {step}");
        assert_eq!(b.info(&e, "r_catch"), bf.info(&f, "r_catch"), "step {step}");
        let a_norm = |a: &[f32]| a.iter().map(|x| x * x).sum::<f32>().sqrt();
        let want = 0.2
            * (0.5 * (-a_norm(&ae[CATCHER_DOFS..CATCHER_DOFS + 3])).tanh()
                + 0.5 * (-a_norm(&ae[CATCHER_DOFS + 3..])).tanh());
        assert!(
            (b.info(&e, "reward/thrower_action") - want).abs() < 1e-6,
            "step {step}: σ = −1 after the throw"
        );
        assert_eq!(bf.info(&f, "reward/thrower_action"), 0.0);
        if de.terminated || df.terminated || de.truncated {
            assert_eq!((de.terminated, de.truncated), (df.terminated, df.truncated));
            break;
        }
    }
}

fn ctx() -> CatchCtx {
    CatchCtx {
        object_id: CUBE,
        object_pos: [0.0, 0.0, 1.0],
        object_quat: [0.0, 0.0, 0.0, 1.0],
        object_linvel: [0.0; 3],
        object_angvel: [0.0; 3],
        left_grip: [0.0, 0.1, 1.0],
        right_grip: [0.0, -0.1, 1.0],
        goal: GOAL,
        tip_contacts: [0; 2],
        arm_contacts: [0; 2],
        joint_velocities: [0.0; CATCHER_DOFS],
        catcher_action: [0.0; CATCHER_DOFS],
        thrower_action: [0.0; 6],
        throwing_step: false,
    }
}

/// Each MISSION §10 formula on contexts made by hand.
#[test]
fn reward_formulas_by_hand() {
    let close = |a: f32, b: f64, what: &str| {
        assert!((f64::from(a) - b).abs() < 1e-6, "{what}: {a} vs {b}");
    };
    // Midway between grip sites 0.2 m apart: 0.5·e^{-1} + 0.5·e^{-1}.
    let mut c = ctx();
    close(reward::hand_dist(&c), (-1.0f64).exp(), "hand_dist, midway");
    // 0.05 m from the left site, 0.15 m from the right: 0.5·e^{-0.5} + 0.5·e^{-1.5}.
    c.object_pos = [0.0, 0.05, 1.0];
    close(
        reward::hand_dist(&c),
        0.5 * (-0.5f64).exp() + 0.5 * (-1.5f64).exp(),
        "hand_dist, off centre",
    );
    // At the goal: 1; 0.05 m from it (a 3-4-5 offset): e^{-0.5}.
    c.object_pos = GOAL;
    close(reward::goal(&c), 1.0, "goal, at g");
    c.object_pos = [GOAL[0] + 0.03, GOAL[1] - 0.04, GOAL[2]];
    close(reward::goal(&c), (-0.5f64).exp(), "goal, 5 cm off");
    // Three left fingertips and one right touch: (3/4 + 1/4) / 2.
    c.tip_contacts = [3, 1];
    close(reward::finger_contact(&c), 0.5, "finger_contact");
    // All seven left arm links touch, none right: (7/7 + 0) / 2.
    c.arm_contacts = [7, 0];
    close(reward::arm_contact(&c), 0.5, "arm_contact");
    // Sum of |qd|: 44 joints at ±0.25 rad/s = 11.
    for (i, v) in c.joint_velocities.iter_mut().enumerate() {
        *v = if i % 2 == 0 { 0.25 } else { -0.25 };
    }
    close(reward::catcher_action(&c), 11.0, "catcher_action");
    // Thrower: |v| = 0.5 toward the robots, |ω| = 0.2: 0.5(1 − e^{-2.5}) + 0.5(1 − e^{-1}).
    c.object_linvel = [-0.3, 0.0, 0.4];
    c.object_angvel = [0.0, 0.12, 0.16];
    let w = 0.5 * (1.0 - (-1.0f64).exp());
    close(
        reward::object_velocity(&c),
        0.5 * (1.0 - (-2.5f64).exp()) + w,
        "object_velocity, toward the robots",
    );
    // Flying away (vx > 0): the speed does not count.
    c.object_linvel = [0.3, 0.0, 0.4];
    close(reward::object_velocity(&c), w, "object_velocity, away");
    // |a[0:3]| = 0.5, |a[3:6]| = 1.3: σ = +1 on the throwing step, −1 after.
    c.thrower_action = [0.3, 0.4, 0.0, 0.5, 0.0, 1.2];
    c.throwing_step = true;
    let ta = 0.5 * 0.5f64.tanh() + 0.5 * 1.3f64.tanh();
    close(
        reward::thrower_action(&c),
        ta,
        "thrower_action, throwing step",
    );
    c.throwing_step = false;
    close(reward::thrower_action(&c), -ta, "thrower_action, later");
}

/// Places the cube at `pos` at the start of a step, moving up at g·t/2 so that one step of
/// free flight (t = 1/60 s, on the ballistic path) brings it back to `pos`; steps the env with
/// a zero action.
fn place_and_step(e: &mut BimanualCatch, b: &mut Bufs, pos: [f32; 3]) {
    let q = e.default_pose();
    e.sim_mut().reset(&q);
    e.sim_mut().activate_object(
        CUBE,
        pos,
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, GRAVITY / 120.0],
        [0.0; 3],
    );
    e.force_episode_object(CUBE);
    e.step(&[0.0; CATCHER_DOFS + 6], b.out());
}

fn dist(a: [f32; 3], b: [f32; 3]) -> f64 {
    a.iter()
        .zip(&b)
        .map(|(x, y)| f64::from(x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The env's weighted terms (MISSION §10 weights: 5, 1, 0.5, −0.5, −0.001) and r_catch for geometry placed by hand: the cube midway between the grip sites, at the goal,
/// and pressed onto the left index fingertip. Expected values come from the placed positions;
/// the scene after the step must still be that geometry (the grip sites and the cube within
/// 1 mm of where they were put; the free cube comes back exactly, the pressed one is pushed by
/// about 0.4 mm, hence the looser tolerance there).
#[test]
fn reward_terms_for_hand_placed_geometry() {
    let mut e = env();
    let mut b = Bufs::new(&e);
    e.reset(Some(1), b.out());
    let q = e.default_pose();
    e.sim_mut().reset(&q);
    e.refresh();
    let (pl, pr) = (e.scene().grip_pos[0], e.scene().grip_pos[1]);
    let mid = [
        (pl[0] + pr[0]) / 2.0,
        (pl[1] + pr[1]) / 2.0,
        (pl[2] + pr[2]) / 2.0,
    ];
    let tip = e.sim().link_position("left_link_3_tip").unwrap();
    // Cube centre 2 mm closer than touching (tip sphere radius 0.012, half edge 0.025), above.
    let pressed = [tip[0], tip[1], tip[2] + 0.012 + 0.025 - 0.002];
    for (what, pos) in [("midway", mid), ("goal", GOAL), ("fingertip", pressed)] {
        place_and_step(&mut e, &mut b, pos);
        let s = e.scene().clone();
        let po = s.obj_pos[CUBE];
        assert!(
            dist(po, pos) < 1e-3,
            "{what}: the cube stayed at {pos:?}, now {po:?}"
        );
        assert!(dist(s.grip_pos[0], pl) < 1e-3 && dist(s.grip_pos[1], pr) < 1e-3);
        let hand = 0.5 * (-10.0 * dist(pos, pl)).exp() + 0.5 * (-10.0 * dist(pos, pr)).exp();
        let goal = (-10.0 * dist(GOAL, pos)).exp();
        // Fingertips / arm links touching: the cube touches one left fingertip when pressed,
        // nothing otherwise.
        let tips = if what == "fingertip" { [1, 0] } else { [0, 0] };
        assert_eq!(s.tip_contacts, tips, "{what}");
        assert_eq!(s.tip_object_contacts, tips, "{what}");
        let split = f64::from(tips[0] + tips[1]) / 8.0;
        for name in ["contact/tips_any", "contact/tips_object"] {
            let got = f64::from(b.info(&e, name));
            assert!(
                (got - split).abs() < 1e-6,
                "{what}: {name} {got} vs {split}"
            );
        }
        assert_eq!(s.arm_contacts, [0, 0], "{what}");
        let fingers = (f64::from(tips[0]) / 4.0 + f64::from(tips[1]) / 4.0) / 2.0;
        let rel = if what == "fingertip" { 5e-3 } else { 1e-5 };
        let qd: f64 = s.qd.iter().map(|v| f64::from(v.abs())).sum();
        let terms = [
            ("hand_dist", 5.0 * hand, rel * 5.0 * hand),
            ("goal", goal, rel * goal),
            ("finger_contact", 0.5 * fingers, 1e-6),
            ("arm_contact", 0.0, 1e-6),
            ("catcher_action", -0.001 * qd, 1e-6),
        ];
        let mut r_catch = 0.0;
        for (name, want, tol) in terms {
            let got = f64::from(b.info(&e, &format!("reward/{name}")));
            assert!(
                (got - want).abs() <= tol + 1e-6,
                "{what}: {name} {got} vs {want}"
            );
            r_catch += want;
        }
        let got = f64::from(b.info(&e, "r_catch"));
        assert!(
            (got - r_catch).abs() <= rel * (5.0 * hand + goal) + 1e-5,
            "{what}: r_catch {got} vs {r_catch}"
        );
    }
}
