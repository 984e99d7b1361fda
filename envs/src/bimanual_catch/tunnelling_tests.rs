//! Tunnelling: can a thrown object pass through a robot link without a contact?
//!
//! Every object of the task is thrown straight at the thinnest finger links, the fingertips, the
//! palms and the forearms of the robots (held at the default pose, zero torque), at the highest
//! speed the task's throws reach ([`max_throw_speeds`]) and at 1.5 times that, with a random
//! orientation and a random spin up to the highest angular speed a throw reaches. A throw is a
//! **pass-through** when the object's path (its poses interpolated through every world step)
//! overlaps the target link's volume while no contact between the object and that link is ever
//! recorded (a contact point within [`TOUCH_DISTANCE`] or a contact impulse). The same throws run
//! under each anti-tunnelling setting, so rapier's full CCD is the reference for the others, and
//! no anti-tunnelling at all shows that the test sees tunnelling where it happens.

use super::config::CatchConfig;
use super::env::BimanualCatch;
use super::sim::{CatchSim, GRAVITY, TABLE_TOP, TOUCH_DISTANCE};
use rand::{Rng as _, SeedableRng};
use rapier3d::parry::query;
use rapier3d::prelude::*;
use zoo_core::Registry;
use zoo_core::rng::Rng;

/// The robot links thrown at: the thinnest finger links (a finger base, 16.4 mm; a distal link,
/// 19.6 mm), fingertips (24 mm balls, index and thumb), a palm and a forearm, on both robots.
const TARGETS: [&str; 12] = [
    "left_link_0",
    "left_link_3",
    "left_link_3_tip",
    "left_link_15_tip",
    "left_palm_link",
    "left_forearm_link",
    "right_link_4",
    "right_link_11",
    "right_link_7_tip",
    "right_link_15_tip",
    "right_palm_link",
    "right_forearm_link",
];

/// The highest linear (m/s) and angular (rad/s) speeds of the task's thrown objects, from the
/// throw distributions of MISSION §7: the uniform throw at the largest evaluated noise scale 1.5,
/// and the adversarial throw with the thrower's largest action (|a| = 1 on every axis), whichever
/// is faster; the linear speed also gains what gravity adds falling from the highest spawn down to
/// the table top.
pub(super) fn max_throw_speeds() -> (f32, f32) {
    let ns = 1.5f32;
    // Uniform: vx in [-1 - 2.5 ns, -1], |vy| <= ns, vz in [1, 1 + 2 ns], z0 <= 1.5 + 0.25 ns,
    // |w| <= 5 ns per axis.
    let uniform = (
        [1.0 + 2.5 * ns, ns, 1.0 + 2.0 * ns],
        1.5 + 0.25 * ns,
        5.0 * ns,
    );
    // Adversarial (ns = 1): base vx in [-3.5, -1], vy = 0, vz in [1, 3], |w| <= 0.5 per axis,
    // then v += 1.0 a[0:3] m/s and w += 10 a[3:6] rad/s with |a| <= 1.
    let adversarial = ([3.5 + 1.0, 1.0, 3.0 + 1.0], 1.75, 0.5 + 10.0);
    let mut best = (0.0f32, 0.0f32);
    for (v, z0, w) in [uniform, adversarial] {
        let v2: f32 = v.iter().map(|x| x * x).sum();
        let lin = (v2 + 2.0 * GRAVITY * (z0 - TABLE_TOP)).sqrt();
        let ang = (3.0 * w * w).sqrt();
        best = (best.0.max(lin), best.1.max(ang));
    }
    best
}

/// What the throws of one setting gave.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub(super) struct TunnellingCount {
    /// Throws made.
    pub throws: usize,
    /// Throws whose path overlapped the target link (a hit, with or without a contact).
    pub crossed: usize,
    /// Throws with a contact between the object and the target link.
    pub touched: usize,
    /// Throws with a contact between the object and anything (robots, table).
    pub touched_anything: usize,
    /// Throws whose path overlapped the target link without any contact with it.
    pub pass_throughs: usize,
}

fn env_with(physics: super::sim::PhysicsConfig) -> BimanualCatch {
    let cfg = CatchConfig {
        physics,
        ..CatchConfig::default()
    };
    BimanualCatch::new(
        &cfg,
        true,
        &Registry::from_parts(vec![], vec![], vec![]).unwrap(),
    )
    .unwrap()
}

fn random_unit(rng: &mut Rng) -> Vector {
    loop {
        let v = Vector::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let n = v.length();
        if n > 0.1 && n <= 1.0 {
            return v / n;
        }
    }
}

