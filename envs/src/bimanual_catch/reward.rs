//! Rewards (MISSION §10) as named reward terms over [`CatchCtx`].
//!
//! Catcher terms (`[env.rewards]`, r_catch): `hand_dist`, `goal`, `finger_contact`, `arm_contact`,
//! `catcher_action`, plus every reward-term plugin registered for `bimanual-catch`. Thrower terms
//! (`[env.thrower_rewards]`, r_throw): `object_velocity`, `thrower_action`. Terms return unweighted
//! values; the sign lives in the weight (e.g. `arm_contact = -0.5`).

use super::sim::CATCHER_DOFS;
use zoo_core::RewardTerm;
use zoo_core::reward::FnTerm;

/// What reward terms see after a step: the active object, the grip sites, contacts, joint
/// velocities and the thrower's action. Public so that reward-term plugins can be written against it.
#[derive(Clone, Debug, PartialEq)]
pub struct CatchCtx {
    /// Slot of the active object.
    pub object_id: usize,
    /// Active object position, m.
    pub object_pos: [f32; 3],
    /// Active object orientation, quaternion xyzw.
    pub object_quat: [f32; 4],
    /// Active object linear velocity, m/s.
    pub object_linvel: [f32; 3],
    /// Active object angular velocity, rad/s.
    pub object_angvel: [f32; 3],
    /// Left grip site position, m.
    pub left_grip: [f32; 3],
    /// Right grip site position, m.
    pub right_grip: [f32; 3],
    /// The goal point g, m.
    pub goal: [f32; 3],
    /// Fingertips (0..4) touching anything, per hand (left, right).
    pub tip_contacts: [u32; 2],
    /// Arm links base..wrist_3 (0..7) touching anything, per arm (left, right).
    pub arm_contacts: [u32; 2],
    /// All 44 joint velocities, rad/s (catcher action order).
    pub joint_velocities: [f32; CATCHER_DOFS],
    /// The catcher's action, clamped to [−1, 1].
    pub catcher_action: [f32; CATCHER_DOFS],
    /// The thrower's action, clamped to [−1, 1] (zeros in the single-agent env).
    pub thrower_action: [f32; 6],
    /// Whether this step threw the object (the first step of an episode).
    pub throwing_step: bool,
}

fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn norm(a: &[f32]) -> f32 {
    a.iter().map(|x| x * x).sum::<f32>().sqrt()
}

/// `0.5·exp(−10·d(p_o, p_L)) + 0.5·exp(−10·d(p_o, p_R))`.
#[must_use]
pub fn hand_dist(c: &CatchCtx) -> f32 {
    0.5 * (-10.0 * dist(c.object_pos, c.left_grip)).exp()
        + 0.5 * (-10.0 * dist(c.object_pos, c.right_grip)).exp()
}

/// `exp(−10·d(g, p_o))`.
#[must_use]
pub fn goal(c: &CatchCtx) -> f32 {
    (-10.0 * dist(c.goal, c.object_pos)).exp()
}

/// Mean over the two hands of (fingertips touching anything) / 4.
#[must_use]
pub fn finger_contact(c: &CatchCtx) -> f32 {
    (c.tip_contacts[0] + c.tip_contacts[1]) as f32 / 8.0
}

/// Mean over the two arms of (arm links touching anything) / 7.
#[must_use]
pub fn arm_contact(c: &CatchCtx) -> f32 {
    (c.arm_contacts[0] + c.arm_contacts[1]) as f32 / 14.0
}

/// Sum of |joint velocity| over all 44 joints.
#[must_use]
pub fn catcher_action(c: &CatchCtx) -> f32 {
    c.joint_velocities.iter().map(|v| v.abs()).sum()
}

/// `0.5·(1 − exp(−5·|v|·[vx ≤ 0])) + 0.5·(1 − exp(−5·|ω|))`.
#[must_use]
pub fn object_velocity(c: &CatchCtx) -> f32 {
    let v = if c.object_linvel[0] <= 0.0 {
        norm(&c.object_linvel)
    } else {
        0.0
    };
    0.5 * (1.0 - (-5.0 * v).exp()) + 0.5 * (1.0 - (-5.0 * norm(&c.object_angvel)).exp())
}

/// `0.5·tanh(σ·|a[0:3]|) + 0.5·tanh(σ·|a[3:6]|)`, σ = +1 on the throwing step, −1 otherwise.
#[must_use]
pub fn thrower_action(c: &CatchCtx) -> f32 {
    let s = if c.throwing_step { 1.0 } else { -1.0 };
    0.5 * (s * norm(&c.thrower_action[0..3])).tanh()
        + 0.5 * (s * norm(&c.thrower_action[3..6])).tanh()
}

/// The built-in catcher terms.
#[must_use]
pub fn catcher_terms() -> Vec<Box<dyn RewardTerm<CatchCtx>>> {
    vec![
        Box::new(FnTerm::new("hand_dist", hand_dist)),
        Box::new(FnTerm::new("goal", goal)),
        Box::new(FnTerm::new("finger_contact", finger_contact)),
        Box::new(FnTerm::new("arm_contact", arm_contact)),
        Box::new(FnTerm::new("catcher_action", catcher_action)),
    ]
}

/// The built-in thrower terms.
#[must_use]
pub fn thrower_terms() -> Vec<Box<dyn RewardTerm<CatchCtx>>> {
    vec![
        Box::new(FnTerm::new("object_velocity", object_velocity)),
        Box::new(FnTerm::new("thrower_action", thrower_action)),
    ]
}
