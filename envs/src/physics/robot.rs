//! A robot loaded as one rapier multibody: its moving joints, links and colliders.
//!
//! Joint actuation. Multibodies have no joint-torque call. Two equivalent ways to apply a joint
//! torque τ are offered:
//! - [`Robot::apply_link_torques`]: τ·axis on the child link and −τ·axis on the parent link (an exact
//!   generalised force on that DOF), held until replaced or cleared;
//! - [`Robot::set_actuation`]: a torque-bounded velocity constraint per DOF (a rapier joint motor
//!   with target velocity sign(τ)·v_max, stiffness 0, very large damping and maximum force |τ|). Below
//!   the velocity limit the constraint saturates and applies exactly τ; it never drives the joint
//!   beyond v_max, and it is solved inside every solver substep. This is how zoo enforces the joint
//!   velocity limits *within* a substep (MISSION §2: without them a 0.01 kg finger link under
//!   0.7 N·m gains hundreds of rad/s per 1/120 s substep); [`Robot::clamp_velocities`] then clamps
//!   what contacts may still push past the limit.

use rapier3d::prelude::*;

/// One moving (revolute) joint of a robot, with the limits zoo reads from the URDF.
#[derive(Clone, Debug)]
pub struct ActuatedJoint {
    /// URDF joint name.
    pub name: String,
    /// Lower position limit, rad (−∞ for a continuous joint).
    pub lower: f32,
    /// Upper position limit, rad (+∞ for a continuous joint).
    pub upper: f32,
    /// Effort limit, N·m.
    pub effort: f32,
    /// Velocity limit, rad/s.
    pub velocity: f32,
    /// Viscous damping, N·m·s/rad (URDF `<dynamics damping>`, 0 when absent).
    pub damping: f32,
    /// Index of the child link in the multibody.
    pub link_id: usize,
    /// Index of the DOF in the multibody's generalised coordinates.
    pub dof: usize,
    /// Child link body.
    pub child: RigidBodyHandle,
    /// Parent link body.
    pub parent: RigidBodyHandle,
    /// Joint axis in the child link's frame.
    pub axis_in_child: Vector,
}

/// The handles of a robot inserted into a [`PhysicsWorld`], filled in by
/// [`load_robot`](super::urdf::load_robot).
#[derive(Clone, Debug)]
pub struct Robot {
    pub(super) name: String,
    pub(super) multibody: MultibodyIndex,
    pub(super) joints: Vec<ActuatedJoint>,
    pub(super) links: Vec<(String, RigidBodyHandle)>,
    pub(super) colliders: Vec<(String, ColliderHandle)>,
    pub(super) frames: Vec<(String, RigidBodyHandle, Pose)>,
    /// Scratch buffer for the joint displacements (empty until first used).
    pub(super) disp: Vec<f32>,
}

/// The revolute coordinate of a multibody joint (rapier-urdf aligns the joint's local x with the
/// URDF axis, so the DOF is the angular x coordinate).
const ANG_X: usize = 3;
/// Damping of the velocity constraint used by [`Robot::set_actuation`]: large enough that the
/// constraint is hard (its softness 1/(dt·D) is about 1e-4).
const MOTOR_DAMPING: f32 = 1.0e6;

impl Robot {
    /// The frame of URDF link `name`, as (body carrying it, pose in that body): the link's own body
    /// with the identity, or for a link merged into its parent the parent's body and the offset.
    #[must_use]
    pub fn frame(&self, name: &str) -> Option<(RigidBodyHandle, Pose)> {
        self.frames
            .iter()
            .find(|(n, _, _)| n == name)
            .map(|(_, h, p)| (*h, *p))
    }

    /// World pose of URDF link `name` (see [`Robot::frame`]).
    #[must_use]
    pub fn frame_pose(&self, world: &PhysicsWorld, name: &str) -> Option<Pose> {
        let (h, p) = self.frame(name)?;
        Some(*world.bodies.get(h)?.position() * p)
    }

    /// The URDF robot name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The moving joints, in URDF order.
    #[must_use]
    pub fn joints(&self) -> &[ActuatedJoint] {
        &self.joints
    }

    /// Number of moving joints.
    #[must_use]
    pub fn num_joints(&self) -> usize {
        self.joints.len()
    }

    /// Index of the joint called `name`.
    #[must_use]
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The body of the link called `name` (a link that has a body of its own, not a merged one).
    #[must_use]
    pub fn link(&self, name: &str) -> Option<RigidBodyHandle> {
        self.links.iter().find(|(n, _)| n == name).map(|(_, h)| *h)
    }

