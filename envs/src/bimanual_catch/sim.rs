//! The physics of the bimanual catch: the only module of the env that names rapier.
//!
//! [`CatchSim`] builds the scene of MISSION §3 (table, stands, the two UR3 + Allegro robots, the
//! 15 objects), steps it with joint torques, and reads it back into a plain [`SceneState`] (arrays
//! of `f32`), which is all that observations, rewards and throws see. A second physics backend
//! would replace this file only.
//!
//! Stepping. One env step is 1/60 s of physics in `substeps` substeps (default 2 x 1/120 s). By
//! default (`collision_per_substep = true`) each substep is one rapier world step (collision
//! detection, constraints with 1 PGS iteration, integration), after which joint velocities are
//! hard-clamped to their limits and joints past a position limit are projected back onto it.
//! `collision_per_substep = false` makes the env step a single world step of 1/60 s with
//! `num_solver_iterations = substeps` (rapier's TGS-soft solver integrates each of those over
//! dt/substeps): about 8% faster here, but with one collision pass per 1/60 s the 18 kg board
//! blew up in random-action episodes, so it is not the default. Within a substep the joint
//! velocity limits hold through the actuation itself (a torque-bounded velocity constraint per
//! joint, see [`crate::physics::robot`]).
//!
//! Parked objects (the 14 not in play) are disabled rigid bodies at fixed staging poses: they are
//! outside the simulation (no broad phase, no contacts, not integrated) and their observed poses
//! are constant.
//!
//! Contacts. A link "touches" when one of its colliders has a contact point at most
//! [`TOUCH_DISTANCE`] apart from another collider (rapier's narrow phase of the last world step).
//!
//! Reset. The scene as built is kept as a template; every episode starts from a copy of it, so an
//! episode depends only on its reset state (and the generator), never on earlier episodes.

use super::objects::{NUM_OBJECTS, ObjectDesc};
use crate::physics::{Robot, RobotOptions, urdf};
use crate::render::{Primitive, Shape};
use rapier3d::geometry::{BroadPhaseBvh, BvhOptimizationStrategy};
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;
use zoo_core::ZooError;

/// Number of joints of one robot (6 arm + 16 finger).
pub const ROBOT_DOFS: usize = 22;
/// Number of joints of the catcher (two robots).
pub const CATCHER_DOFS: usize = 2 * ROBOT_DOFS;
/// Height of the table top, m.
pub const TABLE_TOP: f32 = 1.025;
/// Simulated time per env step (control at 60 Hz), s.
pub const STEP_DT: f32 = 1.0 / 60.0;

/// A link touches something when a contact point is at most this far apart, m.
pub const TOUCH_DISTANCE: f32 = 1.0e-3;
/// Gravity, m/s² (along −z).
pub const GRAVITY: f32 = 9.81;

/// Arm link names (suffixes after `left_` / `right_`) counted by the arm-contact term.
pub const ARM_LINKS: [&str; 7] = [
    "base_link",
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
];
/// Fingertip link names (suffixes) counted by the finger-contact term.
pub const TIP_LINKS: [&str; 4] = ["link_3_tip", "link_7_tip", "link_11_tip", "link_15_tip"];
/// Moving joints of one robot in actuation order: arm (6) then fingers 0..15.
pub const JOINT_NAMES: [&str; ROBOT_DOFS] = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
    "joint_0",
    "joint_1",
    "joint_2",
    "joint_3",
    "joint_4",
    "joint_5",
    "joint_6",
    "joint_7",
    "joint_8",
    "joint_9",
    "joint_10",
    "joint_11",
    "joint_12",
    "joint_13",
    "joint_14",
    "joint_15",
];

