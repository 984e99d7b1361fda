//! Episodes as glTF 2.0 binary (`.glb`): the document built with `gltf-json`'s types, the
//! geometry and keyframes in the binary chunk.
//!
//! Each episode is one scene and one animation. A scene's root node turns zoo's z-up world into
//! glTF's y-up (−90° about x); under it, one node per drawn part (named after its URDF link,
//! `table`, or the object) carries zoo's own tessellation of its shape and, where it moves, a
//! translation and a rotation channel with one linear keyframe per frame (1/60 s apart).
//! Materials are the parts' colours (base colour in linear light, as glTF wants), double-sided.

use super::episode::{Episode, Pose};
use gltf_json as json;
use json::validation::Checked::Valid;
use json::validation::USize64;
use std::collections::HashMap;
use zoo_envs::render::tessellate;

/// The glb file of `episodes` (`dt`: seconds per step; `label` goes into the asset's
/// `generator` line).
#[must_use]
pub fn glb(episodes: &[Episode], dt: f32, label: &str) -> Vec<u8> {
    let mut doc = Doc::default();
    for (i, e) in episodes.iter().enumerate() {
        doc.episode(i, e, dt);
    }
    doc.root.asset = json::Asset {
        generator: Some(format!("zoo replay ({label})")),
        ..Default::default()
    };
    doc.root.scene = Some(json::Index::new(0));
    let bin = std::mem::take(&mut doc.bin);
    doc.root.buffers = vec![json::Buffer {
        byte_length: USize64::from(bin.len()),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    }];
    let text = serde_json::to_vec(&doc.root).expect("a glTF document serialises");
    container(text, bin)
}