/// How deep `colliders` (on the body at `body_pose`) overlap `other`, m (0 when apart).
fn overlap_depth(
    world: &PhysicsWorld,
    colliders: &[ColliderHandle],
    body_pose: &Pose,
    other: &[ColliderHandle],
) -> f32 {
    let mut depth = 0.0f32;
    for &c in colliders {
        let co = &world.colliders[c];
        let rel = co.position_wrt_parent().copied().unwrap_or_default();
        let pose = *body_pose * rel;
        for &o in other {
            let t = &world.colliders[o];
            if let Ok(Some(c)) = query::contact(&pose, co.shape(), t.position(), t.shape(), 0.0) {
                depth = depth.max(-c.dist);
            }
        }
    }
    depth
}

/// Whether `colliders` (on the body at `body_pose`) overlap `other`, deeper than 1 mm.
fn overlaps(
    world: &PhysicsWorld,
    colliders: &[ColliderHandle],
    body_pose: &Pose,
    other: &[ColliderHandle],
) -> bool {
    overlap_depth(world, colliders, body_pose, other) > 1.0e-3
}

/// Whether a collider of `colliders` has a contact with one of `other` (a point within
/// [`TOUCH_DISTANCE`], or an impulse) in the world's narrow phase.
fn in_contact(
    world: &PhysicsWorld,
    colliders: &[ColliderHandle],
    other: &[ColliderHandle],
) -> bool {
    colliders.iter().any(|&c| {
        world.narrow_phase.contact_pairs_with(c).any(|pair| {
            let partner = if pair.collider1 == c {
                pair.collider2
            } else {
                pair.collider1
            };
            other.contains(&partner)
                && pair.manifolds().iter().any(|m| {
                    m.points
                        .iter()
                        .any(|p| p.dist <= TOUCH_DISTANCE || p.data.impulse != 0.0)
                })
        })
    })
}

/// Throws `per_case` objects of every slot at every target at the two speeds under `physics`,
/// from the fixed seed `seed`: the same throws for every setting.
pub(super) fn throw_at_links(
    physics: super::sim::PhysicsConfig,
    per_case: usize,
    seed: u64,
) -> TunnellingCount {
    let (v_max, w_max) = max_throw_speeds();
    let mut env = env_with(physics);
    let pose = env.default_pose();
    let mut rng = Rng::seed_from_u64(seed);
    let mut count = TunnellingCount::default();
    let zero = [0.0f32; super::sim::CATCHER_DOFS];
    for slot in 0..super::objects::NUM_OBJECTS {
        for target in TARGETS {
            for speed in [v_max, 1.5 * v_max] {
                for _ in 0..per_case {
                    let sim: &mut CatchSim = env.sim_mut();
                    sim.reset(&pose);
                    // One step at rest moves the colliders to the links' poses.
                    sim.step(&zero);
                    let target_colliders = sim.link_colliders(target);
                    assert!(!target_colliders.is_empty(), "no link {target}");
                    let aim = sim.world().colliders[target_colliders[0]]
                        .compute_aabb()
                        .center();
                    // A link merged into its parent (a fingertip) is one rigid body with it: a
                    // contact with any collider of that body is a contact with the link.
                    let link_body = sim.world().colliders[target_colliders[0]].parent();
                    let body_colliders: Vec<ColliderHandle> = sim
                        .robot_colliders()
                        .into_iter()
                        .filter(|&c| sim.world().colliders[c].parent() == link_body)
                        .collect();
                    let (body, parts) = sim.object_parts(slot);
                    let parts = parts.to_vec();
                    // The object's reach from its centre of mass (the point its pose moves).
                    let reach = parts
                        .iter()
                        .map(|&c| {
                            let co = &sim.world().colliders[c];
                            let rel = co.position_wrt_parent().copied().unwrap_or_default();
                            rel.translation.length()
                                + co.shape().compute_local_bounding_sphere().radius
                        })
                        .fold(0.0f32, f32::max);
                    let mut obstacles = sim.robot_colliders();
                    obstacles.extend(sim.table_colliders());
                    // A start `reach + 0.15 m` from the target, overlapping nothing.
                    let (start, rot) = loop {
                        let u = random_unit(&mut rng);
                        let start = aim + u * (reach + 0.15);
                        let rot = Rotation::from_scaled_axis(
                            random_unit(&mut rng) * rng.random_range(0.0..std::f32::consts::PI),
                        );
                        let p = Pose::from_parts(start, rot);
                        if !overlaps(sim.world(), &parts, &p, &obstacles) {
                            break (start, rot);
                        }
                    };
                    let dist = (aim - start).length();
                    let flight = dist / speed;
                    // Aimed so that gravity's drop over the flight brings it onto the target.
                    let v = (aim - start) / dist * speed
                        + Vector::new(0.0, 0.0, 0.5 * GRAVITY * flight);
                    let w = random_unit(&mut rng) * rng.random_range(0.0..w_max.max(1e-3));
                    let q = rot.to_array();
                    sim.activate_object(slot, start.to_array(), q, v.to_array(), w.to_array());
                    let mut prev = *sim.world().bodies[body].position();
                    let (mut crossed, mut touched, mut any) = (false, false, false);
                    let mut deepest = 0.0f32;
                    let steps = ((flight + 0.15) * 60.0).ceil() as usize;
                    for _ in 0..steps {
                        sim.step_observed(&zero, |world| {
                            let now = *world.bodies[body].position();
                            touched |= in_contact(world, &parts, &body_colliders);
                            any |= in_contact(world, &parts, &obstacles);
                            for k in 1..=16 {
                                let p = prev.lerp(&now, k as f32 / 16.0);
                                deepest = deepest.max(overlap_depth(
                                    world,
                                    &parts,
                                    &p,
                                    &target_colliders,
                                ));
                            }
                            if !crossed {
                                crossed = (1..=16).any(|k| {
                                    let p = prev.lerp(&now, k as f32 / 16.0);
                                    overlaps(world, &parts, &p, &target_colliders)
                                });
                            }
                            prev = now;
                        });
                        if sim.is_unstable() {
                            break;
                        }
                    }
                    count.throws += 1;
                    count.crossed += usize::from(crossed);
                    count.touched += usize::from(touched);
                    count.touched_anything += usize::from(any);
                    if std::env::var("ZOO_DEBUG_THROWS").is_ok() {
                        eprintln!(
                            "slot {slot} {target} {speed:.1} m/s from {start:?}: crossed {crossed} touched {touched} any {any} deepest {deepest:.4} m"
                        );
                    }
                    count.pass_throughs += usize::from(crossed && !touched);
                }
            }
        }
    }
    count
}