/// Solver settings of the scene (the `[env.physics]` config section).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// Solver substeps per env step (each 1/(60·substeps) s).
    pub substeps: usize,
    /// Run collision detection (a world step) every substep instead of once per env step.
    pub collision_per_substep: bool,
    /// PGS iterations inside each substep.
    pub pgs_iterations: usize,
    /// Distance below which speculative contacts are created, m.
    pub prediction_distance: f64,
    /// rapier's continuous collision detection (a CCD substep per world step): the thrown object
    /// is swept against every collider on its path (`ccd_enabled`, "full" CCD), and every fast
    /// robot link against the fixed colliders (the table and stands), rapier's automatic tier.
    pub ccd: bool,
    /// Soft CCD of the thrown object, m: the farthest the object's motion over one world step is
    /// looked ahead for speculative contacts (rapier's `soft_ccd_prediction`; 0 = off). A cheaper
    /// anti-tunnelling mechanism than `ccd`: no sweeps, only contacts predicted from the object's
    /// velocity, which the solver keeps from closing. Absent from a run's `config.toml` (runs made
    /// before the key existed) it reads 0, the physics those runs were trained with.
    #[serde(default = "legacy_soft_ccd")]
    pub soft_ccd: f64,
    /// Friction coefficient of every collider.
    pub friction: f64,
    /// Merge the robots' fixed-joint links into their parents (same dynamics, fewer multibody
    /// links; see [`crate::physics::merge`]).
    pub merge_fixed_links: bool,
    /// Compute the robots' mass matrices the dense way of unpatched rapier 0.36.1 (per-link
    /// `Jᵀ·M·J` and dense LU) instead of the vendored tree-sparse dynamics: the same physics up to
    /// rounding, several times slower. For validation and benchmarks.
    pub dense_multibody_dynamics: bool,
    /// Integrate the robots' Coriolis, centrifugal and gyroscopic forces semi-implicitly (rapier's
    /// integration, the default). `false` integrates them explicitly: the free-motion solve then
    /// uses the mass matrix's tree factor, and the semi-implicit terms and their energy guard are
    /// skipped (faster; less damped at high joint speeds). Not used by any experiment preset; see
    /// `vendor/rapier3d/PATCHES.md` for its measured effect. Ignored with
    /// `dense_multibody_dynamics`.
    pub semi_implicit_coriolis: bool,
    /// Run rapier's incremental optimizer of the broad-phase BVH every step (rapier's default).
    /// zoo skips it by default: the scene has about 50 colliders and every episode restarts from
    /// the template world's freshly built tree, so rebuilding subtrees each step costs more (5–8 %
    /// of an env step) than a slightly looser tree saves. The tree finds the same overlapping
    /// pairs either way (tested); only the order in which contacts reach the solver changes, so
    /// trajectories differ by that ordering's rounding.
    pub bvh_optimization: bool,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            substeps: 2,
            collision_per_substep: true,
            pgs_iterations: 1,
            prediction_distance: 0.002,
            // Full CCD, the physics of the 4M comparison. Soft CCD (`ccd = false, soft_ccd =
            // 0.1`: 0.1 m covers 12 m/s per 1/120 s world step, the fastest throw reaches
            // 7.6 m/s) stops every fast throw too (`tunnelling_tests`) and steps 1.1-1.7x
            // faster, but it was the default for one sitting only: trained under it, seed 1 of
            // the CPU recipe learned the catch about half as fast as under full CCD, in both SA
            // and HA (docs/results/cpu-4m-wall/), so it stays an option.
            ccd: true,
            soft_ccd: 0.0,
            friction: 1.0,
            merge_fixed_links: true,
            dense_multibody_dynamics: false,
            semi_implicit_coriolis: true,
            bvh_optimization: false,
        }
    }
}

/// `soft_ccd` of a config written before the key existed: off.
fn legacy_soft_ccd() -> f64 {
    0.0
}

/// Where the robots and the table are, and what the sim is built from.
pub struct SceneSpec<'a> {
    /// Left robot URDF text and the path it came from (for errors).
    pub left_urdf: (&'a str, &'a Path),
    /// Right robot URDF text and its path.
    pub right_urdf: (&'a str, &'a Path),
    /// The 15 objects, in slot order.
    pub objects: &'a [ObjectDesc],
    /// Use each object's `realistic_mass` instead of its reference mass.
    pub realistic_masses: bool,
    /// Solver settings.
    pub physics: PhysicsConfig,
}

/// Everything observations and rewards read from the physics after a step (plain data).
#[derive(Clone, Debug, PartialEq)]
pub struct SceneState {
    /// Joint positions, rad: left robot (arm 6, fingers 16) then right robot.
    pub q: [f32; CATCHER_DOFS],
    /// Joint velocities, rad/s, same order.
    pub qd: [f32; CATCHER_DOFS],
    /// Position of every object slot, m (parked ones at their staging poses).
    pub obj_pos: [[f32; 3]; NUM_OBJECTS],
    /// Orientation of every slot, quaternion xyzw.
    pub obj_quat: [[f32; 4]; NUM_OBJECTS],
    /// Linear velocity of every slot, m/s (zero for parked ones).
    pub obj_linvel: [[f32; 3]; NUM_OBJECTS],
    /// Angular velocity of every slot, rad/s (zero for parked ones).
    pub obj_angvel: [[f32; 3]; NUM_OBJECTS],
    /// Grip-site positions (left, right), m.
    pub grip_pos: [[f32; 3]; 2],
    /// Grip-site orientations (left, right), quaternion xyzw (the tool0 orientation).
    pub grip_quat: [[f32; 4]; 2],
    /// Number of fingertips (0..4) touching anything, per hand.
    pub tip_contacts: [u32; 2],
    /// Number of fingertips (0..4) touching the thrown object, per hand (a diagnostic: the
    /// reward's `finger_contact` counts contact with anything).
    pub tip_object_contacts: [u32; 2],
    /// Number of arm links base..wrist_3 (0..7) touching anything, per arm.
    pub arm_contacts: [u32; 2],
}

impl Default for SceneState {
    fn default() -> Self {
        Self {
            q: [0.0; CATCHER_DOFS],
            qd: [0.0; CATCHER_DOFS],
            obj_pos: [[0.0; 3]; NUM_OBJECTS],
            obj_quat: [[0.0, 0.0, 0.0, 1.0]; NUM_OBJECTS],
            obj_linvel: [[0.0; 3]; NUM_OBJECTS],
            obj_angvel: [[0.0; 3]; NUM_OBJECTS],
            grip_pos: [[0.0; 3]; 2],
            grip_quat: [[0.0, 0.0, 0.0, 1.0]; 2],
            tip_contacts: [0; 2],
            tip_object_contacts: [0; 2],
            arm_contacts: [0; 2],
        }
    }
}

