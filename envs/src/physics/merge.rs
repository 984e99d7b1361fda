//! Merging links attached by fixed joints into their parents, before the URDF goes to
//! `rapier3d-urdf`.
//!
//! A link on a fixed joint moves rigidly with its parent, so it can be one rigid body with it:
//! its collision and visual shapes move to the parent (origins composed with the joint origin),
//! its mass properties are added to the parent's (masses summed, centre of mass combined,
//! inertia tensors moved to the new centre of mass with the parallel-axis theorem, in f64), and
//! its child joints are re-attached to the parent. The dynamics are unchanged; the multibody has
//! fewer links, and rapier's multibody cost (mass matrix and Jacobians per link, every step)
//! falls with them. The merged links stay addressable as [`Frame`]s, and every collision shape
//! remembers the link it came from.

use rapier3d::na::{Matrix3, Rotation3, Vector3};
use urdf_rs::{Inertia, JointType, Pose, Robot, Vec3};

/// A merged link: where it sits on the link that now carries it.
#[derive(Clone, Debug)]
pub struct Frame {
    /// The merged link's name.
    pub name: String,
    /// The surviving link it was merged into.
    pub link: String,
    /// Its pose in that link's frame.
    pub pose: Pose,
}

/// The robot after merging.
#[derive(Clone, Debug)]
pub struct Merged {
    /// The robot with no fixed joints left (except any whose child has no parent path).
    pub robot: Robot,
    /// The merged links.
    pub frames: Vec<Frame>,
    /// For each link of `robot` (by index), the original link of each of its collision shapes.
    pub collision_owners: Vec<Vec<String>>,
}

type Iso = (Rotation3<f64>, Vector3<f64>);

fn iso(p: &Pose) -> Iso {
    (
        Rotation3::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
        Vector3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
    )
}

fn compose(a: &Iso, b: &Iso) -> Iso {
    (a.0 * b.0, a.0 * b.1 + a.1)
}

fn pose(i: &Iso) -> Pose {
    let (r, p, y) = i.0.euler_angles();
    Pose {
        xyz: Vec3([i.1.x, i.1.y, i.1.z]),
        rpy: Vec3([r, p, y]),
    }
}

fn tensor(i: &Inertia) -> Matrix3<f64> {
    Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    )
}

