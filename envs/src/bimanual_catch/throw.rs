//! Throws (MISSION §7): where the object starts and how it flies. Plain data, no physics.

use rand::Rng as _;
use zoo_core::rng::Rng;

/// Object start pose and velocity of one throw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Throw {
    /// Start position, m.
    pub pos: [f32; 3],
    /// Start orientation (yaw only), quaternion xyzw.
    pub quat: [f32; 4],
    /// Linear velocity, m/s.
    pub linvel: [f32; 3],
    /// Angular velocity, rad/s.
    pub angvel: [f32; 3],
}

fn u(rng: &mut Rng) -> f64 {
    rng.random::<f64>()
}

/// Start position and yaw: x = 0.58 + 0.125·ns·(U−0.5), y = 0.5·ns·(U−0.5), z = 1.5 + 0.5·ns·(U−0.5),
/// yaw = 1.57·ns·(U−0.5). Re-sampled (up to 1000 times, then lifted) while the object would start
/// below `min_z` (MISSION §7: the gymball can).
fn start(rng: &mut Rng, ns: f64, min_z: f64) -> ([f32; 3], [f32; 4]) {
    let mut last = None;
    for _ in 0..1000 {
        let x = 0.58 + 0.125 * ns * (u(rng) - 0.5);
        let y = 0.5 * ns * (u(rng) - 0.5);
        let z = 1.5 + 0.5 * ns * (u(rng) - 0.5);
        let yaw = 1.57 * ns * (u(rng) - 0.5);
        let q = [0.0, 0.0, (yaw / 2.0).sin() as f32, (yaw / 2.0).cos() as f32];
        if z >= min_z {
            return ([x as f32, y as f32, z as f32], q);
        }
        last = Some(([x as f32, y as f32, min_z as f32], q));
    }
    last.expect("at least one sample")
}

/// The sign fix of both throws: vx = −|vx| − 1, vz = |vz| + 1.
fn fix(v: [f64; 3]) -> [f64; 3] {
    [-v[0].abs() - 1.0, v[1], v[2].abs() + 1.0]
}

/// The uniform throw at noise scale `ns`: v = ns·[5, 2, 4]·(U−0.5) with the sign fix, ω = 10·ns·(U−0.5).
/// `min_z` is the lowest allowed start height (the failure height).
pub fn uniform(rng: &mut Rng, ns: f64, min_z: f64) -> Throw {
    let (pos, quat) = start(rng, ns, min_z);
    let v = fix([
        ns * 5.0 * (u(rng) - 0.5),
        ns * 2.0 * (u(rng) - 0.5),
        ns * 4.0 * (u(rng) - 0.5),
    ]);
    let w = [
        10.0 * ns * (u(rng) - 0.5),
        10.0 * ns * (u(rng) - 0.5),
        10.0 * ns * (u(rng) - 0.5),
    ];
    Throw {
        pos,
        quat,
        linvel: v.map(|x| x as f32),
        angvel: w.map(|x| x as f32),
    }
}

/// The base of the adversarial throw (ns = 1): v = [5, 0, 4]·(U−0.5) with the sign fix (vy = 0),
/// ω = 1.0·(U−0.5); the thrower's action is added by [`add_thrower_action`].
pub fn adversarial_base(rng: &mut Rng, min_z: f64) -> Throw {
    let (pos, quat) = start(rng, 1.0, min_z);
    let v = fix([5.0 * (u(rng) - 0.5), 0.0, 4.0 * (u(rng) - 0.5)]);
    let w = [u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5];
    Throw {
        pos,
        quat,
        linvel: v.map(|x| x as f32),
        angvel: w.map(|x| x as f32),
    }
}

/// Adds the thrower's action (clamped to [−1, 1]): v += 1.0·a[0..3] m/s, ω += 10·a[3..6] rad/s.
#[must_use]
pub fn add_thrower_action(mut t: Throw, a: &[f32; 6]) -> Throw {
    for i in 0..3 {
        t.linvel[i] += a[i];
        t.angvel[i] += 10.0 * a[3 + i];
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn uniform_ranges_follow_mission() {
        let mut rng = Rng::seed_from_u64(3);
        for _ in 0..2000 {
            let t = uniform(&mut rng, 1.0, 0.0);
            assert!(
                (0.5175..=0.6425).contains(&t.pos[0])
                    && t.pos[1].abs() <= 0.25
                    && (1.25..=1.75).contains(&t.pos[2])
            );
            assert!(
                (-3.5..=-1.0).contains(&t.linvel[0])
                    && t.linvel[1].abs() <= 1.0
                    && (1.0..=3.0).contains(&t.linvel[2])
            );
            assert!(t.angvel.iter().all(|w| w.abs() <= 5.0));
            let b = adversarial_base(&mut rng, 0.0);
            assert_eq!(b.linvel[1], 0.0);
            assert!(b.angvel.iter().all(|w| w.abs() <= 0.5));
        }
    }

    #[test]
    fn low_spawns_are_resampled() {
        let mut rng = Rng::seed_from_u64(4);
        for _ in 0..500 {
            assert!(uniform(&mut rng, 1.0, 1.335).pos[2] >= 1.335);
        }
    }
}