/// The fixed staging pose of slot `slot` (out of the workspace, 3 m behind the robots).
#[must_use]
pub fn staging_position(slot: usize) -> [f32; 3] {
    [-3.0, -3.5 + 0.5 * slot as f32, 0.5]
}

#[derive(Clone, Debug)]
struct ObjectBody {
    body: RigidBodyHandle,
    colliders: Vec<ColliderHandle>,
}

#[derive(Clone, Debug)]
struct Side {
    robot: Robot,
    /// Joint index in the robot for each of the 22 actuation slots.
    order: [usize; ROBOT_DOFS],
    tips: [Vec<ColliderHandle>; 4],
    arm: [Vec<ColliderHandle>; 7],
    /// The grip site: the body carrying it and its pose there.
    grip: (RigidBodyHandle, Pose),
    efforts: [f32; ROBOT_DOFS],
    lower: [f32; ROBOT_DOFS],
    upper: [f32; ROBOT_DOFS],
    velocity: [f32; ROBOT_DOFS],
}

const G_LEFT: Group = Group::GROUP_1;
const G_RIGHT: Group = Group::GROUP_2;
const G_TABLE: Group = Group::GROUP_3;
const G_OBJECT: Group = Group::GROUP_4;

fn groups(member: Group) -> InteractionGroups {
    let all = G_LEFT | G_RIGHT | G_TABLE | G_OBJECT;
    // Objects do not collide with each other (only one is ever enabled anyway); the table and
    // stands are fixed, so table-table pairs never arise.
    let filter = if member == G_OBJECT {
        all - G_OBJECT
    } else {
        all - member
    };
    InteractionGroups::new(member, filter, InteractionTestMode::And)
}

/// Sets the robots' multibodies to the dense reference dynamics or the tree-sparse ones, and the
/// Coriolis integration of the tree-sparse ones.
/// Inserts collider `c` on `body` with the scene's `friction` and the collision group `member`.
fn attach(
    world: &mut PhysicsWorld,
    body: RigidBodyHandle,
    c: ColliderBuilder,
    friction: f32,
    member: Group,
) -> ColliderHandle {
    let c = c.friction(friction).collision_groups(groups(member));
    world
        .colliders
        .insert_with_parent(c, body, &mut world.bodies)
}

fn set_dynamics(world: &mut PhysicsWorld, sides: &[Side], p: &PhysicsConfig) {
    for side in sides {
        if let Some(mb) = world
            .multibody_joints
            .get_multibody_mut(side.robot.multibody_index())
        {
            mb.set_dense_dynamics(p.dense_multibody_dynamics);
            mb.set_explicit_coriolis(!p.semi_implicit_coriolis);
        }
    }
}

fn quat(q: [f32; 4]) -> Rotation {
    Rotation::from_xyzw(q[0], q[1], q[2], q[3]).normalize()
}

/// The bimanual catch scene in rapier.
pub struct CatchSim {
    world: PhysicsWorld,
    template: PhysicsWorld,
    sides: [Side; 2],
    objects: Vec<ObjectBody>,
    table: Vec<ColliderHandle>,
    active: Option<usize>,
    physics: PhysicsConfig,
    tau: Vec<f32>,
    unstable: bool,
}

fn clone_world(w: &PhysicsWorld) -> PhysicsWorld {
    PhysicsWorld {
        gravity: w.gravity,
        integration_parameters: w.integration_parameters,
        physics_pipeline: PhysicsPipeline::new(),
        collision_pipeline: CollisionPipeline::new(),
        islands: w.islands.clone(),
        broad_phase: w.broad_phase.clone(),
        narrow_phase: w.narrow_phase.clone(),
        bodies: w.bodies.clone(),
        colliders: w.colliders.clone(),
        impulse_joints: w.impulse_joints.clone(),
        multibody_joints: w.multibody_joints.clone(),
        soft_bodies: w.soft_bodies.clone(),
        ccd_solver: CCDSolver::new(),
    }
}

