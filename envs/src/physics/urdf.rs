//! URDF -> rapier: one reduced-coordinate multibody per robot.
//!
//! The URDF -> multibody mapping (links as rigid bodies with the URDF inertia, collision shapes as
//! colliders, joints with their frames and position limits) is dimforge's `rapier3d-urdf`. What it
//! ignores is read here from the parsed URDF (urdf-rs) and applied to the multibody: each joint's
//! effort limit, velocity limit and damping (`<dynamics damping>`, 0 when absent; this replaces
//! rapier's default damping of 0.1 per angular DOF). The file is validated first so that a bad
//! file is an error naming the file and the element, never a panic or a silently broken robot:
//! a missing file, XML that urdf-rs cannot parse, a joint whose parent or child link does not
//! exist, unsupported geometry (meshes) or joint types (prismatic, planar, floating), and any
//! non-finite number.
//!
//! Robot links get gravity scale 0 (the robots are gravity-free, MISSION §2), the root link is
//! fixed, self-contacts are off, and every collider gets the caller's collision groups.

use super::merge::{Merged, merge_fixed_links};
use super::robot::{ActuatedJoint, Robot};
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};
use std::collections::HashMap;
use std::path::Path;
use urdf_rs::{Geometry, JointType};
use zoo_core::ZooError;

/// How a robot is placed in the world.
#[derive(Clone, Debug)]
pub struct RobotOptions {
    /// World pose of the URDF root link (default: identity).
    pub base_pose: Pose,
    /// Collision groups given to every collider of the robot (default: all).
    pub groups: InteractionGroups,
    /// Friction coefficient of every collider (default: 1.0).
    pub friction: f32,
    /// Merge links on fixed joints into their parents (default: true; see [`super::merge`]).
    pub merge_fixed_links: bool,
}

impl Default for RobotOptions {
    fn default() -> Self {
        Self {
            base_pose: Pose::IDENTITY,
            groups: InteractionGroups::all(),
            friction: 1.0,
            merge_fixed_links: true,
        }
    }
}

fn err(path: &Path, what: impl std::fmt::Display) -> ZooError {
    ZooError::Env(format!("{}: {what}", path.display()))
}

/// Reads and validates a URDF file.
pub fn read_urdf(path: &Path) -> Result<urdf_rs::Robot, ZooError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| err(path, format!("cannot read the URDF file: {e}")))?;
    parse_urdf(&text, path)
}

/// Parses and validates URDF text; `path` names the source in errors.
pub fn parse_urdf(text: &str, path: &Path) -> Result<urdf_rs::Robot, ZooError> {
    let robot =
        urdf_rs::read_from_string(text).map_err(|e| err(path, format!("not a valid URDF: {e}")))?;
    validate(&robot, path)?;
    Ok(robot)
}

fn finite(path: &Path, element: &str, values: &[f64]) -> Result<(), ZooError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(err(
            path,
            format!("{element} has a non-finite number ({values:?})"),
        ))
    }
}

fn check_geometry(path: &Path, element: &str, g: &Geometry) -> Result<(), ZooError> {
    match g {
        Geometry::Box { size } => finite(path, element, &size.0),
        Geometry::Cylinder { radius, length } | Geometry::Capsule { radius, length } => {
            finite(path, element, &[*radius, *length])
        }
        Geometry::Sphere { radius } => finite(path, element, &[*radius]),
        Geometry::Mesh { filename, .. } => Err(err(
            path,
            format!(
                "{element}: unsupported geometry: mesh `{filename}` (zoo robots use box, cylinder, capsule and sphere only)"
            ),
        )),
    }
}

