//! Observations (MISSION §8), written from a [`SceneState`]: f32, world frame, quaternions xyzw.
//!
//! Catcher (253): left arm q (6), right arm q (6), left finger q (16), right finger q (16), the 15
//! objects' positions (15 x 3, object-major), orientations (15 x 4), object − left grip site
//! (15 x 3), object − right grip site (15 x 3), left grip site position (3) and quaternion (4),
//! right grip site position (3) and quaternion (4). With `obs_velocities` the catcher's
//! observation continues with the joint velocities (44, in the order of the q block above) and the
//! objects' linear (15 x 3) and angular (15 x 3) velocities (+134). With `obs_active_object` it
//! ends with the thrown object's own block, the same values as its slot: position (3),
//! orientation (4), object − left grip site (3), object − right grip site (3) (+13).
//! Thrower: the catcher's observation + the episode-start flag (1 on the first observation of an
//! episode, else 0). The global state for centralised critics is the thrower's observation.

use super::objects::NUM_OBJECTS;
use super::sim::{ROBOT_DOFS, SceneState, staging_position};
use zoo_core::{ObsSlots, SlotAbsence, SlotBlock};

/// Catcher observation size without velocities.
pub const CATCHER_OBS: usize = 253;
/// Extra entries with `obs_velocities`.
pub const VELOCITY_OBS: usize = 2 * ROBOT_DOFS + NUM_OBJECTS * 6;

/// Offsets of the blocks of the catcher observation.
pub mod layout {
    /// Left arm q.
    pub const LEFT_ARM_Q: usize = 0;
    /// Right arm q.
    pub const RIGHT_ARM_Q: usize = 6;
    /// Left finger q.
    pub const LEFT_FINGER_Q: usize = 12;
    /// Right finger q.
    pub const RIGHT_FINGER_Q: usize = 28;
    /// Object positions.
    pub const OBJ_POS: usize = 44;
    /// Object orientations.
    pub const OBJ_QUAT: usize = 89;
    /// Object − left grip site.
    pub const OBJ_MINUS_LEFT: usize = 149;
    /// Object − right grip site.
    pub const OBJ_MINUS_RIGHT: usize = 194;
    /// Left grip site position then quaternion.
    pub const LEFT_GRIP: usize = 239;
    /// Right grip site position then quaternion.
    pub const RIGHT_GRIP: usize = 246;
}

/// Extra entries with `obs_active_object`.
pub const ACTIVE_OBJECT_OBS: usize = 13;

/// Size of the catcher observation.
#[must_use]
pub fn catcher_dim(velocities: bool, active_object: bool) -> usize {
    CATCHER_OBS
        + if velocities { VELOCITY_OBS } else { 0 }
        + if active_object { ACTIVE_OBJECT_OBS } else { 0 }
}

/// The 15 object slots of the catcher's (and thrower's) observation, for networks that share
/// weights over objects: each object's position, orientation, object − left grip site and
/// object − right grip site, then (with `velocities`) its linear and angular velocity. The
/// `obs_active_object` block is not a slot (it repeats the thrown one). A slot whose position is
/// its object's staging pose is a parked object ([`ObsSlots::absent`]).
#[must_use]
pub fn object_slots(velocities: bool) -> ObsSlots {
    use layout::*;
    let block = |offset, width| SlotBlock { offset, width };
    let mut blocks = vec![
        block(OBJ_POS, 3),
        block(OBJ_QUAT, 4),
        block(OBJ_MINUS_LEFT, 3),
        block(OBJ_MINUS_RIGHT, 3),
    ];
    if velocities {
        blocks.push(block(CATCHER_OBS + 2 * ROBOT_DOFS, 3));
        blocks.push(block(CATCHER_OBS + 2 * ROBOT_DOFS + NUM_OBJECTS * 3, 3));
    }
    ObsSlots {
        count: NUM_OBJECTS,
        blocks,
        // A parked object sits at its staging pose (the position block, block 0).
        absent: Some(SlotAbsence {
            block: 0,
            values: (0..NUM_OBJECTS).flat_map(staging_position).collect(),
        }),
    }
}

fn joint_block(src: &[f32; 2 * ROBOT_DOFS], out: &mut [f32]) {
    out[0..6].copy_from_slice(&src[0..6]);
    out[6..12].copy_from_slice(&src[ROBOT_DOFS..ROBOT_DOFS + 6]);
    out[12..28].copy_from_slice(&src[6..ROBOT_DOFS]);
    out[28..44].copy_from_slice(&src[ROBOT_DOFS + 6..]);
}

/// Writes the catcher observation into `out` (length [`catcher_dim`]); `active_object` is the
/// thrown object's slot when its block is appended.
pub fn write_catcher(
    s: &SceneState,
    velocities: bool,
    active_object: Option<usize>,
    out: &mut [f32],
) {
    use layout::*;
    joint_block(&s.q, &mut out[..44]);
    for k in 0..NUM_OBJECTS {
        let p = s.obj_pos[k];
        out[OBJ_POS + 3 * k..OBJ_POS + 3 * k + 3].copy_from_slice(&p);
        out[OBJ_QUAT + 4 * k..OBJ_QUAT + 4 * k + 4].copy_from_slice(&s.obj_quat[k]);
        for d in 0..3 {
            out[OBJ_MINUS_LEFT + 3 * k + d] = p[d] - s.grip_pos[0][d];
            out[OBJ_MINUS_RIGHT + 3 * k + d] = p[d] - s.grip_pos[1][d];
        }
    }
    for (side, off) in [(0, LEFT_GRIP), (1, RIGHT_GRIP)] {
        out[off..off + 3].copy_from_slice(&s.grip_pos[side]);
        out[off + 3..off + 7].copy_from_slice(&s.grip_quat[side]);
    }
    if velocities {
        let v = &mut out[CATCHER_OBS..CATCHER_OBS + VELOCITY_OBS];
        joint_block(&s.qd, &mut v[..44]);
        for k in 0..NUM_OBJECTS {
            v[44 + 3 * k..44 + 3 * k + 3].copy_from_slice(&s.obj_linvel[k]);
            v[44 + 45 + 3 * k..44 + 45 + 3 * k + 3].copy_from_slice(&s.obj_angvel[k]);
        }
    }
    if let Some(k) = active_object {
        let start = catcher_dim(velocities, false);
        let a = &mut out[start..start + ACTIVE_OBJECT_OBS];
        a[0..3].copy_from_slice(&s.obj_pos[k]);
        a[3..7].copy_from_slice(&s.obj_quat[k]);
        for d in 0..3 {
            a[7 + d] = s.obj_pos[k][d] - s.grip_pos[0][d];
            a[10 + d] = s.obj_pos[k][d] - s.grip_pos[1][d];
        }
    }
}