impl CatchSim {
    /// Builds the scene.
    pub fn new(spec: &SceneSpec<'_>) -> Result<Self, ZooError> {
        let p = &spec.physics;
        if p.substeps == 0 || p.pgs_iterations == 0 {
            return Err(ZooError::Env(
                "env.physics: substeps and pgs_iterations must be at least 1".into(),
            ));
        }
        let mut world = PhysicsWorld::new();
        world.broad_phase = BroadPhaseBvh::with_optimization_strategy(if p.bvh_optimization {
            BvhOptimizationStrategy::SubtreeOptimizer
        } else {
            BvhOptimizationStrategy::None
        });
        world.gravity = Vector::new(0.0, 0.0, -GRAVITY);
        let ip = &mut world.integration_parameters;
        ip.dt = STEP_DT;
        ip.num_solver_iterations = p.substeps;
        if p.collision_per_substep {
            ip.dt = 1.0 / (60.0 * p.substeps as f32);
            ip.num_solver_iterations = 1;
        }
        ip.num_internal_pgs_iterations = p.pgs_iterations;
        ip.normalized_prediction_distance = p.prediction_distance as f32;
        ip.max_ccd_substeps = usize::from(p.ccd);
        let friction = p.friction as f32;

        // Table and stands (MISSION §3).
        let table_body = world.bodies.insert(RigidBodyBuilder::fixed());
        let mut table = Vec::new();
        for (half, centre) in [
            ([0.4025, 0.38, 0.025], [0.0, 0.0, 1.0]),
            ([0.065, 0.065, 0.006], [-0.3375, 0.1, 1.031]),
            ([0.065, 0.065, 0.006], [-0.3375, -0.1, 1.031]),
        ] {
            let c = ColliderBuilder::cuboid(half[0], half[1], half[2])
                .translation(Vector::new(centre[0], centre[1], centre[2]));
            table.push(attach(&mut world, table_body, c, friction, G_TABLE));
        }

        let mut sides = Vec::new();
        for (side, (text, path), base, member) in [
            (
                "left",
                spec.left_urdf,
                Pose::from_translation(Vector::new(-0.3375, 0.1, 1.037)),
                G_LEFT,
            ),
            (
                "right",
                spec.right_urdf,
                Pose::from_parts(
                    Vector::new(-0.3375, -0.1, 1.037),
                    Rotation::from_axis_angle(Vector::Z, std::f32::consts::PI),
                ),
                G_RIGHT,
            ),
        ] {
            let parsed = urdf::parse_urdf(text, path)?;
            let opts = RobotOptions {
                base_pose: base,
                groups: groups(member),
                friction,
                merge_fixed_links: p.merge_fixed_links,
            };
            let robot = urdf::insert_robot(&mut world, &parsed, path, &opts)?;
            sides.push(Self::side(robot, side, path)?);
        }
        let sides: [Side; 2] = sides
            .try_into()
            .map_err(|_| ZooError::Env("two robots expected".into()))?;

        // Objects: one disabled body each, parked at its staging pose.
        let mut objects = Vec::new();
        for o in spec.objects {
            let mass = if spec.realistic_masses {
                o.realistic_mass
            } else {
                o.mass
            };
            let volume: f32 = o.parts.iter().map(|p| p.shape.volume()).sum();
            let density = mass / volume;
            let s = staging_position(o.slot);
            let body = world.bodies.insert(
                RigidBodyBuilder::dynamic()
                    .translation(Vector::new(s[0], s[1], s[2]))
                    .ccd_enabled(p.ccd)
                    .soft_ccd_prediction(p.soft_ccd as f32)
                    .can_sleep(false)
                    .enabled(false),
            );
            let mut colliders = Vec::new();
            for part in &o.parts {
                let shape = match part.shape {
                    Shape::Sphere { radius } => SharedShape::ball(radius),
                    Shape::Cuboid { half_extents: h } => SharedShape::cuboid(h[0], h[1], h[2]),
                    Shape::Cylinder {
                        radius,
                        half_height,
                    } => SharedShape::cylinder(half_height, radius),
                    Shape::Capsule {
                        radius,
                        half_height,
                    } => SharedShape::capsule_y(half_height, radius),
                };
                let pose = Pose::from_parts(
                    Vector::new(part.pos[0], part.pos[1], part.pos[2]),
                    quat(part.quat),
                );
                let c = ColliderBuilder::new(shape).position(pose).density(density);
                colliders.push(attach(&mut world, body, c, friction, G_OBJECT));
            }
            objects.push(ObjectBody { body, colliders });
        }

        set_dynamics(&mut world, &sides, p);
        let mut sim = Self {
            template: clone_world(&world),
            world,
            sides,
            objects,
            table,
            active: None,
            physics: p.clone(),
            tau: vec![0.0; ROBOT_DOFS],
            unstable: false,
        };
        sim.template = clone_world(&sim.world);
        Ok(sim)
    }

