//! The two early outs zoo added to parry's support-map nonlinear shape cast (the CCD fallback
//! rapier uses for the catch's cylinders; `vendor/parry3d/PATCHES.md`), checked against the
//! unpatched computation on the shapes and speeds of the catch scene.
//!
//! The early outs are process-wide switches, so this file is its own test binary with one test:
//! no other test steps physics while it turns them off and on.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::parry::math::{Pose, Vector};
use rapier3d::parry::query::details::{nonlinear_cast_early_outs, set_nonlinear_cast_early_outs};
use rapier3d::parry::query::{DefaultQueryDispatcher, NonlinearRigidMotion, QueryDispatcher};
use rapier3d::parry::shape::{Capsule, Cuboid, Cylinder, Shape};

/// One world substep of the catch (1/120 s), the interval rapier's CCD casts over.
const DT: f32 = 1.0 / 120.0;

/// A shape the size of a thrown object (a pen to a pot).
fn object_shape(rng: &mut ChaCha8Rng) -> Box<dyn Shape> {
    match rng.random_range(0..3) {
        0 => Box::new(Cylinder::new(
            rng.random_range(0.01..0.15),
            rng.random_range(0.005..0.08),
        )),
        1 => Box::new(Capsule::new_y(
            rng.random_range(0.01..0.12),
            rng.random_range(0.005..0.05),
        )),
        _ => Box::new(Cuboid::new(Vector::new(
            rng.random_range(0.005..0.1),
            rng.random_range(0.005..0.1),
            rng.random_range(0.005..0.1),
        ))),
    }
}

/// A shape the size of a robot link (a finger phalanx to a forearm).
fn link_shape(rng: &mut ChaCha8Rng) -> Box<dyn Shape> {
    match rng.random_range(0..3) {
        0 => Box::new(Cuboid::new(Vector::new(
            rng.random_range(0.005..0.06),
            rng.random_range(0.005..0.06),
            rng.random_range(0.005..0.12),
        ))),
        1 => Box::new(Capsule::new_y(
            rng.random_range(0.01..0.15),
            rng.random_range(0.01..0.05),
        )),
        _ => Box::new(Cylinder::new(
            rng.random_range(0.01..0.1),
            rng.random_range(0.01..0.05),
        )),
    }
}

fn unit(rng: &mut ChaCha8Rng) -> Vector {
    loop {
        let v = Vector::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if v.length() > 0.1 && v.length() <= 1.0 {
            return v.normalize();
        }
    }
}

fn random_rotation(rng: &mut ChaCha8Rng) -> Vector {
    unit(rng) * rng.random_range(0.0..std::f32::consts::PI)
}

/// One pair: the object moving (up to 4 m/s and 15 rad/s, about a point inside it), the link at
/// rest as rapier poses CCD targets, or moving too in a quarter of the cases.
struct Case {
    object: Box<dyn Shape>,
    link: Box<dyn Shape>,
    motion1: NonlinearRigidMotion,
    motion2: NonlinearRigidMotion,
}

/// A random pair near contact (rejection sampling): overlapping at the start in about a third of
/// the cases, otherwise at most 1.5 times as far apart as the bound on their points' relative
/// speed lets them close in a substep, plus 2 mm, so that many of them meet.
fn random_case(rng: &mut ChaCha8Rng) -> Case {
    loop {
        let object = object_shape(rng);
        let link = link_shape(rng);
        let r1 = object.compute_local_bounding_sphere().radius;
        let r2 = link.compute_local_bounding_sphere().radius;
        let gap = rng.random_range(0.0..(r1 + r2 + 0.04));
        let pose1 = Pose::new(Vector::ZERO, random_rotation(rng));
        let pose2 = Pose::new(unit(rng) * gap, random_rotation(rng));
        let speed = if rng.random_bool(0.5) {
            rng.random_range(0.0..0.8)
        } else {
            rng.random_range(0.0..4.0)
        };
        let center = unit(rng) * rng.random_range(0.0..0.5 * r1);
        let motion1 = NonlinearRigidMotion::new(
            pose1,
            center,
            unit(rng) * speed,
            unit(rng) * rng.random_range(0.0..15.0),
        );
        let motion2 = if rng.random_bool(0.25) {
            NonlinearRigidMotion::new(
                pose2,
                Vector::ZERO,
                unit(rng) * rng.random_range(0.0..1.0),
                unit(rng) * rng.random_range(0.0..5.0),
            )
        } else {
            NonlinearRigidMotion::constant_position(pose2)
        };
        let start = DefaultQueryDispatcher
            .distance(&pose1.inv_mul(&pose2), object.as_ref(), link.as_ref())
            .expect("convex shapes")
            .distance;
        let mut keep = |case: &Case, start: f32| {
            if start <= 0.0 {
                rng.random_bool(0.4)
            } else {
                start < 1.5 * closing_speed(case) * DT + 0.002
            }
        };
        let case = Case {
            object,
            link,
            motion1,
            motion2,
        };
        if keep(&case, start) {
            return case;
        }
    }
}