/// The throw speeds are the task's: a uniform throw at ns 1.5 reaches 6.4 m/s at launch, more
/// after falling to the table.
#[test]
fn the_fastest_throw_is_the_task_s() {
    let (v, w) = max_throw_speeds();
    assert!((7.0..8.5).contains(&v), "{v} m/s");
    assert!((18.0..18.5).contains(&w), "{w} rad/s");
}

/// Full CCD (the reference and the default) and soft CCD (`ccd = false, soft_ccd = 0.1`, the
/// cheaper option) let no object through a link; with no anti-tunnelling at all the same throws
/// do pass through, so the test sees tunnelling where it happens.
#[test]
fn full_ccd_and_soft_ccd_stop_every_fast_throw_and_no_ccd_does_not() {
    let full = super::sim::PhysicsConfig::default();
    assert!(
        full.ccd && full.soft_ccd == 0.0,
        "the default is full CCD without soft CCD: {full:?}"
    );
    let soft = super::sim::PhysicsConfig {
        ccd: false,
        soft_ccd: 0.1,
        ..super::sim::PhysicsConfig::default()
    };
    let none = super::sim::PhysicsConfig {
        ccd: false,
        soft_ccd: 0.0,
        ..super::sim::PhysicsConfig::default()
    };
    let f = throw_at_links(full, 1, 7);
    let d = throw_at_links(soft, 1, 7);
    let n = throw_at_links(none, 1, 7);
    eprintln!("full CCD {f:?}\nsoft CCD {d:?}\nno CCD   {n:?}");
    assert_eq!(f.pass_throughs, 0, "full CCD: {f:?}");
    assert_eq!(d.pass_throughs, 0, "soft CCD: {d:?}");
    assert!(
        n.pass_throughs > 0,
        "no CCD let nothing through, so the test cannot see tunnelling: {n:?}"
    );
}