    fn side(robot: Robot, side: &str, path: &Path) -> Result<Side, ZooError> {
        let missing = |what: &str, name: &str| {
            ZooError::Env(format!("{}: no {what} `{side}_{name}`", path.display()))
        };
        let mut order = [0usize; ROBOT_DOFS];
        let (mut efforts, mut lower, mut upper, mut velocity) = (
            [0.0; ROBOT_DOFS],
            [0.0; ROBOT_DOFS],
            [0.0; ROBOT_DOFS],
            [0.0; ROBOT_DOFS],
        );
        for (k, name) in JOINT_NAMES.iter().enumerate() {
            let i = robot
                .joint_index(&format!("{side}_{name}"))
                .ok_or_else(|| missing("joint", name))?;
            order[k] = i;
            let j = &robot.joints()[i];
            (efforts[k], lower[k], upper[k], velocity[k]) =
                (j.effort, j.lower, j.upper, j.velocity);
        }
        let colliders_of = |link: &str| -> Result<Vec<ColliderHandle>, ZooError> {
            let full = format!("{side}_{link}");
            robot.frame(&full).ok_or_else(|| missing("link", link))?;
            let c: Vec<ColliderHandle> = robot
                .colliders()
                .iter()
                .filter(|(n, _)| *n == full)
                .map(|(_, h)| *h)
                .collect();
            if c.is_empty() {
                return Err(ZooError::Env(format!(
                    "{}: link `{full}` has no collision shape",
                    path.display()
                )));
            }
            Ok(c)
        };
        let mut tips: [Vec<ColliderHandle>; 4] = Default::default();
        for (t, name) in tips.iter_mut().zip(TIP_LINKS) {
            *t = colliders_of(name)?;
        }
        let mut arm: [Vec<ColliderHandle>; 7] = Default::default();
        for (a, name) in arm.iter_mut().zip(ARM_LINKS) {
            *a = colliders_of(name)?;
        }
        let grip = robot
            .frame(&format!("{side}_grip_site"))
            .ok_or_else(|| missing("link", "grip_site"))?;
        Ok(Side {
            robot,
            order,
            tips,
            arm,
            grip,
            efforts,
            lower,
            upper,
            velocity,
        })
    }

    /// Per joint (catcher order): effort limit, N·m.
    #[must_use]
    pub fn efforts(&self) -> [f32; CATCHER_DOFS] {
        let mut e = [0.0; CATCHER_DOFS];
        e[..ROBOT_DOFS].copy_from_slice(&self.sides[0].efforts);
        e[ROBOT_DOFS..].copy_from_slice(&self.sides[1].efforts);
        e
    }

    /// Per joint (catcher order): position limits (lower, upper), rad.
    #[must_use]
    pub fn position_limits(&self) -> ([f32; CATCHER_DOFS], [f32; CATCHER_DOFS]) {
        let (mut lo, mut hi) = ([0.0; CATCHER_DOFS], [0.0; CATCHER_DOFS]);
        for (s, side) in self.sides.iter().enumerate() {
            lo[s * ROBOT_DOFS..(s + 1) * ROBOT_DOFS].copy_from_slice(&side.lower);
            hi[s * ROBOT_DOFS..(s + 1) * ROBOT_DOFS].copy_from_slice(&side.upper);
        }
        (lo, hi)
    }

    /// Per joint (catcher order): velocity limit, rad/s.
    #[must_use]
    pub fn velocity_limits(&self) -> [f32; CATCHER_DOFS] {
        let mut v = [0.0; CATCHER_DOFS];
        v[..ROBOT_DOFS].copy_from_slice(&self.sides[0].velocity);
        v[ROBOT_DOFS..].copy_from_slice(&self.sides[1].velocity);
        v
    }

    /// Starts over from the scene as built: every object parked, the robots at `q` (catcher order,
    /// clamped into the limits) with zero velocity.
    pub fn reset(&mut self, q: &[f32; CATCHER_DOFS]) {
        // The pipelines are workspaces (buffers the solver reuses), not state: keep them, so a
        // reset does not reallocate and regrow them.
        let mut fresh = clone_world(&self.template);
        std::mem::swap(
            &mut fresh.physics_pipeline,
            &mut self.world.physics_pipeline,
        );
        std::mem::swap(
            &mut fresh.collision_pipeline,
            &mut self.world.collision_pipeline,
        );
        std::mem::swap(&mut fresh.ccd_solver, &mut self.world.ccd_solver);
        self.world = fresh;
        self.active = None;
        self.unstable = false;
        let zero = [0.0f32; ROBOT_DOFS];
        for (s, side) in self.sides.iter_mut().enumerate() {
            let n = side.robot.num_joints();
            let mut qs = vec![0.0; n];
            for (k, &i) in side.order.iter().enumerate() {
                qs[i] = q[s * ROBOT_DOFS + k];
            }
            side.robot.set_joint_state(&mut self.world, &qs, &zero[..n]);
        }
    }

    /// Puts object `slot` in play at pose (`pos`, `quat` xyzw) with the given velocities.
    ///
    /// The linear velocity is set as the leapfrog half-step velocity `v − g·h/2` (h the substep):
    /// with rapier's semi-implicit Euler, the positions at every substep then lie exactly on the
    /// ballistic path `p + v·t + g·t²/2` instead of trailing it by `g·t·h/2` (12 mm after 0.3 s).
    pub fn activate_object(
        &mut self,
        slot: usize,
        pos: [f32; 3],
        quat_xyzw: [f32; 4],
        linvel: [f32; 3],
        angvel: [f32; 3],
    ) {
        if let Some(prev) = self.active.take() {
            self.park(prev);
        }
        let h = 1.0 / (60.0 * self.physics.substeps as f32);
        let o = &self.objects[slot];
        if let Some(rb) = self.world.bodies.get_mut(o.body) {
            rb.set_enabled(true);
            rb.set_position(
                Pose::from_parts(Vector::new(pos[0], pos[1], pos[2]), quat(quat_xyzw)),
                true,
            );
            rb.set_linvel(
                Vector::new(linvel[0], linvel[1], linvel[2] + GRAVITY * h / 2.0),
                true,
            );
            rb.set_angvel(Vector::new(angvel[0], angvel[1], angvel[2]), true);
        }
        self.active = Some(slot);
    }

