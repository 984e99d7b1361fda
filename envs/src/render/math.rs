//! The little 3-vector and quaternion algebra the renderer needs.

use std::ops::{Add, Mul, Neg, Sub};

/// A 3-vector of `f32`, by value.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Vec3 {
    pub(crate) x: f32,
    pub(crate) y: f32,
    pub(crate) z: f32,
}

impl Vec3 {
    /// The vector `(x, y, z)`.
    pub(crate) const fn new(x: f32, y: f32, z: f32) -> Self {
        Self { x, y, z }
    }

    /// Dot product.
    pub(crate) fn dot(self, o: Self) -> f32 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// Cross product.
    pub(crate) fn cross(self, o: Self) -> Self {
        Self::new(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }

    /// Euclidean length.
    pub(crate) fn length(self) -> f32 {
        self.dot(self).sqrt()
    }

    /// This vector scaled to unit length, or `fallback` where it is (nearly) zero.
    pub(crate) fn normalized_or(self, fallback: Self) -> Self {
        let len = self.length();
        if len > 1e-12 {
            self * (1.0 / len)
        } else {
            fallback
        }
    }

    /// Component-wise product.
    pub(crate) fn mul_elem(self, o: Self) -> Self {
        Self::new(self.x * o.x, self.y * o.y, self.z * o.z)
    }

    /// Linear interpolation from `self` (t = 0) to `o` (t = 1).
    pub(crate) fn lerp(self, o: Self, t: f32) -> Self {
        self + (o - self) * t
    }
}

impl From<[f32; 3]> for Vec3 {
    fn from(a: [f32; 3]) -> Self {
        Self::new(a[0], a[1], a[2])
    }
}

impl Add for Vec3 {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl Sub for Vec3 {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl Mul<f32> for Vec3 {
    type Output = Self;
    fn mul(self, s: f32) -> Self {
        Self::new(self.x * s, self.y * s, self.z * s)
    }
}

impl Neg for Vec3 {
    type Output = Self;
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y, -self.z)
    }
}

/// A rotation as a unit quaternion, applied to vectors.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Rotation {
    /// The vector part `(x, y, z)`.
    v: Vec3,
    /// The scalar part.
    w: f32,
}

impl Rotation {
    /// The rotation of quaternion `[x, y, z, w]`, renormalised; a zero quaternion is the identity.
    pub(crate) fn from_xyzw(q: [f32; 4]) -> Self {
        let norm = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
        if norm < 1e-12 || !norm.is_finite() {
            return Self {
                v: Vec3::default(),
                w: 1.0,
            };
        }
        let s = 1.0 / norm;
        Self {
            v: Vec3::new(q[0] * s, q[1] * s, q[2] * s),
            w: q[3] * s,
        }
    }

    /// `p` rotated: `p + 2w (v × p) + 2 v × (v × p)`.
    pub(crate) fn apply(self, p: Vec3) -> Vec3 {
        let t = self.v.cross(p) * 2.0;
        p + t * self.w + self.v.cross(t)
    }
}