fn validate(robot: &urdf_rs::Robot, path: &Path) -> Result<(), ZooError> {
    let mut names = HashMap::new();
    for link in &robot.links {
        if names.insert(link.name.as_str(), ()).is_some() {
            return Err(err(path, format!("link `{}` is defined twice", link.name)));
        }
        let el = format!("link `{}` <inertial>", link.name);
        let i = &link.inertial;
        finite(
            path,
            &el,
            &[
                i.mass.value,
                i.inertia.ixx,
                i.inertia.ixy,
                i.inertia.ixz,
                i.inertia.iyy,
                i.inertia.iyz,
                i.inertia.izz,
            ],
        )?;
        finite(path, &el, &i.origin.xyz.0)?;
        finite(path, &el, &i.origin.rpy.0)?;
        for c in &link.collision {
            let el = format!("link `{}` <collision>", link.name);
            finite(path, &el, &c.origin.xyz.0)?;
            finite(path, &el, &c.origin.rpy.0)?;
            check_geometry(path, &el, &c.geometry)?;
        }
        for v in &link.visual {
            let el = format!("link `{}` <visual>", link.name);
            finite(path, &el, &v.origin.xyz.0)?;
            finite(path, &el, &v.origin.rpy.0)?;
            check_geometry(path, &el, &v.geometry)?;
        }
    }
    let mut joint_names = HashMap::new();
    for j in &robot.joints {
        if joint_names.insert(j.name.as_str(), ()).is_some() {
            return Err(err(path, format!("joint `{}` is defined twice", j.name)));
        }
        for (role, link) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !names.contains_key(link.as_str()) {
                return Err(err(
                    path,
                    format!("joint `{}`: {role} link `{link}` does not exist", j.name),
                ));
            }
        }
        let el = format!("joint `{}`", j.name);
        finite(path, &el, &j.origin.xyz.0)?;
        finite(path, &el, &j.origin.rpy.0)?;
        finite(path, &el, &j.axis.xyz.0)?;
        finite(
            path,
            &el,
            &[
                j.limit.lower,
                j.limit.upper,
                j.limit.effort,
                j.limit.velocity,
            ],
        )?;
        if let Some(d) = &j.dynamics {
            finite(path, &el, &[d.damping, d.friction])?;
        }
        match j.joint_type {
            JointType::Fixed | JointType::Revolute | JointType::Continuous => {}
            ref other => {
                return Err(err(
                    path,
                    format!(
                        "joint `{}`: unsupported joint type {other:?} (zoo supports revolute, continuous and fixed)",
                        j.name
                    ),
                ));
            }
        }
        if j.joint_type != JointType::Fixed && j.axis.xyz.0.iter().all(|v| *v == 0.0) {
            return Err(err(path, format!("joint `{}`: zero axis", j.name)));
        }
        if j.joint_type == JointType::Revolute && j.limit.lower > j.limit.upper {
            return Err(err(
                path,
                format!(
                    "joint `{}`: limit lower {} > upper {}",
                    j.name, j.limit.lower, j.limit.upper
                ),
            ));
        }
    }
    Ok(())
}

/// Loads the URDF at `path` into `world` as one multibody and returns the robot's handles.
///
/// Joint order in the returned [`Robot`] is the URDF's order of its moving joints.
pub fn load_robot(
    world: &mut PhysicsWorld,
    path: &Path,
    opts: &RobotOptions,
) -> Result<Robot, ZooError> {
    let urdf = read_urdf(path)?;
    insert_robot(world, &urdf, path, opts)
}

