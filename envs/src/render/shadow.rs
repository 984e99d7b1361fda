//! A shadow map: depth of the nearest caster as seen along the light direction.

use super::math::Vec3;
use super::mesh::Mesh;
use super::raster::{ScreenVertex, fill_triangle};

/// Largest shadow map side (texels).
const MAX_SIZE: usize = 1024;
/// Smallest texel (m): finer buys nothing at replay resolutions.
const MIN_TEXEL: f32 = 0.004;
/// Constant depth bias against self-shadowing (m).
const BIAS: f32 = 0.004;

/// An orthographic depth map of the casters, looked up to test whether a point is lit.
pub(crate) struct ShadowMap {
    /// Light-space axis spanning map columns.
    u_axis: Vec3,
    /// Light-space axis spanning map rows.
    v_axis: Vec3,
    /// Direction the light travels (depth grows along it).
    along: Vec3,
    /// Light-space `(u, v)` of texel (0, 0)'s corner.
    origin: (f32, f32),
    /// Texels per metre.
    scale: f32,
    /// Map width (texels).
    width: usize,
    /// Map height (texels).
    height: usize,
    /// Per texel, minus the depth of the nearest caster (`-inf` where there is none).
    keys: Vec<f32>,
}

impl ShadowMap {
    /// The map of `casters` lit from direction `light` (unit, towards the light).
    pub(crate) fn new(casters: &[Mesh], light: Vec3) -> Self {
        let along = -light;
        let u_axis = along
            .cross(Vec3::new(0.0, 0.0, 1.0))
            .normalized_or(Vec3::new(1.0, 0.0, 0.0));
        let v_axis = u_axis.cross(along);
        let (mut lo, mut hi) = (
            (f32::INFINITY, f32::INFINITY),
            (f32::NEG_INFINITY, f32::NEG_INFINITY),
        );
        for p in casters.iter().flat_map(|m| &m.positions) {
            let (u, v) = (p.dot(u_axis), p.dot(v_axis));
            lo = (lo.0.min(u), lo.1.min(v));
            hi = (hi.0.max(u), hi.1.max(v));
        }
        let extent = (hi.0 - lo.0).max(hi.1 - lo.1);
        let mut map = Self {
            u_axis,
            v_axis,
            along,
            origin: lo,
            scale: 0.0,
            width: 0,
            height: 0,
            keys: Vec::new(),
        };
        if !(extent.is_finite() && extent > 0.0) {
            return map;
        }
        // A texel's margin all round so edge casters are not cut.
        map.scale = ((MAX_SIZE - 2) as f32 / extent).min(1.0 / MIN_TEXEL);
        map.origin = (lo.0 - 1.0 / map.scale, lo.1 - 1.0 / map.scale);
        map.width = (((hi.0 - lo.0) * map.scale).ceil() as usize + 2).min(MAX_SIZE);
        map.height = (((hi.1 - lo.1) * map.scale).ceil() as usize + 2).min(MAX_SIZE);
        map.keys = vec![f32::NEG_INFINITY; map.width * map.height];
        for mesh in casters {
            let texels: Vec<ScreenVertex> = mesh
                .positions
                .iter()
                .map(|&p| {
                    let (x, y) = map.texel(p);
                    ScreenVertex {
                        x,
                        y,
                        key: -p.dot(along),
                    }
                })
                .collect();
            for t in &mesh.triangles {
                let tri = t.map(|i| texels[i as usize]);
                fill_triangle(tri, map.width, map.height, |i, key, _| {
                    if key > map.keys[i] {
                        map.keys[i] = key;
                    }
                });
            }
        }
        map
    }

    /// Continuous texel coordinates of world point `p`.
    fn texel(&self, p: Vec3) -> (f32, f32) {
        (
            (p.dot(self.u_axis) - self.origin.0) * self.scale,
            (p.dot(self.v_axis) - self.origin.1) * self.scale,
        )
    }

    /// How much of the light reaches world point `p`: 1 lit, 0 in shadow, in between at a
    /// shadow's edge (3x3 percentage-closer filtering).
    pub(crate) fn visibility(&self, p: Vec3) -> f32 {
        if self.keys.is_empty() {
            return 1.0;
        }
        let (x, y) = self.texel(p);
        // Bias grows with the texel size so sloped receivers do not shadow themselves.
        let key = -p.dot(self.along) + BIAS + 1.5 / self.scale;
        let (cx, cy) = (x.floor() as i64, y.floor() as i64);
        if cx < -1 || cy < -1 || cx > self.width as i64 || cy > self.height as i64 {
            return 1.0;
        }
        let mut lit = 0u32;
        for ty in cy - 1..=cy + 1 {
            for tx in cx - 1..=cx + 1 {
                let inside =
                    (0..self.width as i64).contains(&tx) && (0..self.height as i64).contains(&ty);
                if !inside || self.keys[ty as usize * self.width + tx as usize] <= key {
                    lit += 1;
                }
            }
        }
        lit as f32 / 9.0
    }
}