/// `m (|d|² E − d dᵀ)`: the inertia of a point mass `m` at offset `d`.
fn shift(m: f64, d: &Vector3<f64>) -> Matrix3<f64> {
    (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * m
}

/// Adds `child` (its inertial expressed in the child frame, which sits at `t` in the parent) to the
/// parent's inertial. The result is expressed at the combined centre of mass with rpy 0.
fn add_inertial(parent: &mut urdf_rs::Inertial, child: &urdf_rs::Inertial, t: &Iso) {
    let (m1, m2) = (parent.mass.value, child.mass.value);
    let f1 = iso(&parent.origin);
    let f2 = compose(t, &iso(&child.origin));
    let i1 = f1.0.matrix() * tensor(&parent.inertia) * f1.0.matrix().transpose();
    let i2 = f2.0.matrix() * tensor(&child.inertia) * f2.0.matrix().transpose();
    let m = m1 + m2;
    let c = if m > 0.0 {
        (f1.1 * m1 + f2.1 * m2) / m
    } else {
        f1.1
    };
    let i = i1 + shift(m1, &(f1.1 - c)) + i2 + shift(m2, &(f2.1 - c));
    parent.mass.value = m;
    parent.origin = Pose {
        xyz: Vec3([c.x, c.y, c.z]),
        rpy: Vec3([0.0; 3]),
    };
    parent.inertia = Inertia {
        ixx: i[(0, 0)],
        ixy: i[(0, 1)],
        ixz: i[(0, 2)],
        iyy: i[(1, 1)],
        iyz: i[(1, 2)],
        izz: i[(2, 2)],
    };
}

/// Merges every link attached by a fixed joint into its parent (see the module docs).
#[must_use]
pub fn merge_fixed_links(robot: &Robot) -> Merged {
    let mut robot = robot.clone();
    let mut owners: Vec<Vec<String>> = robot
        .links
        .iter()
        .map(|l| vec![l.name.clone(); l.collision.len()])
        .collect();
    let mut frames: Vec<Frame> = Vec::new();
    while let Some(ji) = robot
        .joints
        .iter()
        .position(|j| j.joint_type == JointType::Fixed)
    {
        let joint = robot.joints.remove(ji);
        let (parent, child) = (joint.parent.link.clone(), joint.child.link.clone());
        let t = iso(&joint.origin);
        let Some(ci) = robot.links.iter().position(|l| l.name == child) else {
            continue;
        };
        let child_link = robot.links.remove(ci);
        let child_owners = owners.remove(ci);
        let Some(pi) = robot.links.iter().position(|l| l.name == parent) else {
            continue;
        };
        let p = &mut robot.links[pi];
        for mut c in child_link.collision {
            c.origin = pose(&compose(&t, &iso(&c.origin)));
            p.collision.push(c);
        }
        owners[pi].extend(child_owners);
        for mut v in child_link.visual {
            v.origin = pose(&compose(&t, &iso(&v.origin)));
            p.visual.push(v);
        }
        add_inertial(&mut p.inertial, &child_link.inertial, &t);
        for j in robot.joints.iter_mut().filter(|j| j.parent.link == child) {
            j.parent.link = parent.clone();
            j.origin = pose(&compose(&t, &iso(&j.origin)));
        }
        for f in frames.iter_mut().filter(|f| f.link == child) {
            f.link = parent.clone();
            f.pose = pose(&compose(&t, &iso(&f.pose)));
        }
        frames.push(Frame {
            name: child,
            link: parent,
            pose: pose(&t),
        });
    }
    Merged {
        robot,
        frames,
        collision_owners: owners,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merging_keeps_mass_com_and_inertia() {
        let text = r#"<robot name="r">
          <link name="a"><inertial><origin xyz="0.1 0 0" rpy="0 0 0"/><mass value="2"/>
            <inertia ixx="1" ixy="0" ixz="0" iyy="2" iyz="0" izz="3"/></inertial></link>
          <link name="b"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1"/>
            <inertia ixx="0.5" ixy="0" ixz="0" iyy="0.5" iyz="0" izz="0.5"/></inertial>
            <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><sphere radius="0.1"/></geometry></collision></link>
          <joint name="j" type="fixed"><parent link="a"/><child link="b"/><origin xyz="0 0 0.3" rpy="0 0 1.5707963267948966"/></joint>
        </robot>"#;
        let m = merge_fixed_links(&urdf_rs::read_from_string(text).unwrap());
        assert_eq!(m.robot.links.len(), 1);
        let i = &m.robot.links[0].inertial;
        assert!((i.mass.value - 3.0).abs() < 1e-12);
        let c = [0.2 / 3.0, 0.0, 0.1];
        assert!(
            i.origin
                .xyz
                .0
                .iter()
                .zip(c)
                .all(|(a, b)| (a - b).abs() < 1e-12)
        );
        // ixx: 1 + 2·(0.1²) + 0.5 + 1·(0.2²); the 1.0 and 0.5 about x and z.
        let ixx = 1.0 + 2.0 * 0.01 + 0.5 + 0.04;
        assert!((i.inertia.ixx - ixx).abs() < 1e-9, "{}", i.inertia.ixx);
        let zz = 3.0 + 2.0 * (0.1f64 - 0.2 / 3.0).powi(2) + 0.5 + (0.2f64 / 3.0).powi(2);
        assert!((i.inertia.izz - zz).abs() < 1e-9);
        assert_eq!(m.collision_owners[0], vec!["b".to_string()]);
        assert!((m.robot.links[0].collision[0].origin.xyz[2] - 0.4).abs() < 1e-12);
        assert_eq!(
            (
                m.frames.len(),
                m.frames[0].name.as_str(),
                m.frames[0].link.as_str()
            ),
            (1, "b", "a")
        );
        assert!(
            (m.frames[0].pose.xyz[2] - 0.3).abs() < 1e-12
                && (m.frames[0].pose.rpy[2] - std::f64::consts::FRAC_PI_2).abs() < 1e-12
        );
    }
}