/// The GLB container (glTF 2.0 spec, "Binary glTF Layout"): a 12-byte header, the JSON chunk
/// padded with spaces and the BIN chunk padded with zeros, each to 4 bytes.
fn container(mut text: Vec<u8>, mut bin: Vec<u8>) -> Vec<u8> {
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + text.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((text.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(text);
    out.extend((bin.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(bin);
    out
}

/// The document being built and its binary chunk.
#[derive(Default)]
struct Doc {
    root: json::Root,
    bin: Vec<u8>,
    /// Mesh index per (shape, colour).
    meshes: HashMap<String, json::Index<json::Mesh>>,
    /// Material index per colour.
    materials: HashMap<[u8; 3], json::Index<json::Material>>,
}

impl Doc {
    /// Appends `bytes` to the binary chunk (4-byte aligned) as a new buffer view.
    fn view(
        &mut self,
        bytes: &[u8],
        target: Option<json::buffer::Target>,
    ) -> json::Index<json::buffer::View> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        self.root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: None,
            target: target.map(Valid),
            extensions: None,
            extras: Default::default(),
        })
    }

    /// An accessor over a new view of `values` (`n` components per element), with the
    /// per-component bounds when `bounds` (required for positions and animation inputs).
    fn floats(
        &mut self,
        values: &[f32],
        type_: json::accessor::Type,
        target: Option<json::buffer::Target>,
        bounds: bool,
    ) -> json::Index<json::Accessor> {
        let n = type_.multiplicity();
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        let (min, max) = if bounds {
            let mut lo = vec![f32::INFINITY; n];
            let mut hi = vec![f32::NEG_INFINITY; n];
            for el in values.chunks(n) {
                for k in 0..n {
                    lo[k] = lo[k].min(el[k]);
                    hi[k] = hi[k].max(el[k]);
                }
            }
            (Some(serde_json::json!(lo)), Some(serde_json::json!(hi)))
        } else {
            (None, None)
        };
        self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(values.len() / n),
            component_type: Valid(json::accessor::GenericComponentType(
                json::accessor::ComponentType::F32,
            )),
            extensions: None,
            extras: Default::default(),
            type_: Valid(type_),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    fn material(&mut self, color: [u8; 3]) -> json::Index<json::Material> {
        if let Some(&m) = self.materials.get(&color) {
            return m;
        }
        let linear = color.map(|c| srgb_to_linear(f32::from(c) / 255.0));
        let m = self.root.push(json::Material {
            alpha_cutoff: None,
            alpha_mode: Valid(json::material::AlphaMode::Opaque),
            double_sided: true,
            name: Some(format!("rgb {} {} {}", color[0], color[1], color[2])),
            pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                base_color_factor: json::material::PbrBaseColorFactor([
                    linear[0], linear[1], linear[2], 1.0,
                ]),
                base_color_texture: None,
                metallic_factor: json::material::StrengthFactor(0.0),
                roughness_factor: json::material::StrengthFactor(0.8),
                metallic_roughness_texture: None,
                extensions: None,
                extras: Default::default(),
            },
            normal_texture: None,
            occlusion_texture: None,
            emissive_texture: None,
            emissive_factor: json::material::EmissiveFactor([0.0; 3]),
            extensions: None,
            extras: Default::default(),
        });
        self.materials.insert(color, m);
        m
    }

    fn mesh(&mut self, shape: &zoo_envs::render::Shape, color: [u8; 3]) -> json::Index<json::Mesh> {
        let key = format!("{shape:?} {color:?}");
        if let Some(&m) = self.meshes.get(&key) {
            return m;
        }
        let t = tessellate(shape);
        let flat = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<f32>>();
        let array = Some(json::buffer::Target::ArrayBuffer);
        let positions = self.floats(&flat(&t.positions), json::accessor::Type::Vec3, array, true);
        let normals = self.floats(&flat(&t.normals), json::accessor::Type::Vec3, array, false);
        let index_bytes: Vec<u8> = t
            .triangles
            .iter()
            .flatten()
            .flat_map(|&i| (i as u16).to_le_bytes())
            .collect();
        let view = self.view(&index_bytes, Some(json::buffer::Target::ElementArrayBuffer));
        let indices = self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(3 * t.triangles.len()),
            component_type: Valid(json::accessor::GenericComponentType(
                json::accessor::ComponentType::U16,
            )),
            extensions: None,
            extras: Default::default(),
            type_: Valid(json::accessor::Type::Scalar),
            min: None,
            max: None,
            name: None,
            normalized: false,
            sparse: None,
        });
        let material = self.material(color);
        let attributes = [
            (Valid(json::mesh::Semantic::Positions), positions),
            (Valid(json::mesh::Semantic::Normals), normals),
        ]
        .into_iter()
        .collect();
        let m = self.root.push(json::Mesh {
            extensions: None,
            extras: Default::default(),
            name: None,
            primitives: vec![json::mesh::Primitive {
                attributes,
                extensions: None,
                extras: Default::default(),
                indices: Some(indices),
                material: Some(material),
                mode: Valid(json::mesh::Mode::Triangles),
                targets: None,
            }],
            weights: None,
        });
        self.meshes.insert(key, m);
        m
    }

    /// Episode `i`'s scene, nodes and animation.
    fn episode(&mut self, i: usize, e: &Episode, dt: f32) {
        let mut children = Vec::new();
        let mut channels = Vec::new();
        let mut samplers = Vec::new();
        let times: Vec<f32> = (0..e.frames()).map(|k| k as f32 * dt).collect();
        let input = self.floats(&times, json::accessor::Type::Scalar, None, true);
        for (p, part) in e.parts.iter().enumerate() {
            let mesh = self.mesh(&part.shape, part.color);
            let track: Vec<Pose> = e.poses.iter().map(|f| f[p]).collect();
            let first = track[0];
            let node = self.root.push(json::Node {
                mesh: Some(mesh),
                name: Some(part.name.clone()),
                translation: Some(first.position),
                rotation: Some(json::scene::UnitQuaternion(unit(first.rotation))),
                ..Default::default()
            });
            children.push(node);
            if track.iter().all(|q| *q == first) {
                continue;
            }
            let translations: Vec<f32> = track.iter().flat_map(|q| q.position).collect();
            let mut rotations: Vec<f32> = Vec::with_capacity(4 * track.len());
            let mut prev = unit(first.rotation);
            for q in &track {
                // The same rotation as q or −q: keep the one nearer the last keyframe, so
                // linear interpolation (slerp) takes the short way.
                let mut r = unit(q.rotation);
                if (0..4).map(|k| r[k] * prev[k]).sum::<f32>() < 0.0 {
                    r = r.map(|v| -v);
                }
                rotations.extend(r);
                prev = r;
            }
            for (values, type_, path) in [
                (
                    translations,
                    json::accessor::Type::Vec3,
                    json::animation::Property::Translation,
                ),
                (
                    rotations,
                    json::accessor::Type::Vec4,
                    json::animation::Property::Rotation,
                ),
            ] {
                let output = self.floats(&values, type_, None, false);
                samplers.push(json::animation::Sampler {
                    extensions: None,
                    extras: Default::default(),
                    input,
                    interpolation: Valid(json::animation::Interpolation::Linear),
                    output,
                });
                channels.push(json::animation::Channel {
                    sampler: json::Index::new(samplers.len() as u32 - 1),
                    target: json::animation::Target {
                        extensions: None,
                        extras: Default::default(),
                        node,
                        path: Valid(path),
                    },
                    extensions: None,
                    extras: Default::default(),
                });
            }
        }
        let h = std::f32::consts::FRAC_1_SQRT_2;
        let name = format!(
            "episode {} (seed {}, {}, {})",
            i + 1,
            e.seed,
            e.object,
            if e.success { "success" } else { e.end.as_str() }
        );
        let root = self.root.push(json::Node {
            name: Some(format!("{name}: zoo world, z up")),
            rotation: Some(json::scene::UnitQuaternion([-h, 0.0, 0.0, h])),
            children: Some(children),
            ..Default::default()
        });
        self.root.push(json::Scene {
            extensions: None,
            extras: Default::default(),
            name: Some(name.clone()),
            nodes: vec![root],
        });
        if !channels.is_empty() {
            self.root.push(json::Animation {
                extensions: None,
                extras: Default::default(),
                channels,
                name: Some(name),
                samplers,
            });
        }
    }
}

