//! Tessellation of [`Shape`]s into triangle meshes with per-vertex normals.

use super::math::{Rotation, Vec3};
use super::primitive::{Primitive, Shape};

/// Segments around a sphere's or capsule's axis.
const ROUND_SEGMENTS: usize = 16;
/// Latitude bands from pole to pole of a sphere or capsule (even, so the equator is a ring).
const ROUND_BANDS: usize = 10;
/// Segments around a cylinder's axis.
const CYLINDER_SEGMENTS: usize = 16;

/// An indexed triangle mesh in a shape's local frame.
#[derive(Clone, Debug, Default)]
pub(crate) struct Mesh {
    /// Vertex positions.
    pub(crate) positions: Vec<Vec3>,
    /// Unit vertex normals, one per position.
    pub(crate) normals: Vec<Vec3>,
    /// Triangles as indices into `positions`.
    pub(crate) triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Adds a vertex and returns its index.
    fn vertex(&mut self, p: Vec3, n: Vec3) -> u32 {
        self.positions.push(p);
        self.normals.push(n);
        (self.positions.len() - 1) as u32
    }

    /// Adds the quad `a b c d` (in order around its edge) as two triangles.
    fn quad(&mut self, a: u32, b: u32, c: u32, d: u32) {
        self.triangles.push([a, b, c]);
        self.triangles.push([a, c, d]);
    }

    /// The mesh of `shape`; negative sizes are taken as their magnitude.
    pub(crate) fn of(shape: &Shape) -> Self {
        match *shape {
            Shape::Sphere { radius } => Self::capsule(radius.abs(), 0.0),
            Shape::Capsule {
                radius,
                half_height,
            } => Self::capsule(radius.abs(), half_height.abs()),
            Shape::Cylinder {
                radius,
                half_height,
            } => Self::cylinder(radius.abs(), half_height.abs()),
            Shape::Cuboid { half_extents } => Self::cuboid(Vec3::from(half_extents.map(f32::abs))),
        }
    }

    /// A UV sphere of `radius` whose two hemispheres are pulled apart to `±half_height` along
    /// y, joined by a cylindrical band (no band when `half_height` is 0: a sphere).
    fn capsule(radius: f32, half_height: f32) -> Self {
        let mut mesh = Self::default();
        // Rings from the top pole down; the equator ring is doubled for a capsule's body.
        let mut rings: Vec<(f32, f32)> = Vec::new(); // (polar angle, y offset)
        for band in 0..=ROUND_BANDS {
            let polar = std::f32::consts::PI * band as f32 / ROUND_BANDS as f32;
            if band < ROUND_BANDS / 2 {
                rings.push((polar, half_height));
            } else if band == ROUND_BANDS / 2 {
                rings.push((polar, half_height));
                if half_height > 0.0 {
                    rings.push((polar, -half_height));
                }
            } else {
                rings.push((polar, -half_height));
            }
        }
        let stride = (ROUND_SEGMENTS + 1) as u32;
        for &(polar, offset) in &rings {
            let (sin_p, cos_p) = polar.sin_cos();
            for seg in 0..=ROUND_SEGMENTS {
                let azimuth = std::f32::consts::TAU * seg as f32 / ROUND_SEGMENTS as f32;
                let (sin_a, cos_a) = azimuth.sin_cos();
                let n = Vec3::new(sin_p * cos_a, cos_p, -sin_p * sin_a);
                mesh.vertex(n * radius + Vec3::new(0.0, offset, 0.0), n);
            }
        }
        for ring in 0..rings.len() as u32 - 1 {
            for seg in 0..ROUND_SEGMENTS as u32 {
                let a = ring * stride + seg;
                let b = a + stride;
                mesh.quad(a, b, b + 1, a + 1);
            }
        }
        mesh
    }

    /// A cylinder along y with flat caps.
    fn cylinder(radius: f32, half_height: f32) -> Self {
        let mut mesh = Self::default();
        let around: Vec<(f32, f32)> = (0..=CYLINDER_SEGMENTS)
            .map(|seg| {
                let azimuth = std::f32::consts::TAU * seg as f32 / CYLINDER_SEGMENTS as f32;
                let (s, c) = azimuth.sin_cos();
                (c, -s)
            })
            .collect();
        // Side: smooth radial normals.
        let base = mesh.positions.len() as u32;
        for &(c, s) in &around {
            let n = Vec3::new(c, 0.0, s);
            mesh.vertex(Vec3::new(c * radius, half_height, s * radius), n);
            mesh.vertex(Vec3::new(c * radius, -half_height, s * radius), n);
        }
        for seg in 0..CYLINDER_SEGMENTS as u32 {
            let top = base + 2 * seg;
            mesh.quad(top, top + 1, top + 3, top + 2);
        }
        // Caps: flat normals, fanned from a centre vertex.
        for sign in [1.0f32, -1.0] {
            let n = Vec3::new(0.0, sign, 0.0);
            let centre = mesh.vertex(Vec3::new(0.0, sign * half_height, 0.0), n);
            for &(c, s) in &around {
                mesh.vertex(Vec3::new(c * radius, sign * half_height, s * radius), n);
            }
            for seg in 0..CYLINDER_SEGMENTS as u32 {
                mesh.triangles
                    .push([centre, centre + 1 + seg, centre + 2 + seg]);
            }
        }
        mesh
    }

    /// A box with flat faces (four vertices per face).
    fn cuboid(h: Vec3) -> Self {
        let mut mesh = Self::default();
        let axes = [
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
        ];
        for (i, &axis) in axes.iter().enumerate() {
            let u = axes[(i + 1) % 3];
            let v = axes[(i + 2) % 3];
            for sign in [1.0f32, -1.0] {
                let n = axis * sign;
                let centre = n.mul_elem(h);
                let (du, dv) = (u.mul_elem(h), v.mul_elem(h));
                let a = mesh.vertex(centre - du - dv, n);
                let b = mesh.vertex(centre + du - dv, n);
                let c = mesh.vertex(centre + du + dv, n);
                let d = mesh.vertex(centre - du + dv, n);
                mesh.quad(a, b, c, d);
            }
        }
        mesh
    }
}

/// The triangle mesh the renderer draws for a [`Shape`], in the shape's local frame: for
/// exporters (the replay page, glTF) that must show exactly the geometry of zoo's own frames.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions (m, local frame).
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals, one per position.
    pub normals: Vec<[f32; 3]>,
    /// Triangles as indices into `positions`.
    pub triangles: Vec<[u32; 3]>,
}

/// The tessellation of `shape` that [`crate::render::render`] draws (spheres and capsules as UV
/// spheres of 16 segments and 10 bands, cylinders with 16 segments and flat caps, boxes as 12
/// triangles).
#[must_use]
pub fn tessellate(shape: &Shape) -> TriMesh {
    let mesh = Mesh::of(shape);
    let arr = |v: &Vec3| [v.x, v.y, v.z];
    TriMesh {
        positions: mesh.positions.iter().map(arr).collect(),
        normals: mesh.normals.iter().map(arr).collect(),
        triangles: mesh.triangles,
    }
}

impl Mesh {
    /// The mesh of `primitive`'s shape, moved into the world frame.
    pub(crate) fn placed(primitive: &Primitive) -> Self {
        let mut mesh = Self::of(&primitive.shape);
        let rotation = Rotation::from_xyzw(primitive.rotation);
        let offset = Vec3::from(primitive.position);
        for p in &mut mesh.positions {
            *p = rotation.apply(*p) + offset;
        }
        for n in &mut mesh.normals {
            *n = rotation.apply(*n);
        }
        mesh
    }
}