    /// Every link (name, body), in URDF order.
    #[must_use]
    pub fn links(&self) -> &[(String, RigidBodyHandle)] {
        &self.links
    }

    /// Every collider with the name of the URDF link it belongs to (merged links keep their names).
    #[must_use]
    pub fn colliders(&self) -> &[(String, ColliderHandle)] {
        &self.colliders
    }

    /// The robot's multibody.
    #[must_use]
    pub fn multibody_index(&self) -> MultibodyIndex {
        self.multibody
    }

    fn multibody<'a>(&self, world: &'a PhysicsWorld) -> &'a Multibody {
        &world.multibody_joints[self.multibody]
    }

    pub(crate) fn apply_damping(&self, world: &mut PhysicsWorld) {
        let Some(mb) = world.multibody_joints.get_multibody_mut(self.multibody) else {
            return;
        };
        let damping = mb.damping_mut();
        for j in &self.joints {
            damping[j.dof] = j.damping;
        }
    }

    /// Sets the joint positions (clamped into their limits) and velocities, and moves the links there.
    ///
    /// # Panics
    /// If a slice's length differs from [`Robot::num_joints`].
    pub fn set_joint_state(&mut self, world: &mut PhysicsWorld, q: &[f32], qd: &[f32]) {
        assert_eq!(q.len(), self.joints.len(), "one position per joint");
        assert_eq!(qd.len(), self.joints.len(), "one velocity per joint");
        let Some(mb) = world.multibody_joints.get_multibody_mut(self.multibody) else {
            return;
        };
        self.disp.clear();
        self.disp.resize(mb.ndofs(), 0.0);
        for (j, &target) in self.joints.iter().zip(q) {
            let current = mb.link(j.link_id).map_or(0.0, |l| l.joint.coords()[ANG_X]);
            self.disp[j.dof] = target.clamp(j.lower, j.upper) - current;
        }
        mb.apply_displacements(&self.disp);
        {
            let mut v = mb.generalized_velocity_mut();
            v.fill(0.0);
            for (j, &w) in self.joints.iter().zip(qd) {
                v[j.dof] = w;
            }
        }
        mb.forward_kinematics(&world.bodies, false);
        mb.update_rigid_bodies(&mut world.bodies, true);
        for (_, h) in &self.links {
            if let Some(rb) = world.bodies.get_mut(*h) {
                rb.set_linvel(Vector::ZERO, false);
                rb.set_angvel(Vector::ZERO, false);
                rb.reset_forces(false);
                rb.reset_torques(false);
            }
        }
    }

    /// Writes the joint positions, rad, into `out`.
    pub fn joint_positions(&self, world: &PhysicsWorld, out: &mut [f32]) {
        let mb = self.multibody(world);
        for (j, o) in self.joints.iter().zip(out.iter_mut()) {
            *o = mb.link(j.link_id).map_or(0.0, |l| l.joint.coords()[ANG_X]);
        }
    }

    /// Writes the joint velocities, rad/s, into `out`.
    pub fn joint_velocities(&self, world: &PhysicsWorld, out: &mut [f32]) {
        let v = self.multibody(world).generalized_velocity();
        for (j, o) in self.joints.iter().zip(out.iter_mut()) {
            *o = v[j.dof];
        }
    }

    /// Actuates every joint with torque `tau[i]` (N·m) as a torque-bounded velocity constraint
    /// (see the module docs); the torques hold until the next call.
    ///
    /// `horizon` is the duration of the coming world step, s: the target velocity is also limited
    /// so that the joint does not pass its position limit within it (rapier rebuilds joint
    /// constraints once per world step, not per solver substep).
    pub fn set_actuation(&self, world: &mut PhysicsWorld, tau: &[f32], horizon: f32) {
        let Some(mb) = world.multibody_joints.get_multibody_mut(self.multibody) else {
            return;
        };
        for (j, &t) in self.joints.iter().zip(tau) {
            let Some(link) = mb.link_mut(j.link_id) else {
                continue;
            };
            let q = link.joint.coords()[ANG_X];
            let data = &mut link.joint.data;
            if !q.is_finite() {
                // A blown-up simulation: no constraint at all (rapier would panic on NaN limits).
                data.limit_axes.remove(JointAxesMask::ANG_X);
                data.motor_axes.remove(JointAxesMask::ANG_X);
                continue;
            }
            let t = if t.is_finite() { t } else { 0.0 };
            let mut target = t.signum() * j.velocity;
            if horizon > 0.0 {
                target = target.clamp(
                    ((j.lower - q) / horizon).min(0.0),
                    ((j.upper - q) / horizon).max(0.0),
                );
            }
            data.set_motor_velocity(JointAxis::AngX, target, MOTOR_DAMPING);
            data.set_motor_max_force(JointAxis::AngX, t.abs());
            // rapier builds one constraint per limited or motorised DOF every world step (each a
            // solve with the multibody's mass matrix), and a limit constraint only acts when the
            // joint is already past its limit at the start of the step (its impulse bounds are 0
            // otherwise). Keeping the limit bit only for joints past their limits, and the motor
            // bit only for non-zero torques, is the same dynamics with fewer constraints.
            data.limit_axes
                .set(JointAxesMask::ANG_X, q < j.lower || q > j.upper);
            data.motor_axes.set(JointAxesMask::ANG_X, t != 0.0);
        }
    }

    /// Applies joint torques `tau[i]` (N·m) as τ·axis on each child link and −τ·axis on its parent
    /// (an exact generalised force), replacing any user torques set before; they act on every
    /// world step until [`Robot::clear_link_torques`] or the next call.
    pub fn apply_link_torques(&self, world: &mut PhysicsWorld, tau: &[f32]) {
        // rapier keeps user torques until they are reset: start from none.
        for (_, h) in &self.links {
            if let Some(rb) = world.bodies.get_mut(*h) {
                rb.reset_torques(false);
            }
        }
        for (j, &t) in self.joints.iter().zip(tau) {
            let Some(child) = world.bodies.get(j.child) else {
                continue;
            };
            let axis = *child.rotation() * j.axis_in_child * t;
            if let Some(c) = world.bodies.get_mut(j.child) {
                c.add_torque(axis, true);
            }
            if let Some(p) = world.bodies.get_mut(j.parent) {
                p.add_torque(-axis, true);
            }
        }
    }

    /// Puts every joint that ended a step past a position limit back on it (and removes its velocity
    /// into the limit), then moves the links there; returns whether any joint was projected.
    ///
    /// rapier's multibody limit constraints act only once a joint is past its limit, and coupled
    /// links can push a joint a few mrad further before they do; this makes the limits hard.
    pub fn project_into_limits(&self, world: &mut PhysicsWorld) -> bool {
        let Some(mb) = world.multibody_joints.get_multibody_mut(self.multibody) else {
            return false;
        };
        let mut disp: Option<Vec<f32>> = None;
        for j in &self.joints {
            let q = mb.link(j.link_id).map_or(0.0, |l| l.joint.coords()[ANG_X]);
            let (target, sign) = if q > j.upper {
                (j.upper, 1.0)
            } else if q < j.lower {
                (j.lower, -1.0)
            } else {
                continue;
            };
            let n = mb.ndofs();
            disp.get_or_insert_with(|| vec![0.0; n])[j.dof] = target - q;
            let mut v = mb.generalized_velocity_mut();
            if v[j.dof] * sign > 0.0 {
                v[j.dof] = 0.0;
            }
        }
        let Some(disp) = disp else { return false };
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&world.bodies, false);
        mb.update_rigid_bodies(&mut world.bodies, true);
        true
    }

    /// Whether every joint position and velocity is finite.
    #[must_use]
    pub fn is_finite(&self, world: &PhysicsWorld) -> bool {
        let mb = self.multibody(world);
        let v = mb.generalized_velocity();
        self.joints.iter().all(|j| {
            v[j.dof].is_finite()
                && mb
                    .link(j.link_id)
                    .is_some_and(|l| l.joint.coords()[ANG_X].is_finite())
        })
    }

    /// Removes the user torques [`Robot::apply_link_torques`] left on the links.
    pub fn clear_link_torques(&self, world: &mut PhysicsWorld) {
        for (_, h) in &self.links {
            if let Some(rb) = world.bodies.get_mut(*h) {
                rb.reset_torques(false);
            }
        }
    }

    /// Clamps every joint velocity into ±its limit; returns the largest excess that was removed.
    pub fn clamp_velocities(&self, world: &mut PhysicsWorld) -> f32 {
        let Some(mb) = world.multibody_joints.get_multibody_mut(self.multibody) else {
            return 0.0;
        };
        let mut v = mb.generalized_velocity_mut();
        let mut excess = 0.0f32;
        for j in &self.joints {
            let w = v[j.dof];
            let c = w.clamp(-j.velocity, j.velocity);
            excess = excess.max((w - c).abs());
            v[j.dof] = c;
        }
        excess
    }
}
