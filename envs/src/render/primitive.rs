//! What is drawn: primitive shapes placed in the world (a scene is a `&[Primitive]`).

/// A primitive shape in its local frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A ball centred on the local origin.
    Sphere {
        /// Radius (m).
        radius: f32,
    },
    /// A box centred on the local origin, aligned with the local axes.
    Cuboid {
        /// Half the box's size along local x, y and z (m).
        half_extents: [f32; 3],
    },
    /// A flat-capped cylinder centred on the local origin, its axis along local y.
    Cylinder {
        /// Radius (m).
        radius: f32,
        /// Half the length along the axis (m).
        half_height: f32,
    },
    /// A cylinder with hemispherical caps, its axis along local y.
    Capsule {
        /// Radius of the body and of the caps (m).
        radius: f32,
        /// Half the segment between the two cap centres (m); the total length is
        /// `2 * (half_height + radius)`.
        half_height: f32,
    },
}

impl Shape {
    /// Volume, m³ (the catch env spreads an object's mass over its parts by it).
    #[must_use]
    pub fn volume(&self) -> f32 {
        use std::f32::consts::PI;
        match *self {
            Shape::Sphere { radius } => 4.0 / 3.0 * PI * radius.powi(3),
            Shape::Cuboid { half_extents: h } => 8.0 * h[0] * h[1] * h[2],
            Shape::Cylinder {
                radius,
                half_height,
            } => PI * radius * radius * 2.0 * half_height,
            Shape::Capsule {
                radius,
                half_height,
            } => PI * radius * radius * 2.0 * half_height + 4.0 / 3.0 * PI * radius.powi(3),
        }
    }
}

/// A shape placed in the world (z up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Primitive {
    /// The shape, in its local frame.
    pub shape: Shape,
    /// Where the local origin lies in the world (m).
    pub position: [f32; 3],
    /// The local frame's orientation, a unit quaternion `[x, y, z, w]` (renormalised when drawn).
    pub rotation: [f32; 4],
    /// Base colour (sRGB), shaded by the light when drawn.
    pub color: [u8; 3],
}

impl Primitive {
    /// The identity quaternion, `[0, 0, 0, 1]`.
    pub const IDENTITY: [f32; 4] = [0.0, 0.0, 0.0, 1.0];

    /// `shape` at `position`, unrotated, in `color`.
    pub fn new(shape: Shape, position: [f32; 3], color: [u8; 3]) -> Self {
        Self {
            shape,
            position,
            rotation: Self::IDENTITY,
            color,
        }
    }

    /// This primitive with its orientation set to `rotation` (`[x, y, z, w]`).
    #[must_use]
    pub fn rotated(mut self, rotation: [f32; 4]) -> Self {
        self.rotation = rotation;
        self
    }
}
