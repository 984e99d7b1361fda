//! The lighting model: one directional light (Lambert) plus a sky-tinted ambient term.

use super::math::Vec3;

/// Ambient share on a surface facing sideways.
const AMBIENT: f32 = 0.32;
/// Extra ambient on a surface facing up (and less facing down): light from the sky.
const SKY_AMBIENT: f32 = 0.10;
/// Diffuse share at normal incidence.
const DIFFUSE: f32 = 0.68;

/// The unit direction towards the light: from above, a little to the camera's left.
pub(crate) fn light_dir() -> Vec3 {
    Vec3::new(0.15, -0.55, 1.0).normalized_or(Vec3::new(0.0, 0.0, 1.0))
}

/// A surface point's colour split into the part the shadow test leaves alone (ambient) and
/// the part it removes (direct light), both in 0..=255 units.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Shade {
    /// Ambient colour.
    pub(crate) ambient: Vec3,
    /// Direct-light colour.
    pub(crate) direct: Vec3,
}

impl Shade {
    /// The shade of base colour `color` (0..=255) at unit normal `n` under light `light`.
    pub(crate) fn new(color: Vec3, n: Vec3, light: Vec3) -> Self {
        let ambient = AMBIENT + SKY_AMBIENT * n.z;
        let direct = DIFFUSE * n.dot(light).max(0.0);
        Self {
            ambient: color * ambient,
            direct: color * direct,
        }
    }

    /// Weighted sum of three shades (barycentric interpolation).
    pub(crate) fn blend(s: [Self; 3], w: [f32; 3]) -> Self {
        Self {
            ambient: s[0].ambient * w[0] + s[1].ambient * w[1] + s[2].ambient * w[2],
            direct: s[0].direct * w[0] + s[1].direct * w[1] + s[2].direct * w[2],
        }
    }

    /// Linear interpolation from `self` (t = 0) to `o` (t = 1).
    pub(crate) fn lerp(self, o: Self, t: f32) -> Self {
        Self {
            ambient: self.ambient.lerp(o.ambient, t),
            direct: self.direct.lerp(o.direct, t),
        }
    }

    /// The final colour given the light's visibility in 0..=1.
    pub(crate) fn lit(self, visibility: f32) -> Vec3 {
        self.ambient + self.direct * visibility
    }
}