/// `q` scaled to unit length (glTF requires unit rotations; f32 poses are off by an ulp or so).
fn unit(q: [f32; 4]) -> [f32; 4] {
    let n = q.iter().map(|v| v * v).sum::<f32>().sqrt();
    if n > 0.0 {
        q.map(|v| v / n)
    } else {
        [0.0, 0.0, 0.0, 1.0]
    }
}

/// The sRGB transfer function inverted (IEC 61966-2-1).
fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::replay::episode::{Contact, End, Part};
    use zoo_envs::bimanual_catch::PartKind;
    use zoo_envs::render::Shape;

    fn pose(position: [f32; 3], rotation: [f32; 4]) -> Pose {
        Pose { position, rotation }
    }

    /// Two parts over three frames: a fixed box, and a ball that moves and whose rotation
    /// comes as q, -q, q (the same rotation each time).
    fn episode() -> Episode {
        let h = std::f32::consts::FRAC_1_SQRT_2;
        let part = |name: &str, kind, shape| Part {
            name: name.into(),
            kind,
            shape,
            color: [255, 140, 0],
        };
        Episode {
            seed: 3,
            object: "ball".into(),
            parts: vec![
                part(
                    "table",
                    PartKind::Table,
                    Shape::Cuboid {
                        half_extents: [0.4, 0.4, 0.02],
                    },
                ),
                part("ball", PartKind::Object, Shape::Sphere { radius: 0.05 }),
            ],
            poses: vec![
                vec![
                    pose([0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]),
                    pose([0.5, 0.0, 1.5], [0.0, 0.0, h, h]),
                ],
                vec![
                    pose([0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]),
                    pose([0.4, 0.1, 1.4], [0.0, 0.0, -h, -h]),
                ],
                vec![
                    pose([0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]),
                    pose([0.3, 0.2, 1.2], [0.0, 0.0, h, h]),
                ],
            ],
            contacts: vec![Contact::default(); 3],
            terms: Vec::new(),
            success: false,
            end: End::Terminated,
        }
    }

    /// The f32s accessor `a` of `root` reads from `bin`.
    fn read(root: &json::Root, bin: &[u8], a: json::Index<json::Accessor>) -> Vec<f32> {
        let acc = &root.accessors[a.value()];
        let view = &root.buffer_views[acc.buffer_view.unwrap().value()];
        let start = view.byte_offset.unwrap().0 as usize;
        bin[start..start + view.byte_length.0 as usize]
            .chunks(4)
            .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
            .collect()
    }

    #[test]
    fn the_glb_reads_back_as_the_episode_keyframes_under_a_z_up_root() {
        let dt = 1.0 / 60.0;
        let glb = glb(&[episode()], dt, "test");
        let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
        let root: json::Root = serde_json::from_slice(&glb[20..20 + json_len]).unwrap();
        let bin = &glb[20 + json_len + 8..];
        assert_eq!(root.scenes.len(), 1);
        let top = &root.nodes[root.scenes[0].nodes[0].value()];
        let h = std::f32::consts::FRAC_1_SQRT_2;
        assert_eq!(top.rotation.unwrap().0, [-h, 0.0, 0.0, h], "z up -> y up");
        let names: Vec<&str> = top
            .children
            .as_ref()
            .unwrap()
            .iter()
            .map(|c| root.nodes[c.value()].name.as_deref().unwrap())
            .collect();
        assert_eq!(names, ["table", "ball"]);
        // Only the ball moves: one translation and one rotation channel, both on it.
        let anim = &root.animations[0];
        assert_eq!(anim.channels.len(), 2);
        let ball = top.children.as_ref().unwrap()[1];
        assert!(anim.channels.iter().all(|c| c.target.node == ball));
        let times = read(&root, bin, anim.samplers[0].input);
        assert_eq!(times, [0.0, dt, 2.0 * dt]);
        let translation = read(&root, bin, anim.samplers[0].output);
        assert_eq!(translation, [0.5, 0.0, 1.5, 0.4, 0.1, 1.4, 0.3, 0.2, 1.2]);
        // -q is written as q: consecutive keyframes stay in one hemisphere.
        let rotation = read(&root, bin, anim.samplers[1].output);
        for k in 0..3 {
            let r = &rotation[4 * k..4 * k + 4];
            assert!(
                (r[2] - h).abs() < 1e-6 && (r[3] - h).abs() < 1e-6,
                "keyframe {k}: {r:?}"
            );
        }
    }

    #[test]
    fn the_container_has_the_glb_header_and_aligned_chunks() {
        let glb = container(b"{}".to_vec(), vec![1, 2, 3, 4, 5]);
        assert_eq!(&glb[..4], b"glTF");
        assert_eq!(u32::from_le_bytes(glb[4..8].try_into().unwrap()), 2);
        assert_eq!(
            u32::from_le_bytes(glb[8..12].try_into().unwrap()) as usize,
            glb.len()
        );
        assert_eq!(u32::from_le_bytes(glb[12..16].try_into().unwrap()), 4);
        assert_eq!(&glb[16..24], b"JSON{}  ");
        assert_eq!(u32::from_le_bytes(glb[24..28].try_into().unwrap()), 8);
        assert_eq!(&glb[28..32], b"BIN\0");
        assert_eq!(&glb[32..], &[1, 2, 3, 4, 5, 0, 0, 0]);
    }
}