    /// Sets the active object's velocities (as [`CatchSim::activate_object`] does).
    pub fn set_object_velocity(&mut self, linvel: [f32; 3], angvel: [f32; 3]) {
        let Some(slot) = self.active else { return };
        let h = 1.0 / (60.0 * self.physics.substeps as f32);
        if let Some(rb) = self.world.bodies.get_mut(self.objects[slot].body) {
            rb.set_linvel(
                Vector::new(linvel[0], linvel[1], linvel[2] + GRAVITY * h / 2.0),
                true,
            );
            rb.set_angvel(Vector::new(angvel[0], angvel[1], angvel[2]), true);
        }
    }

    fn park(&mut self, slot: usize) {
        let s = staging_position(slot);
        if let Some(rb) = self.world.bodies.get_mut(self.objects[slot].body) {
            rb.set_position(Pose::from_translation(Vector::new(s[0], s[1], s[2])), false);
            rb.set_linvel(Vector::ZERO, false);
            rb.set_angvel(Vector::ZERO, false);
            rb.set_enabled(false);
        }
    }

    /// World position of the robot link called `name` (e.g. `left_link_3_tip`).
    #[must_use]
    pub fn link_position(&self, name: &str) -> Option<[f32; 3]> {
        let p = self
            .sides
            .iter()
            .find_map(|s| s.robot.frame_pose(&self.world, name))?;
        let t = p.translation;
        Some([t.x, t.y, t.z])
    }

    /// The colliders of the robot link called `name` (e.g. `left_link_3_tip`; a link merged into
    /// its parent keeps its own colliders' name); empty for an unknown name.
    #[must_use]
    pub fn link_colliders(&self, name: &str) -> Vec<ColliderHandle> {
        self.sides
            .iter()
            .flat_map(|s| s.robot.colliders())
            .filter(|(n, _)| n == name)
            .map(|(_, h)| *h)
            .collect()
    }

    /// Every collider of the two robots.
    #[must_use]
    pub fn robot_colliders(&self) -> Vec<ColliderHandle> {
        self.sides
            .iter()
            .flat_map(|s| s.robot.colliders().iter().map(|(_, h)| *h))
            .collect()
    }

    /// The table's and the stands' colliders.
    #[must_use]
    pub fn table_colliders(&self) -> &[ColliderHandle] {
        &self.table
    }

    /// The rigid body and the colliders of object slot `slot`.
    #[must_use]
    pub fn object_parts(&self, slot: usize) -> (RigidBodyHandle, &[ColliderHandle]) {
        let o = &self.objects[slot];
        (o.body, &o.colliders)
    }

    /// The object in play.
    #[must_use]
    pub fn active_object(&self) -> Option<usize> {
        self.active
    }

    /// Advances 1/60 s with joint torques `tau` (N·m, catcher order), held over the step.
    pub fn step(&mut self, tau: &[f32; CATCHER_DOFS]) {
        self.step_observed(tau, |_| {});
    }