/// Prints the tunnelling counts of the settings in `ZOO_PHYSICS_LIST` (`;`-separated inline
/// tables, e.g. `{ccd = false, soft_ccd = 0.1}; {ccd = true}`), `ZOO_THROWS_PER_CASE` throws per
/// object, target and speed (default 3: 1,080 throws).
#[test]
#[ignore = "measurement: prints tunnelling counts"]
fn tunnelling_probe() {
    let per_case: usize = std::env::var("ZOO_THROWS_PER_CASE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let list =
        std::env::var("ZOO_PHYSICS_LIST").unwrap_or_else(|_| "{ccd = true, soft_ccd = 0.0}".into());
    for item in list.split(';') {
        let physics: super::sim::PhysicsConfig = toml::from_str(
            &item
                .trim()
                .trim_start_matches('{')
                .trim_end_matches('}')
                .replace(',', "\n"),
        )
        .expect("a table of [env.physics] keys");
        let t0 = std::time::Instant::now();
        let c = throw_at_links(physics, per_case, 11);
        eprintln!("{item}: {c:?} ({:.1} s)", t0.elapsed().as_secs_f64());
    }
}

/// The robots' links against the fixed colliders (table and stands), the pairs rapier's
/// automatic CCD tier sweeps: `episodes` episodes of bang-bang torques (every action ±1, a new
/// sign every `hold` env steps, so that the links reach their top speeds) under `physics`. A
/// pass-through is a link whose path through a world step overlaps a fixed collider by more than
/// 1 mm with no contact between the two that step or the next. Returns (link-steps that
/// overlapped, pass-throughs).
pub(super) fn robots_against_the_table(
    physics: super::sim::PhysicsConfig,
    episodes: usize,
    seed: u64,
) -> (usize, usize) {
    let mut env = env_with(physics);
    let mut rng = Rng::seed_from_u64(seed);
    let efforts = env.sim().efforts();
    let pose = env.default_pose();
    let (mut overlapped, mut through) = (0usize, 0usize);
    let hold = 10;
    for _ in 0..episodes {
        let sim = env.sim_mut();
        sim.reset(&pose);
        let links = sim.robot_colliders();
        let table = sim.table_colliders().to_vec();
        let mut prev: Vec<Pose> = links
            .iter()
            .map(|&c| *sim.world().colliders[c].position())
            .collect();
        // Links that overlapped without a contact, waiting one step for the contact to appear.
        let mut pending: Vec<usize> = Vec::new();
        let mut tau = [0.0f32; super::sim::CATCHER_DOFS];
        for step in 0..150 {
            if step % hold == 0 {
                for (t, e) in tau.iter_mut().zip(&efforts) {
                    *t = if rng.random_bool(0.5) { *e } else { -*e };
                }
            }
            sim.step_observed(&tau, |world| {
                let mut still = Vec::new();
                for &i in &pending {
                    if !in_contact(world, &links[i..=i], &table) {
                        through += 1;
                    }
                }
                for (i, &c) in links.iter().enumerate() {
                    let co = &world.colliders[c];
                    let now = *co.position();
                    let deep = (1..=8).any(|k| {
                        let p = prev[i].lerp(&now, k as f32 / 8.0);
                        table.iter().any(|&t| {
                            let tc = &world.colliders[t];
                            matches!(
                                query::contact(&p, co.shape(), tc.position(), tc.shape(), 0.0),
                                Ok(Some(x)) if x.dist < -1.0e-3
                            )
                        })
                    });
                    if deep {
                        overlapped += 1;
                        if !in_contact(world, &links[i..=i], &table) {
                            still.push(i);
                        }
                    }
                    prev[i] = now;
                }
                pending = still;
            });
            if sim.is_unstable() {
                break;
            }
        }
    }
    (overlapped, through)
}

/// Prints [`robots_against_the_table`] with and without rapier's CCD tier
/// (`ZOO_EPISODES`, default 200).
#[test]
#[ignore = "measurement: prints robot-table tunnelling counts"]
fn robot_tunnelling_probe() {
    let episodes: usize = std::env::var("ZOO_EPISODES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    for (name, ccd, soft) in [("full CCD", true, 0.0), ("soft CCD only", false, 0.1)] {
        let physics = super::sim::PhysicsConfig {
            ccd,
            soft_ccd: soft,
            ..super::sim::PhysicsConfig::default()
        };
        let t0 = std::time::Instant::now();
        let (o, p) = robots_against_the_table(physics, episodes, 5);
        eprintln!(
            "{name}: {episodes} episodes, {o} link-steps overlapping the table, {p} pass-throughs ({:.1} s)",
            t0.elapsed().as_secs_f64()
        );
    }
}

/// A run made before `soft_ccd` existed (its `config.toml`'s `[env.physics]` as zoo wrote it then)
/// resumes with the physics it was trained with, full CCD and no soft CCD (today's default too),
/// and one trained under soft CCD keeps it: every key is in its `config.toml`.
#[test]
fn a_config_without_soft_ccd_keeps_the_physics_it_was_trained_with() {
    let keys = "bvh_optimization = false\ncollision_per_substep = true\n\
         dense_multibody_dynamics = false\nfriction = 1.0\nmerge_fixed_links = true\n\
         pgs_iterations = 1\nprediction_distance = 0.002\nsemi_implicit_coriolis = true\n\
         substeps = 2\n";
    let before: super::sim::PhysicsConfig = toml::from_str(&format!("ccd = true\n{keys}")).unwrap();
    assert!(before.ccd);
    assert_eq!(before.soft_ccd, 0.0);
    let soft: super::sim::PhysicsConfig =
        toml::from_str(&format!("ccd = false\nsoft_ccd = 0.1\n{keys}")).unwrap();
    assert!(!soft.ccd);
    assert_eq!(soft.soft_ccd, 0.1);
    let now = super::sim::PhysicsConfig::default();
    assert!(now.ccd);
    assert_eq!(now.soft_ccd, 0.0);
}