/// Inserts an already-validated URDF robot into `world` (see [`load_robot`]).
pub fn insert_robot(
    world: &mut PhysicsWorld,
    urdf: &urdf_rs::Robot,
    path: &Path,
    opts: &RobotOptions,
) -> Result<Robot, ZooError> {
    let options = UrdfLoaderOptions {
        create_colliders_from_collision_shapes: true,
        create_colliders_from_visual_shapes: false,
        apply_imported_mass_props: true,
        enable_joint_collisions: false,
        make_roots_fixed: true,
        shift: opts.base_pose,
        collider_blueprint: ColliderBuilder::default()
            .density(0.0)
            .friction(opts.friction)
            .collision_groups(opts.groups),
        rigid_body_blueprint: RigidBodyBuilder::dynamic().gravity_scale(0.0),
        ..UrdfLoaderOptions::default()
    };
    let mesh_dir = path.parent().unwrap_or_else(|| Path::new("."));
    let merged = if opts.merge_fixed_links {
        merge_fixed_links(urdf)
    } else {
        Merged {
            robot: urdf.clone(),
            frames: Vec::new(),
            collision_owners: urdf
                .links
                .iter()
                .map(|l| vec![l.name.clone(); l.collision.len()])
                .collect(),
        }
    };
    let urdf = &merged.robot;
    let loaded = UrdfRobot::from_robot(urdf, options, mesh_dir);
    // Which URDF joint each loaded joint came from, and which URDF link each loaded link is.
    let link_urdf: Vec<usize> = loaded.links.iter().map(|l| l.urdf_link_index).collect();
    let joint_urdf: Vec<usize> = loaded
        .joints
        .iter()
        .map(|j| j.source_urdf_joint_index())
        .collect();
    let collider_counts: Vec<usize> = loaded.links.iter().map(|l| l.colliders.len()).collect();
    let handles = loaded.insert_using_multibody_joints(
        &mut world.bodies,
        &mut world.colliders,
        &mut world.multibody_joints,
        UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
    );
    let mut links = Vec::new();
    let mut colliders = Vec::new();
    for ((lh, &ui), &nc) in handles.links.iter().zip(&link_urdf).zip(&collider_counts) {
        let name = urdf.links[ui].name.clone();
        let owners = &merged.collision_owners[ui];
        if lh.colliders.len() != nc || nc != owners.len() {
            return Err(err(
                path,
                format!("link `{name}`: collision shapes did not map one to one"),
            ));
        }
        for (c, owner) in lh.colliders.iter().zip(owners) {
            colliders.push((owner.clone(), c.handle));
        }
        links.push((name, lh.body));
    }
    // The multibody's root starts as a free joint; forward kinematics turns it into the fixed root
    // (and shifts every DOF index), so run it before reading the DOF layout.
    let first = handles
        .joints
        .iter()
        .find_map(|j| world.multibody_joints.rigid_body_link(j.link2).copied());
    if let Some(mb) = first.and_then(|f| world.multibody_joints.get_multibody_mut(f.multibody)) {
        mb.forward_kinematics(&world.bodies, true);
        mb.update_rigid_bodies(&mut world.bodies, true);
    }
    let mut joints = Vec::new();
    let mut multibody = None;
    for (ji, j) in urdf.joints.iter().enumerate() {
        if j.joint_type == JointType::Fixed {
            continue;
        }
        let Some(k) = joint_urdf.iter().position(|&u| u == ji) else {
            return Err(err(
                path,
                format!("joint `{}` did not resolve to a multibody joint", j.name),
            ));
        };
        let jh = &handles.joints[k];
        let Some(link_id) = world.multibody_joints.rigid_body_link(jh.link2).copied() else {
            return Err(err(
                path,
                format!("joint `{}`: child link is not part of a multibody", j.name),
            ));
        };
        multibody.get_or_insert(link_id.multibody);
        let mb = &world.multibody_joints[link_id.multibody];
        let link = mb
            .link(link_id.id)
            .ok_or_else(|| err(path, format!("joint `{}`: no multibody link", j.name)))?;
        let (lower, upper) = if j.joint_type == JointType::Continuous {
            (f32::NEG_INFINITY, f32::INFINITY)
        } else {
            (j.limit.lower as f32, j.limit.upper as f32)
        };
        joints.push(ActuatedJoint {
            name: j.name.clone(),
            lower,
            upper,
            effort: j.limit.effort as f32,
            velocity: j.limit.velocity as f32,
            damping: j.dynamics.as_ref().map_or(0.0, |d| d.damping as f32),
            link_id: link_id.id,
            dof: link.assembly_id(),
            child: jh.link2,
            parent: jh.link1,
            axis_in_child: link.joint.data.local_frame2.rotation * Vector::X,
        });
    }
    let Some(multibody) = multibody else {
        return Err(err(path, "the robot has no moving joint"));
    };
    let mut frames: Vec<(String, RigidBodyHandle, Pose)> = links
        .iter()
        .map(|(n, h)| (n.clone(), *h, Pose::IDENTITY))
        .collect();
    for f in &merged.frames {
        let Some((_, h)) = links.iter().find(|(n, _)| *n == f.link) else {
            continue;
        };
        frames.push((f.name.clone(), *h, urdf_pose(&f.pose)));
    }
    let robot = Robot {
        name: urdf.name.clone(),
        multibody,
        joints,
        links,
        colliders,
        frames,
        disp: Vec::new(),
    };
    robot.apply_damping(world);
    Ok(robot)
}

/// A URDF `<origin>` as a rapier pose (rpy fixed-axis: R = Rz(yaw) Ry(pitch) Rx(roll)).
fn urdf_pose(p: &urdf_rs::Pose) -> Pose {
    let (r, pi, y) = (p.rpy[0] / 2.0, p.rpy[1] / 2.0, p.rpy[2] / 2.0);
    let (sr, cr, sp, cp, sy, cy) = (r.sin(), r.cos(), pi.sin(), pi.cos(), y.sin(), y.cos());
    let q = Rotation::from_xyzw(
        (sr * cp * cy - cr * sp * sy) as f32,
        (cr * sp * cy + sr * cp * sy) as f32,
        (cr * cp * sy - sr * sp * cy) as f32,
        (cr * cp * cy + sr * sp * sy) as f32,
    );
    Pose::from_parts(
        Vector::new(p.xyz[0] as f32, p.xyz[1] as f32, p.xyz[2] as f32),
        q.normalize(),
    )
}