/// The cast as rapier's CCD runs it (directional, not stopping at a penetration), printed bit for
/// bit (`Debug` of `f32` round-trips).
fn cast(case: &Case, early_outs: (bool, bool)) -> Option<String> {
    set_nonlinear_cast_early_outs(early_outs.0, early_outs.1);
    DefaultQueryDispatcher
        .cast_shapes_nonlinear(
            &case.motion1,
            case.object.as_ref(),
            &case.motion2,
            case.link.as_ref(),
            0.0,
            DT,
            false,
        )
        .expect("support-map shapes are supported")
        .map(|hit| format!("{hit:?}"))
}

/// A bound on how fast any point of one shape moves relative to the other: each motion's linear
/// speed plus its angular speed times its shape's reach from the rotation centre.
fn closing_speed(case: &Case) -> f32 {
    let reach = |m: &NonlinearRigidMotion, shape: &dyn Shape| {
        let s = shape.compute_local_bounding_sphere();
        m.linvel.length() + m.angvel.length() * ((s.center - m.local_center).length() + s.radius)
    };
    reach(&case.motion1, case.object.as_ref()) + reach(&case.motion2, case.link.as_ref())
}

/// Whether the shapes touch during the substep: the exact distance at 51 times over it reaches
/// zero, at the start or after a time at which it was small enough to close by then. parry's
/// distance query now and then reports zero for two cylinders still millimetres apart (GJK on
/// curved shapes), a drop faster than any of their points moves; such a zero is not a touch.
fn touches_during_substep(case: &Case) -> bool {
    let speed = closing_speed(case) * 1.01;
    // The last positive distance and its time: a zero counts if the shapes could have closed
    // that distance since.
    let (mut last, mut last_t) = (0.0f32, 0.0f32);
    for i in 0..=50 {
        let t = DT * i as f32 / 50.0;
        let p1 = case.motion1.position_at_time(t);
        let p2 = case.motion2.position_at_time(t);
        let d = DefaultQueryDispatcher
            .distance(&p1.inv_mul(&p2), case.object.as_ref(), case.link.as_ref())
            .expect("convex shapes")
            .distance;
        if d > 0.0 {
            (last, last_t) = (d, t);
        } else if last <= speed * (t - last_t) + 1.0e-5 {
            return true;
        }
    }
    false
}

#[test]
fn the_nonlinear_cast_early_outs_keep_every_impact_of_the_unpatched_cast() {
    assert_eq!(
        nonlinear_cast_early_outs(),
        (true, true),
        "both on by default"
    );
    let mut rng = ChaCha8Rng::seed_from_u64(33);
    let n = 5_000;
    let (mut penetrating, mut hits, mut touching_hits, mut spurious) = (0, 0, 0, 0);
    for i in 0..n {
        let case = random_case(&mut rng);
        let unpatched = cast(&case, (false, false));
        let patch1 = cast(&case, (true, false));
        let both = cast(&case, (true, true));
        let p1 = case.motion1.position_at_time(0.0);
        let p2 = case.motion2.position_at_time(0.0);
        if DefaultQueryDispatcher
            .intersection_test(&p1.inv_mul(&p2), case.object.as_ref(), case.link.as_ref())
            .expect("convex shapes")
            .intersecting
        {
            penetrating += 1;
        }
        // Patch 1 changes no result, bit for bit.
        assert_eq!(patch1, unpatched, "case {i}: patch 1 changed the cast");
        if unpatched.is_some() {
            hits += 1;
        }
        if touches_during_substep(&case) {
            // Shapes that touch during the substep: patch 2 returns the unpatched impact.
            assert_eq!(
                both, unpatched,
                "case {i}: patch 2 changed a touching pair's cast"
            );
            if unpatched.is_some() {
                touching_hits += 1;
            }
        } else if both != unpatched {
            // Patch 2 differs only by dropping an impact of shapes that never touch (the impacts
            // the unpatched cast reports for them follow the distance query's false zeros).
            assert!(
                both.is_none() && unpatched.is_some(),
                "case {i}: patch 2 added an impact: {both:?} against {unpatched:?}"
            );
            spurious += 1;
        }
    }
    set_nonlinear_cast_early_outs(true, true);
    println!(
        "{n} casts: {penetrating} start penetrating, {hits} unpatched impacts ({touching_hits} of \
         touching shapes), {spurious} impacts of shapes that never touch dropped by patch 2"
    );
    // The cases cover both early outs' ground: penetrating starts, and impacts patch 2 must keep.
    assert!(penetrating > n / 10, "{penetrating} penetrating starts");
    assert!(
        touching_hits > n / 40,
        "{touching_hits} impacts of touching shapes"
    );
}
