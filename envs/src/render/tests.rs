//! Tests of the renderer: coverage, shading, depth order, shadows, clipping and the encoders.

use std::path::PathBuf;

use super::mesh::Mesh;
use super::*;

const RED: [u8; 3] = [210, 40, 40];
const BLUE: [u8; 3] = [40, 60, 210];

/// A camera at (0, -3, 1) looking along +y at (0, 0, 1).
fn front_camera(width: u32, height: u32) -> Camera {
    Camera {
        eye: [0.0, -3.0, 1.0],
        target: [0.0, 0.0, 1.0],
        fov_y_deg: 40.0,
        width,
        height,
    }
}

/// A fresh directory for one test's files.
fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("zoo-render-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Whether channel `ch` of `p` exceeds channel `other` by more than `margin`.
fn leads(p: &[u8], ch: usize, other: usize, margin: i32) -> bool {
    i32::from(p[ch]) > i32::from(p[other]) + margin
}

fn brightness(p: [u8; 3]) -> u32 {
    p.iter().map(|&c| u32::from(c)).sum()
}

/// The table, two arms with hands and an orange ball, roughly as in bimanual catch.
fn demo_scene(ball: [f32; 3]) -> Vec<Primitive> {
    let grey = [150, 150, 158];
    let mut scene = vec![
        Primitive::new(
            Shape::Cuboid {
                half_extents: [0.4025, 0.38, 0.025],
            },
            [0.0, 0.0, 1.0],
            [180, 130, 85],
        ),
        Primitive::new(Shape::Sphere { radius: 0.1 }, ball, [255, 140, 0]),
    ];
    for (leg_x, leg_y) in [(-0.37, -0.35), (-0.37, 0.35), (0.37, -0.35), (0.37, 0.35)] {
        let upright = [
            std::f32::consts::FRAC_1_SQRT_2,
            0.0,
            0.0,
            std::f32::consts::FRAC_1_SQRT_2,
        ];
        scene.push(
            Primitive::new(
                Shape::Cylinder {
                    radius: 0.025,
                    half_height: 0.4875,
                },
                [leg_x, leg_y, 0.4875],
                [110, 80, 55],
            )
            .rotated(upright),
        );
    }
    for side in [-1.0f32, 1.0] {
        let y = side * 0.2;
        // Base, an upper arm leaning forwards and a forearm, then a box hand.
        scene.push(
            Primitive::new(
                Shape::Cylinder {
                    radius: 0.06,
                    half_height: 0.04,
                },
                [-0.34, y, 1.065],
                grey,
            )
            .rotated([
                std::f32::consts::FRAC_1_SQRT_2,
                0.0,
                0.0,
                std::f32::consts::FRAC_1_SQRT_2,
            ]),
        );
        let tilt = |angle: f32| {
            // About y: local y axis (the capsule's) tips from +z... via x then y.
            let (s, c) = (0.5 * angle).sin_cos();
            let qx = [
                std::f32::consts::FRAC_1_SQRT_2,
                0.0,
                0.0,
                std::f32::consts::FRAC_1_SQRT_2,
            ];
            let qy = [0.0, s, 0.0, c];
            quat_mul(qy, qx)
        };
        scene.push(
            Primitive::new(
                Shape::Capsule {
                    radius: 0.045,
                    half_height: 0.15,
                },
                [-0.28, y, 1.25],
                [70, 110, 200],
            )
            .rotated(tilt(0.5)),
        );
        scene.push(
            Primitive::new(
                Shape::Capsule {
                    radius: 0.04,
                    half_height: 0.13,
                },
                [-0.1, y, 1.36],
                [90, 140, 230],
            )
            .rotated(tilt(1.6)),
        );
        scene.push(Primitive::new(
            Shape::Cuboid {
                half_extents: [0.04, 0.05, 0.02],
            },
            [0.06, y, 1.35],
            [60, 170, 90],
        ));
    }
    scene
}

/// Hamilton product `a b` of quaternions `[x, y, z, w]` (rotation `b`, then `a`).
fn quat_mul(a: [f32; 4], b: [f32; 4]) -> [f32; 4] {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

#[test]
fn render_sphere_covers_centre_in_its_colour_over_background() {
    let camera = front_camera(160, 120);
    let empty = render(&[], &camera);
    let sphere = Primitive::new(Shape::Sphere { radius: 0.5 }, [0.0, 0.0, 1.0], RED);
    let image = render(&[sphere], &camera);
    assert_eq!(
        (image.width, image.height, image.rgb.len()),
        (160, 120, 160 * 120 * 3)
    );
    let centre = image.pixel(80, 60);
    assert!(
        leads(&centre, 0, 1, 60) && leads(&centre, 0, 2, 60),
        "centre {centre:?} is not red"
    );
    assert_ne!(centre, empty.pixel(80, 60));
    for (x, y) in [(0, 0), (159, 0), (0, 119), (159, 119), (5, 60), (154, 60)] {
        assert_eq!(
            image.pixel(x, y),
            empty.pixel(x, y),
            "background at ({x}, {y})"
        );
    }
    // Shaded, not flat: lit from above, the top of the ball is brighter than its bottom.
    let (top, bottom) = (image.pixel(80, 40), image.pixel(80, 80));
    assert!(
        brightness(top) > brightness(bottom) + 60,
        "top {top:?} vs bottom {bottom:?}"
    );
    assert!(leads(&top, 0, 1, 60) && leads(&bottom, 0, 1, 20));
}

#[test]
fn render_background_is_sky_above_ground_below() {
    let image = render(&[], &front_camera(64, 48));
    let (sky, ground) = (image.pixel(32, 2), image.pixel(32, 46));
    assert!(sky[2] > sky[0], "sky {sky:?} is not bluish");
    assert!(
        ground[0].abs_diff(ground[2]) < 30 && brightness(ground) > 300,
        "ground {ground:?} is not light grey"
    );
}

#[test]
fn render_nearer_cuboid_occludes_farther_whatever_the_order() {
    let camera = front_camera(120, 90);
    let near = Primitive::new(
        Shape::Cuboid {
            half_extents: [0.2, 0.2, 0.2],
        },
        [0.0, -1.0, 1.0],
        RED,
    );
    let far = Primitive::new(
        Shape::Cuboid {
            half_extents: [0.6, 0.2, 0.6],
        },
        [0.0, 1.0, 1.0],
        BLUE,
    );
    for scene in [[near, far], [far, near]] {
        let image = render(&scene, &camera);
        let centre = image.pixel(60, 45);
        assert!(
            leads(&centre, 0, 2, 60),
            "centre {centre:?}: the far box shows through"
        );
        // Beside the near box, the far one is visible.
        let side = image.pixel(60 + 17, 45);
        assert!(leads(&side, 2, 0, 60), "side {side:?} is not the far box");
    }
}

#[test]
fn render_is_deterministic_and_hides_what_is_under_the_ground() {
    let camera = Camera::bimanual_default();
    let scene = demo_scene([0.4, 0.0, 1.5]);
    assert_eq!(render(&scene, &camera), render(&scene, &camera));
    let buried = Primitive::new(
        Shape::Cuboid {
            half_extents: [5.0, 5.0, 0.5],
        },
        [0.0, 0.0, -0.6],
        RED,
    );
    assert_eq!(render(&[buried], &camera), render(&[], &camera));
}

#[test]
fn render_casts_shadows_of_a_ball_onto_the_table() {
    // Straight down on a table; the light comes from -y and above, so the ball's shadow falls
    // at +y of the point under it.
    let camera = Camera {
        eye: [0.0, 0.0, 4.0],
        target: [0.0, 0.0, 1.0],
        fov_y_deg: 30.0,
        width: 200,
        height: 200,
    };
    let table = Primitive::new(
        Shape::Cuboid {
            half_extents: [0.6, 0.6, 0.025],
        },
        [0.0, 0.0, 1.0],
        [200, 200, 200],
    );
    let ball = Primitive::new(Shape::Sphere { radius: 0.05 }, [0.0, -0.2, 1.3], RED);
    let image = render(&[table, ball], &camera);
    let bare = render(&[table], &camera);
    let light = shading::light_dir();
    // Where the ray from the ball's centre towards the light's opposite meets the table top.
    let t = (1.3 - 1.025) / light.z;
    let shadow = [-0.0 - light.x * t, -0.2 - light.y * t, 1.025];
    let view = camera::View::new(&camera);
    let (sx, sy) = view.project(view.camera_space(math::Vec3::from(shadow)));
    let (sx, sy) = (sx as u32, sy as u32);
    let (dark, lit) = (image.pixel(sx, sy), bare.pixel(sx, sy));
    assert!(
        brightness(dark) + 150 < brightness(lit),
        "shadow {dark:?} vs lit {lit:?}"
    );
    // Far from the shadow, the table looks the same with or without the ball.
    assert_eq!(image.pixel(40, 100), bare.pixel(40, 100));
}

#[test]
fn render_clips_geometry_through_and_behind_the_camera() {
    let camera = front_camera(80, 60);
    // A long capsule passing through the eye, a box wholly behind it, a degenerate sphere.
    let through = Primitive::new(
        Shape::Capsule {
            radius: 0.1,
            half_height: 3.0,
        },
        [0.0, -3.0, 0.9],
        RED,
    );
    let behind = Primitive::new(
        Shape::Cuboid {
            half_extents: [1.0, 0.1, 1.0],
        },
        [0.0, -4.0, 1.0],
        BLUE,
    );
    let point = Primitive::new(Shape::Sphere { radius: 0.0 }, [0.0, 0.0, 1.0], BLUE);
    let image = render(&[through, behind, point], &camera);
    let empty = render(&[], &camera);
    // The capsule's far half shows below the centre; the box behind the camera does not.
    assert!(image.rgb.chunks_exact(3).any(|p| leads(p, 0, 2, 60)));
    assert!(
        !image
            .rgb
            .chunks_exact(3)
            .any(|p| leads(p, 2, 0, 100) && leads(p, 2, 1, 100))
    );
    assert_eq!(image.pixel(40, 5), empty.pixel(40, 5));
}

#[test]
fn render_of_a_zero_sized_camera_is_empty() {
    let image = render(&demo_scene([0.0, 0.0, 1.5]), &front_camera(0, 10));
    assert_eq!((image.width, image.height, image.rgb.len()), (0, 10, 0));
}

#[test]
fn mesh_tessellations_have_the_shapes_size_and_unit_normals() {
    let cases = [
        (Shape::Sphere { radius: 0.3 }, [0.3, 0.3, 0.3]),
        (
            Shape::Cuboid {
                half_extents: [0.1, 0.2, 0.3],
            },
            [0.1, 0.2, 0.3],
        ),
        (
            Shape::Cylinder {
                radius: 0.1,
                half_height: 0.4,
            },
            [0.1, 0.4, 0.1],
        ),
        (
            Shape::Capsule {
                radius: 0.1,
                half_height: 0.4,
            },
            [0.1, 0.5, 0.1],
        ),
    ];
    for (shape, half) in cases {
        let mesh = Mesh::of(&shape);
        assert!(!mesh.triangles.is_empty());
        for axis in 0..3 {
            let get = |p: &math::Vec3| [p.x, p.y, p.z][axis];
            let hi = mesh.positions.iter().map(get).fold(f32::MIN, f32::max);
            let lo = mesh.positions.iter().map(get).fold(f32::MAX, f32::min);
            assert!(
                (hi - half[axis]).abs() < 1e-5 && (lo + half[axis]).abs() < 1e-5,
                "{shape:?} axis {axis}: {lo}..{hi}"
            );
        }
        assert!(mesh.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-5));
        assert!(
            mesh.triangles
                .iter()
                .flatten()
                .all(|&i| (i as usize) < mesh.positions.len())
        );
    }
    // Rotated a quarter turn about x, a capsule's axis (local y) points along world z.
    let half = std::f32::consts::FRAC_1_SQRT_2;
    let capsule = Primitive::new(
        Shape::Capsule {
            radius: 0.1,
            half_height: 0.4,
        },
        [1.0, 2.0, 3.0],
        RED,
    )
    .rotated([half, 0.0, 0.0, half]);
    let top = Mesh::placed(&capsule)
        .positions
        .iter()
        .map(|p| p.z)
        .fold(f32::MIN, f32::max);
    assert!((top - 3.5).abs() < 1e-5, "top {top}");
}

#[test]
fn write_png_decodes_back_to_the_same_pixels() {
    let image = render(&demo_scene([0.4, 0.0, 1.5]), &front_camera(96, 64));
    let dir = temp_dir("png");
    let path = dir.join("frame.png");
    write_png(&path, &image).unwrap();
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(
        (info.width, info.height, info.color_type),
        (96, 64, png::ColorType::Rgb)
    );
    assert_eq!(&buf[..info.buffer_size()], &image.rgb[..]);
    let bad = Image {
        width: 2,
        height: 2,
        rgb: vec![0; 5],
    };
    assert!(write_png(&dir.join("bad.png"), &bad).is_err());
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn write_gif_decodes_back_to_three_looping_frames_close_to_the_originals() {
    let camera = Camera {
        width: 120,
        height: 90,
        ..Camera::bimanual_default()
    };
    let frames: Vec<Image> = (0..3)
        .map(|k| {
            render(
                &demo_scene([0.6 - 0.3 * k as f32, 0.0, 1.6 - 0.1 * k as f32]),
                &camera,
            )
        })
        .collect();
    let dir = temp_dir("gif");
    let path = dir.join("episode.gif");
    write_gif(&path, &frames, 4).unwrap();
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options
        .read_info(std::fs::File::open(&path).unwrap())
        .unwrap();
    assert_eq!((decoder.width(), decoder.height()), (120, 90));
    assert_eq!(decoder.repeat(), gif::Repeat::Infinite);
    let mut decoded = 0;
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        assert_eq!((frame.width, frame.height, frame.delay), (120, 90, 4));
        let original = &frames[decoded];
        // Palette error: small on average, and the ball's orange survives.
        let mut error = 0u64;
        for (p, q) in frame
            .buffer
            .chunks_exact(4)
            .zip(original.rgb.chunks_exact(3))
        {
            error += (0..3).map(|c| u64::from(p[c].abs_diff(q[c]))).sum::<u64>();
        }
        let mean = error as f64 / (120.0 * 90.0 * 3.0);
        assert!(mean < 3.0, "frame {decoded}: mean error {mean}");
        assert!(
            frame
                .buffer
                .chunks_exact(4)
                .any(|p| p[0] > 200 && p[1] > 90 && p[1] < 170 && p[2] < 60)
        );
        decoded += 1;
    }
    assert_eq!(decoded, 3);
    assert!(write_gif(&dir.join("none.gif"), &[], 4).is_err());
    let odd = Image {
        width: 10,
        height: 10,
        rgb: vec![0; 300],
    };
    assert!(write_gif(&dir.join("odd.gif"), &[frames[0].clone(), odd], 4).is_err());
    std::fs::remove_dir_all(dir).unwrap();
}

/// Writes `/tmp/render_demo.png` (and a short throw as `/tmp/render_demo.gif`) to look at,
/// and prints the time per frame of an ~80-primitive scene.
#[test]
#[ignore = "writes demo images to /tmp and prints timings"]
fn render_demo_images() {
    let camera = Camera::bimanual_default();
    let image = render(&demo_scene([0.4, 0.0, 1.5]), &camera);
    write_png(std::path::Path::new("/tmp/render_demo.png"), &image).unwrap();
    let frames: Vec<Image> = (0..30)
        .map(|k| {
            let t = k as f32 / 29.0;
            let ball = [0.6 - 0.55 * t, 0.0, 1.3 + 0.6 * t - 0.55 * t * t];
            render(&demo_scene(ball), &camera)
        })
        .collect();
    write_gif(std::path::Path::new("/tmp/render_demo.gif"), &frames, 4).unwrap();

    // ~80 primitives: the demo scene plus a row of small link capsules and spheres.
    let mut busy = demo_scene([0.4, 0.0, 1.5]);
    for k in 0..66 {
        let x = -0.4 + 0.012 * k as f32;
        let shape = if k % 2 == 0 {
            Shape::Sphere { radius: 0.03 }
        } else {
            Shape::Capsule {
                radius: 0.02,
                half_height: 0.04,
            }
        };
        busy.push(Primitive::new(
            shape,
            [x, 0.3 * (k as f32).sin(), 1.1 + 0.002 * k as f32],
            [200, 60, 160],
        ));
    }
    let n = 150;
    let start = std::time::Instant::now();
    let frames: Vec<Image> = (0..n).map(|_| render(&busy, &camera)).collect();
    let render_ms = start.elapsed().as_secs_f64() * 1e3 / n as f64;
    let start = std::time::Instant::now();
    write_gif(
        &std::env::temp_dir().join("zoo-render-timing.gif"),
        &frames,
        4,
    )
    .unwrap();
    let gif_ms = start.elapsed().as_secs_f64() * 1e3;
    println!(
        "{} primitives, 480x360: {render_ms:.1} ms/frame; GIF of {n} frames: {gif_ms:.0} ms",
        busy.len()
    );
}

#[test]
fn tessellate_gives_the_meshes_render_draws_with_unit_normals() {
    let shapes = [
        Shape::Sphere { radius: 0.1 },
        Shape::Cuboid {
            half_extents: [0.1, 0.2, 0.3],
        },
        Shape::Cylinder {
            radius: 0.05,
            half_height: 0.2,
        },
        Shape::Capsule {
            radius: 0.03,
            half_height: 0.1,
        },
    ];
    for shape in shapes {
        let t = tessellate(&shape);
        let m = Mesh::of(&shape);
        assert_eq!(t.triangles, m.triangles, "{shape:?}");
        assert_eq!(t.positions.len(), m.positions.len(), "{shape:?}");
        for (a, b) in t.positions.iter().zip(&m.positions) {
            assert_eq!(*a, [b.x, b.y, b.z], "{shape:?}");
        }
        for n in &t.normals {
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((len - 1.0).abs() < 1e-5, "{shape:?}: normal {n:?}");
        }
        assert!(
            t.triangles
                .iter()
                .flatten()
                .all(|&i| (i as usize) < t.positions.len()),
            "{shape:?}"
        );
    }
    // A box: 6 faces of 4 vertices and 2 triangles, every corner on the box.
    let t = tessellate(&Shape::Cuboid {
        half_extents: [0.1, 0.2, 0.3],
    });
    assert_eq!((t.positions.len(), t.triangles.len()), (24, 12));
    for p in &t.positions {
        assert!(
            [(p[0], 0.1), (p[1], 0.2), (p[2], 0.3)]
                .iter()
                .all(|(v, h)| (v.abs() - h).abs() < 1e-6),
            "{p:?}"
        );
    }
}

#[test]
fn render_plain_covers_the_pixels_render_covers_on_a_flat_background() {
    let camera = front_camera(96, 72);
    let ball = Primitive::new(Shape::Sphere { radius: 0.4 }, [0.0, 0.0, 1.0], RED);
    let plain = render_plain(&[ball], &camera, [255, 0, 255]);
    assert_eq!(plain.pixel(0, 0), [255, 0, 255]);
    assert_eq!(plain.pixel(95, 71), [255, 0, 255]);
    let centre = plain.pixel(48, 36);
    assert!(centre[0] > centre[1] && centre[0] > centre[2], "{centre:?}");
    // The same coverage as the full renderer: where `render` differs from its own backdrop
    // (there are no shadows on a sky-only view), `render_plain` differs from magenta.
    // Looking up past the ball: sky only, no ground to catch a shadow.
    let sky = Camera {
        eye: [0.0, -3.0, 1.0],
        target: [0.0, 0.0, 2.2],
        ..camera
    };
    let full = render(&[ball], &sky);
    let empty = render(&[], &sky);
    let plain = render_plain(&[ball], &sky, [255, 0, 255]);
    let mut covered = 0;
    for y in 0..72 {
        for x in 0..96 {
            let in_full = full.pixel(x, y) != empty.pixel(x, y);
            let in_plain = plain.pixel(x, y) != [255, 0, 255];
            assert_eq!(in_full, in_plain, "pixel ({x}, {y})");
            covered += u32::from(in_plain);
        }
    }
    assert!(covered > 100, "{covered} pixels");
}
