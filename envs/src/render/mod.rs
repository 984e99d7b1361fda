//! A small software renderer for scenes of primitive shapes, for replays without a GPU or a
//! display: `zoo replay --env bimanual-catch --out episode.gif`.
//!
//! Each [`Primitive`] is tessellated into triangles (spheres and capsules as UV spheres,
//! cylinders with 16 segments and flat caps, cuboids as 12 triangles), placed in the world
//! (z up) and drawn with a depth buffer through a pinhole [`Camera`]. Shading is Gouraud:
//! ambient (a little stronger on upward faces) plus Lambert from one fixed directional light,
//! whose shadows come from a shadow map (4 mm texels or coarser, at most 1024²). Behind
//! everything lies a checkered light-grey ground plane at z = 0 (it hides what is below it
//! and receives shadows) under a sky gradient. [`write_png`] saves a still, [`write_gif`] a
//! looping animation with one median-cut palette for all its frames.
//!
//! ```no_run
//! use zoo_envs::render::{Camera, Primitive, Shape, render, write_png};
//! let ball = Primitive::new(Shape::Sphere { radius: 0.1 }, [0.4, 0.0, 1.5], [255, 140, 0]);
//! let image = render(&[ball], &Camera::bimanual_default());
//! write_png(std::path::Path::new("ball.png"), &image)?;
//! # Ok::<(), std::io::Error>(())
//! ```

mod animation;
mod backdrop;
mod camera;
mod frame;
mod image;
mod math;
mod mesh;
mod palette;
pub mod primitive;
mod raster;
mod shading;
mod shadow;
#[cfg(test)]
mod tests;

pub use animation::write_gif;
pub use camera::Camera;
pub use image::{Image, write_png};
pub use mesh::{TriMesh, tessellate};
pub use primitive::{Primitive, Shape};

/// Renders `primitives` as seen by `camera`: a `camera.width x camera.height` RGB image.
pub fn render(primitives: &[Primitive], camera: &Camera) -> Image {
    let view = camera::View::new(camera);
    let light = shading::light_dir();
    let meshes: Vec<mesh::Mesh> = primitives.iter().map(mesh::Mesh::placed).collect();
    let shadows = shadow::ShadowMap::new(&meshes, light);
    let mut frame = frame::Frame::new(camera.width as usize, camera.height as usize);
    backdrop::paint(&mut frame, &view, light);
    for (mesh, primitive) in meshes.iter().zip(primitives) {
        frame.draw(mesh, primitive.color, &view, light);
    }
    frame.resolve(&view, &shadows)
}

/// Renders `primitives` as [`render`] does (same tessellation, projection and lighting) but
/// without ground, sky or shadows: every pixel no primitive covers is `background`. For
/// silhouette comparisons (the replay page's browser test thresholds both images against a
/// flat background).
pub fn render_plain(primitives: &[Primitive], camera: &Camera, background: [u8; 3]) -> Image {
    let view = camera::View::new(camera);
    let light = shading::light_dir();
    let mut frame = frame::Frame::new(camera.width as usize, camera.height as usize);
    let flat = shading::Shade {
        ambient: math::Vec3::from(background.map(f32::from)),
        direct: math::Vec3::default(),
    };
    frame.shade.fill(flat);
    for primitive in primitives {
        frame.draw(
            &mesh::Mesh::placed(primitive),
            primitive.color,
            &view,
            light,
        );
    }
    frame.resolve(&view, &shadow::ShadowMap::new(&[], light))
}
