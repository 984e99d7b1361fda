//! The pinhole camera and its view transform.

use super::math::Vec3;

/// A pinhole camera looking from `eye` at `target`, z up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Where the camera is (m, world frame).
    pub eye: [f32; 3],
    /// The point at the image centre (m, world frame).
    pub target: [f32; 3],
    /// Vertical field of view (degrees).
    pub fov_y_deg: f32,
    /// Image width (pixels).
    pub width: u32,
    /// Image height (pixels).
    pub height: u32,
}

impl Camera {
    /// A 3/4 view of the bimanual-catch scene: the table at the origin (top at z = 1.025),
    /// the robots at x ≈ -0.34 and objects thrown from x ≈ +0.6 towards them; 45°, 480x360.
    pub fn bimanual_default() -> Self {
        Self {
            eye: [1.6, -1.4, 2.0],
            target: [0.0, 0.0, 1.2],
            fov_y_deg: 45.0,
            width: 480,
            height: 360,
        }
    }
}

/// Camera-space depth below which geometry is clipped (m).
pub(crate) const NEAR: f32 = 0.01;

/// A camera's orthonormal view basis and projection, ready to transform points.
#[derive(Clone, Copy, Debug)]
pub(crate) struct View {
    /// The eye position.
    pub(crate) eye: Vec3,
    /// Image right, in the world.
    right: Vec3,
    /// Image up, in the world.
    up: Vec3,
    /// Viewing direction, in the world.
    forward: Vec3,
    /// Focal length in pixels.
    focal: f32,
    /// Image centre x (pixels).
    cx: f32,
    /// Image centre y (pixels).
    cy: f32,
}

impl View {
    /// The view of `camera`; a degenerate camera (eye on target, or looking straight up or
    /// down) still gets a valid basis.
    pub(crate) fn new(camera: &Camera) -> Self {
        let eye = Vec3::from(camera.eye);
        let forward = (Vec3::from(camera.target) - eye).normalized_or(Vec3::new(1.0, 0.0, 0.0));
        let world_up = Vec3::new(0.0, 0.0, 1.0);
        let right = forward
            .cross(world_up)
            .normalized_or(Vec3::new(0.0, -1.0, 0.0));
        let up = right.cross(forward);
        let fov = camera.fov_y_deg.clamp(1.0, 179.0).to_radians();
        let focal = 0.5 * camera.height as f32 / (0.5 * fov).tan();
        Self {
            eye,
            right,
            up,
            forward,
            focal,
            cx: 0.5 * camera.width as f32,
            cy: 0.5 * camera.height as f32,
        }
    }

    /// A world point in camera space: (right, up, depth along the view).
    pub(crate) fn camera_space(&self, p: Vec3) -> Vec3 {
        let d = p - self.eye;
        Vec3::new(d.dot(self.right), d.dot(self.up), d.dot(self.forward))
    }

    /// The pixel coordinates (x right, y down) of a camera-space point with depth > 0.
    pub(crate) fn project(&self, c: Vec3) -> (f32, f32) {
        let s = self.focal / c.z;
        (self.cx + c.x * s, self.cy - c.y * s)
    }

    /// The world direction through pixel position `(px, py)`, scaled to unit depth, so the
    /// point at camera depth `z` on that ray is `eye + ray * z`.
    pub(crate) fn ray(&self, px: f32, py: f32) -> Vec3 {
        self.forward
            + self.right * ((px - self.cx) / self.focal)
            + self.up * ((self.cy - py) / self.focal)
    }
}
