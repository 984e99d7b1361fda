//! What lies behind the primitives: a checkered ground plane at z = 0 fading into a sky
//! gradient at the horizon.

use super::camera::View;
use super::frame::Frame;
use super::math::Vec3;
use super::shading::Shade;

/// Sky colour at the horizon, also what the ground fades into far away.
const HORIZON: Vec3 = Vec3::new(222.0, 230.0, 238.0);
/// Sky colour overhead.
const ZENITH: Vec3 = Vec3::new(120.0, 165.0, 215.0);
/// The two ground tile colours.
const GROUND: [Vec3; 2] = [
    Vec3::new(200.0, 200.0, 196.0),
    Vec3::new(184.0, 184.0, 180.0),
];
/// Ground tile size (m).
const TILE: f32 = 0.5;
/// Distance at which the ground has faded halfway into the horizon colour (m).
const FOG: f32 = 18.0;

/// Fills every pixel of `frame` with sky or ground; ground pixels get a depth so primitives
/// under z = 0 are hidden and shadows can fall on it.
pub(crate) fn paint(frame: &mut Frame, view: &View, light: Vec3) {
    let ground_up = Vec3::new(0.0, 0.0, 1.0);
    for py in 0..frame.height {
        for px in 0..frame.width {
            let ray = view.ray(px as f32 + 0.5, py as f32 + 0.5);
            let i = py * frame.width + px;
            if ray.z < 0.0 && view.eye.z > 0.0 {
                let depth = -view.eye.z / ray.z;
                let hit = view.eye + ray * depth;
                let tile = (floor(hit.x / TILE) + floor(hit.y / TILE)) & 1;
                let shade = Shade::new(GROUND[tile as usize], ground_up, light);
                let distance = (hit - view.eye).length();
                // Fog mixes the final colour towards the horizon: fold it into both parts so
                // `ambient + direct * visibility` stays right.
                let fog = distance / (distance + FOG);
                frame.shade[i] = Shade {
                    ambient: shade.ambient.lerp(HORIZON, fog),
                    direct: shade.direct * (1.0 - fog),
                };
                frame.inv_depth[i] = 1.0 / depth;
            } else {
                let elevation = (ray.z / ray.length()).clamp(0.0, 1.0);
                let t = elevation.sqrt();
                frame.shade[i] = Shade {
                    ambient: HORIZON.lerp(ZENITH, t),
                    direct: Vec3::default(),
                };
                frame.inv_depth[i] = 0.0;
            }
        }
    }
}

/// `x` rounded down, saturating far out (cheaper than `f32::floor` without SSE4.1).
fn floor(x: f32) -> i64 {
    let i = x as i64;
    if (i as f32) > x { i - 1 } else { i }
}
