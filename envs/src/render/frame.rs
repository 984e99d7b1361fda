//! The frame being drawn: a depth buffer and per-pixel shades, resolved into an [`Image`].

use super::camera::{NEAR, View};
use super::image::Image;
use super::math::Vec3;
use super::mesh::Mesh;
use super::raster::{ScreenVertex, fill_triangle};
use super::shading::Shade;
use super::shadow::ShadowMap;

/// A frame in progress.
pub(crate) struct Frame {
    /// Width (pixels).
    pub(crate) width: usize,
    /// Height (pixels).
    pub(crate) height: usize,
    /// Per pixel, 1 / camera depth of the nearest surface so far (0: nothing, sky).
    pub(crate) inv_depth: Vec<f32>,
    /// Per pixel, the nearest surface's shade.
    pub(crate) shade: Vec<Shade>,
}

/// A triangle corner in camera space with its shade, before projection.
#[derive(Clone, Copy, Debug)]
struct CameraVertex {
    /// Camera-space position (right, up, depth).
    position: Vec3,
    /// Shade at this corner.
    shade: Shade,
}

impl CameraVertex {
    /// Linear interpolation from `self` (t = 0) to `o` (t = 1).
    fn lerp(self, o: Self, t: f32) -> Self {
        Self {
            position: self.position.lerp(o.position, t),
            shade: self.shade.lerp(o.shade, t),
        }
    }
}

impl Frame {
    /// An empty `width x height` frame.
    pub(crate) fn new(width: usize, height: usize) -> Self {
        let n = width * height;
        Self {
            width,
            height,
            inv_depth: vec![0.0; n],
            shade: vec![Shade::default(); n],
        }
    }

    /// Draws `mesh` (world frame) in base colour `color`, depth-tested.
    pub(crate) fn draw(&mut self, mesh: &Mesh, color: [u8; 3], view: &View, light: Vec3) {
        let color = Vec3::from(color.map(f32::from));
        let corners: Vec<CameraVertex> = mesh
            .positions
            .iter()
            .zip(&mesh.normals)
            .map(|(&p, &n)| CameraVertex {
                position: view.camera_space(p),
                shade: Shade::new(color, n, light),
            })
            .collect();
        for t in &mesh.triangles {
            let tri = t.map(|i| corners[i as usize]);
            if tri.iter().all(|c| c.position.z >= NEAR) {
                self.fill(tri, view);
            } else {
                let clipped = clip_near(tri);
                for k in 1..clipped.len().saturating_sub(1) {
                    self.fill([clipped[0], clipped[k], clipped[k + 1]], view);
                }
            }
        }
    }

    /// Rasterises one triangle wholly in front of the near plane.
    fn fill(&mut self, tri: [CameraVertex; 3], view: &View) {
        let screen = tri.map(|c| {
            let (x, y) = view.project(c.position);
            ScreenVertex {
                x,
                y,
                key: 1.0 / c.position.z,
            }
        });
        let shades = tri.map(|c| c.shade);
        let keys = screen.map(|s| s.key);
        let (inv_depth, shade) = (&mut self.inv_depth, &mut self.shade);
        fill_triangle(screen, self.width, self.height, |i, key, w| {
            if key > inv_depth[i] {
                inv_depth[i] = key;
                // Perspective-correct weights: screen weights scaled by 1 / depth.
                let s = 1.0 / key;
                let pw = [w[0] * keys[0] * s, w[1] * keys[1] * s, w[2] * keys[2] * s];
                shade[i] = Shade::blend(shades, pw);
            }
        });
    }

    /// The finished image: each pixel's shade lit by what of the light `shadows` lets through.
    pub(crate) fn resolve(&self, view: &View, shadows: &ShadowMap) -> Image {
        let mut rgb = Vec::with_capacity(self.width * self.height * 3);
        for py in 0..self.height {
            for px in 0..self.width {
                let i = py * self.width + px;
                let shade = self.shade[i];
                // Only directly lit surfaces need the shadow test.
                let lit = shade.direct.x + shade.direct.y + shade.direct.z > 0.0;
                let visibility = if lit && self.inv_depth[i] > 0.0 {
                    let ray = view.ray(px as f32 + 0.5, py as f32 + 0.5);
                    shadows.visibility(view.eye + ray * (1.0 / self.inv_depth[i]))
                } else {
                    1.0
                };
                let c = shade.lit(visibility);
                // Clamped first, so truncating `v + 0.5` rounds to nearest.
                rgb.extend([c.x, c.y, c.z].map(|v| (v.clamp(0.0, 255.0) + 0.5) as u8));
            }
        }
        Image {
            width: self.width as u32,
            height: self.height as u32,
            rgb,
        }
    }
}

/// The part of triangle `tri` at depth >= [`NEAR`], as a convex polygon of 0, 3 or 4 corners.
fn clip_near(tri: [CameraVertex; 3]) -> Vec<CameraVertex> {
    let mut out = Vec::with_capacity(4);
    for k in 0..3 {
        let (a, b) = (tri[k], tri[(k + 1) % 3]);
        let (a_in, b_in) = (a.position.z >= NEAR, b.position.z >= NEAR);
        if a_in {
            out.push(a);
        }
        if a_in != b_in {
            let t = (NEAR - a.position.z) / (b.position.z - a.position.z);
            out.push(a.lerp(b, t));
        }
    }
    out
}