    /// [`CatchSim::step`], calling `after_world_step` with the world after each of its rapier
    /// world steps (and the joint clamps that follow it): what a test needs to see every
    /// substep's contacts and poses.
    pub fn step_observed(
        &mut self,
        tau: &[f32; CATCHER_DOFS],
        mut after_world_step: impl FnMut(&PhysicsWorld),
    ) {
        if self.unstable {
            return;
        }
        let world_steps = if self.physics.collision_per_substep {
            self.physics.substeps
        } else {
            1
        };
        let horizon = self.world.integration_parameters.dt;
        for _ in 0..world_steps {
            for (s, side) in self.sides.iter().enumerate() {
                self.tau.clear();
                self.tau.resize(side.robot.num_joints(), 0.0);
                for (k, &i) in side.order.iter().enumerate() {
                    self.tau[i] = tau[s * ROBOT_DOFS + k];
                }
                side.robot
                    .set_actuation(&mut self.world, &self.tau, horizon);
            }
            // A blown-up state can make rapier panic on NaN inside its solver: that, like a
            // non-finite state, ends the episode instead of the program.
            let world = &mut self.world;
            if std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| world.step())).is_err() {
                self.unstable = true;
                return;
            }
            for side in &self.sides {
                side.robot.clamp_velocities(&mut self.world);
                side.robot.project_into_limits(&mut self.world);
            }
            if !self.state_is_finite() {
                self.unstable = true;
                return;
            }
            after_world_step(&self.world);
        }
    }

    fn state_is_finite(&self) -> bool {
        let object_ok = self.active.is_none_or(|slot| {
            let rb = &self.world.bodies[self.objects[slot].body];
            rb.translation().is_finite()
                && rb.linvel().is_finite()
                && rb.angvel().is_finite()
                && rb.is_enabled()
        });
        object_ok && self.sides.iter().all(|s| s.robot.is_finite(&self.world))
    }

    /// Whether the simulation blew up (a non-finite state) since the last reset; it is then no
    /// longer stepped, and the env ends the episode.
    #[must_use]
    pub fn is_unstable(&self) -> bool {
        self.unstable
    }

    /// Applies joint torques as link torques for one world step without the velocity constraint
    /// (tests compare the two actuation mechanisms with this).
    pub fn step_with_link_torques(&mut self, tau: &[f32; CATCHER_DOFS]) {
        let zero = vec![0.0; ROBOT_DOFS];
        let world_steps = if self.physics.collision_per_substep {
            self.physics.substeps
        } else {
            1
        };
        for _ in 0..world_steps {
            for (s, side) in self.sides.iter().enumerate() {
                let mut t = vec![0.0; side.robot.num_joints()];
                for (k, &i) in side.order.iter().enumerate() {
                    t[i] = tau[s * ROBOT_DOFS + k];
                }
                side.robot.set_actuation(&mut self.world, &zero, 0.0);
                side.robot.apply_link_torques(&mut self.world, &t);
            }
            self.world.step();
        }
        for side in &self.sides {
            side.robot.clear_link_torques(&mut self.world);
        }
    }

    /// Whether a collider of `colliders` touches anything (a contact point within `TOUCH_DISTANCE`).
    fn touching(&self, colliders: &[ColliderHandle]) -> bool {
        self.touches(colliders, &[]).0
    }

    /// Whether a collider of `colliders` touches anything, and whether it touches one of
    /// `partners`, from one walk over their contact pairs.
    fn touches(&self, colliders: &[ColliderHandle], partners: &[ColliderHandle]) -> (bool, bool) {
        let mut any = false;
        for &c in colliders {
            for pair in self.world.narrow_phase.contact_pairs_with(c) {
                let close = pair
                    .manifolds()
                    .iter()
                    .any(|m| m.points.iter().any(|p| p.dist <= TOUCH_DISTANCE));
                if !close {
                    continue;
                }
                let other = if pair.collider1 == c {
                    pair.collider2
                } else {
                    pair.collider1
                };
                if partners.contains(&other) {
                    return (true, true);
                }
                if partners.is_empty() {
                    return (true, false);
                }
                any = true;
            }
        }
        (any, false)
    }

    /// Reads the scene into `out`.
    pub fn read(&self, out: &mut SceneState) {
        let mut buf = [0.0f32; 64];
        for (s, side) in self.sides.iter().enumerate() {
            let n = side.robot.num_joints();
            side.robot.joint_positions(&self.world, &mut buf[..n]);
            for (k, &i) in side.order.iter().enumerate() {
                out.q[s * ROBOT_DOFS + k] = buf[i];
            }
            side.robot.joint_velocities(&self.world, &mut buf[..n]);
            for (k, &i) in side.order.iter().enumerate() {
                out.qd[s * ROBOT_DOFS + k] = buf[i];
            }
            let g = *self.world.bodies[side.grip.0].position() * side.grip.1;
            let (t, r) = (g.translation, g.rotation);
            out.grip_pos[s] = [t.x, t.y, t.z];
            out.grip_quat[s] = [r.x, r.y, r.z, r.w];
            let object = self
                .active
                .map_or(&[][..], |slot| &self.objects[slot].colliders);
            let (mut tips, mut tips_on_object) = (0, 0);
            for tip in &side.tips {
                let (any, on_object) = self.touches(tip, object);
                tips += u32::from(any);
                tips_on_object += u32::from(on_object);
            }
            out.tip_contacts[s] = tips;
            out.tip_object_contacts[s] = tips_on_object;
            out.arm_contacts[s] = side.arm.iter().filter(|c| self.touching(c)).count() as u32;
        }
        for (slot, o) in self.objects.iter().enumerate() {
            if self.active == Some(slot) {
                let rb = &self.world.bodies[o.body];
                let (t, r, v, w) = (rb.translation(), rb.rotation(), rb.linvel(), rb.angvel());
                out.obj_pos[slot] = [t.x, t.y, t.z];
                out.obj_quat[slot] = [r.x, r.y, r.z, r.w];
                out.obj_linvel[slot] = [v.x, v.y, v.z];
                out.obj_angvel[slot] = [w.x, w.y, w.z];
            } else {
                out.obj_pos[slot] = staging_position(slot);
                out.obj_quat[slot] = [0.0, 0.0, 0.0, 1.0];
                out.obj_linvel[slot] = [0.0; 3];
                out.obj_angvel[slot] = [0.0; 3];
            }
        }
    }

    /// The whole physics state (bincode of the rapier world) for exact resume.
    pub fn save(&self) -> Result<Vec<u8>, String> {
        bincode::serialize(&(&self.world, self.active)).map_err(|e| e.to_string())
    }

    /// Restores a state written by [`CatchSim::save`].
    pub fn load(&mut self, bytes: &[u8]) -> Result<(), String> {
        let (world, active): (PhysicsWorld, Option<usize>) =
            bincode::deserialize(bytes).map_err(|e| format!("bad physics state: {e}"))?;
        self.world = world;
        self.active = active;
        self.unstable = false;
        // The dynamics switch is not part of the saved world.
        set_dynamics(&mut self.world, &self.sides, &self.physics);
        Ok(())
    }

    /// The rapier world (tests and diagnostics).
    #[must_use]
    pub fn world(&self) -> &PhysicsWorld {
        &self.world
    }

    /// The rapier world, mutable (tests and diagnostics).
    pub fn world_mut(&mut self) -> &mut PhysicsWorld {
        &mut self.world
    }

    /// The two robots' multibodies (left, right).
    #[must_use]
    pub fn robot_multibodies(&self) -> [MultibodyIndex; 2] {
        [
            self.sides[0].robot.multibody_index(),
            self.sides[1].robot.multibody_index(),
        ]
    }

    /// The scene as render primitives with world poses: arms grey, hands dark, table brown, the
    /// active object orange (parked objects are not drawn).
    #[must_use]
    pub fn primitives(&self) -> Vec<Primitive> {
        self.scene_parts()
            .into_iter()
            .map(|p| p.primitive)
            .collect()
    }

    /// [`Self::primitives`] with what each belongs to: the table's boxes first (`table`,
    /// `stand_left`, ... as built), then each robot's link colliders named after their URDF link,
    /// then the active object's parts (named after the object). The list's length and order stay
    /// the same from one step of an episode to the next.
    #[must_use]
    pub fn scene_parts(&self) -> Vec<ScenePart> {
        let mut out = Vec::new();
        let mut push = |name: &str, kind: PartKind, c: ColliderHandle, color: [u8; 3]| {
            if let Some(primitive) = primitive_of(&self.world.colliders[c], color) {
                out.push(ScenePart {
                    name: name.to_string(),
                    kind,
                    primitive,
                });
            }
        };
        for (k, &c) in self.table.iter().enumerate() {
            let name = if k == 0 {
                "table".to_string()
            } else {
                format!("stand_{k}")
            };
            push(&name, PartKind::Table, c, [130, 90, 50]);
        }
        for side in &self.sides {
            for (link, c) in side.robot.colliders() {
                let is_arm = ARM_LINKS.iter().any(|a| link.ends_with(a));
                let (kind, color) = if is_arm {
                    (PartKind::Arm, [170, 170, 175])
                } else {
                    (PartKind::Hand, [40, 40, 45])
                };
                push(link, kind, *c, color);
            }
        }
        if let Some(slot) = self.active {
            let name = format!("object_{slot}");
            for &c in &self.objects[slot].colliders {
                push(&name, PartKind::Object, c, [255, 140, 0]);
            }
        }
        out
    }
}

