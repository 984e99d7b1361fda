//! The 15 catch objects of `assets/objects.toml` (MISSION §6): parsing and validation.
//!
//! Plain data only (no physics types): the physics module turns parts into colliders.

use crate::render::Shape;
use serde::Deserialize;
use std::path::Path;
use zoo_core::ZooError;

/// Number of object slots in the observation.
pub const NUM_OBJECTS: usize = 15;

/// One primitive part of an object, placed in the object frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// Shape and size, in the part's frame (a box is a [`Shape::Cuboid`]).
    pub shape: Shape,
    /// Centre in the object frame, m.
    pub pos: [f32; 3],
    /// Orientation as a quaternion (x, y, z, w) in the object frame.
    pub quat: [f32; 4],
}

/// One catch object.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectDesc {
    /// Name, e.g. `gymball`.
    pub name: String,
    /// Observation slot, 0..15.
    pub slot: usize,
    /// Reference mass, kg (the default object set).
    pub mass: f32,
    /// Mass of the `realistic` option, kg.
    pub realistic_mass: f32,
    /// Size s, m: the object is dropped when its height above the table is below s/2 + 0.01.
    pub size: f32,
    /// The parts.
    pub parts: Vec<Part>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    object: Vec<RawObject>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObject {
    name: String,
    slot: usize,
    mass: f64,
    realistic_mass: f64,
    size: f64,
    shapes: Vec<RawPart>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPart {
    kind: String,
    radius: Option<f64>,
    half_extents: Option<[f64; 3]>,
    half_height: Option<f64>,
    pos: [f64; 3],
    rot: [f64; 3],
}

/// Quaternion (x, y, z, w) of URDF-style fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll).
#[must_use]
pub fn rpy_to_quat(roll: f64, pitch: f64, yaw: f64) -> [f32; 4] {
    let (sr, cr) = (roll / 2.0).sin_cos();
    let (sp, cp) = (pitch / 2.0).sin_cos();
    let (sy, cy) = (yaw / 2.0).sin_cos();
    [
        (sr * cp * cy - cr * sp * sy) as f32,
        (cr * sp * cy + sr * cp * sy) as f32,
        (cr * cp * sy - sr * sp * cy) as f32,
        (cr * cp * cy + sr * sp * sy) as f32,
    ]
}

fn bad(path: &Path, what: impl std::fmt::Display) -> ZooError {
    ZooError::Env(format!("{}: {what}", path.display()))
}

/// Reads `objects.toml`.
pub fn load_objects(path: &Path) -> Result<Vec<ObjectDesc>, ZooError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad(path, format!("cannot read the objects file: {e}")))?;
    parse_objects(&text, path)
}

/// Parses and validates the text of `objects.toml`; `path` names the source in errors.
///
/// The file must hold exactly the 15 slots 0..14, each once, with positive finite masses and sizes
/// and at least one part of positive size.
pub fn parse_objects(text: &str, path: &Path) -> Result<Vec<ObjectDesc>, ZooError> {
    let file: File = toml::from_str(text)
        .map_err(|e| bad(path, format!("malformed objects file: {}", e.message())))?;
    let mut out: Vec<Option<ObjectDesc>> = vec![None; NUM_OBJECTS];
    for o in file.object {
        let el = format!("object `{}`", o.name);
        if o.slot >= NUM_OBJECTS {
            return Err(bad(
                path,
                format!("{el}: slot {} is not in 0..{}", o.slot, NUM_OBJECTS - 1),
            ));
        }
        for (k, v) in [
            ("mass", o.mass),
            ("realistic_mass", o.realistic_mass),
            ("size", o.size),
        ] {
            if !v.is_finite() || v <= 0.0 {
                return Err(bad(
                    path,
                    format!("{el}: `{k}` must be a positive finite number, got {v}"),
                ));
            }
        }
        if o.shapes.is_empty() {
            return Err(bad(path, format!("{el}: no shapes")));
        }
        let mut parts = Vec::new();
        for (i, p) in o.shapes.iter().enumerate() {
            let pel = format!("{el} shape {i}");
            let need = |v: Option<f64>, k: &str| -> Result<f32, ZooError> {
                let v = v.ok_or_else(|| bad(path, format!("{pel} ({}): missing `{k}`", p.kind)))?;
                if !v.is_finite() || v <= 0.0 {
                    return Err(bad(
                        path,
                        format!("{pel}: `{k}` must be a positive finite number, got {v}"),
                    ));
                }
                Ok(v as f32)
            };
            let shape = match p.kind.as_str() {
                "sphere" => Shape::Sphere {
                    radius: need(p.radius, "radius")?,
                },
                "box" => {
                    let h = p
                        .half_extents
                        .ok_or_else(|| bad(path, format!("{pel} (box): missing `half_extents`")))?;
                    let mut he = [0.0f32; 3];
                    for (d, v) in he.iter_mut().zip(h) {
                        *d = need(Some(v), "half_extents")?;
                    }
                    Shape::Cuboid { half_extents: he }
                }
                "cylinder" => Shape::Cylinder {
                    radius: need(p.radius, "radius")?,
                    half_height: need(p.half_height, "half_height")?,
                },
                "capsule" => Shape::Capsule {
                    radius: need(p.radius, "radius")?,
                    half_height: need(p.half_height, "half_height")?,
                },
                other => {
                    return Err(bad(
                        path,
                        format!(
                            "{pel}: unsupported kind `{other}` (sphere, box, cylinder, capsule)"
                        ),
                    ));
                }
            };
            if !p.pos.iter().chain(&p.rot).all(|v| v.is_finite()) {
                return Err(bad(path, format!("{pel}: non-finite `pos` or `rot`")));
            }
            parts.push(Part {
                shape,
                pos: p.pos.map(|v| v as f32),
                quat: rpy_to_quat(p.rot[0], p.rot[1], p.rot[2]),
            });
        }
        if out[o.slot].is_some() {
            return Err(bad(path, format!("{el}: slot {} is used twice", o.slot)));
        }
        out[o.slot] = Some(ObjectDesc {
            name: o.name,
            slot: o.slot,
            mass: o.mass as f32,
            realistic_mass: o.realistic_mass as f32,
            size: o.size as f32,
            parts,
        });
    }
    let mut objects = Vec::with_capacity(NUM_OBJECTS);
    for (slot, o) in out.into_iter().enumerate() {
        objects.push(o.ok_or_else(|| {
            bad(
                path,
                format!("no object in slot {slot} (the file must define slots 0..14)"),
            )
        })?);
    }
    for (i, a) in objects.iter().enumerate() {
        if objects[..i].iter().any(|b| b.name == a.name) {
            return Err(bad(path, format!("object name `{}` is used twice", a.name)));
        }
    }
    Ok(objects)
}
