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