/// What a [`ScenePart`] belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PartKind {
    /// The table or a robot stand (fixed).
    Table,
    /// A UR3 arm link (base to wrist_3).
    Arm,
    /// The adaptor, palm or a finger link of an Allegro hand.
    Hand,
    /// The thrown object.
    Object,
}

/// One drawn primitive of the scene and the body it belongs to.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenePart {
    /// The body: a URDF link name (`left_wrist_3_link`), `table`, `stand_K` or `object_SLOT`.
    pub name: String,
    /// What kind of body it is.
    pub kind: PartKind,
    /// Its shape, world pose and colour.
    pub primitive: Primitive,
}

fn primitive_of(c: &Collider, color: [u8; 3]) -> Option<Primitive> {
    let pose = *c.position();
    let shape = c.shape();
    let (shape, pose) = if let Some(b) = shape.as_ball() {
        (Shape::Sphere { radius: b.radius }, pose)
    } else if let Some(b) = shape.as_cuboid() {
        (
            Shape::Cuboid {
                half_extents: [b.half_extents.x, b.half_extents.y, b.half_extents.z],
            },
            pose,
        )
    } else if let Some(cy) = shape.as_cylinder() {
        (
            Shape::Cylinder {
                radius: cy.radius,
                half_height: cy.half_height,
            },
            pose,
        )
    } else if let Some(cap) = shape.as_capsule() {
        // A rapier capsule is a segment a..b: re-express it along local y, centred.
        let (a, b) = (cap.segment.a, cap.segment.b);
        let d = b - a;
        let half = d.length() / 2.0;
        let rot = if half > 0.0 {
            Rotation::from_rotation_arc(Vector::Y, d / (2.0 * half))
        } else {
            Rotation::IDENTITY
        };
        let local = Pose::from_parts((a + b) / 2.0, rot);
        (
            Shape::Capsule {
                radius: cap.radius,
                half_height: half,
            },
            pose * local,
        )
    } else {
        return None;
    };
    let t = pose.translation;
    let r = pose.rotation;
    Some(Primitive {
        shape,
        position: [t.x, t.y, t.z],
        rotation: [r.x, r.y, r.z, r.w],
        color,
    })
}
