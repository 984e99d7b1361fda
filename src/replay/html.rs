//! The self-contained replay page: `src/replay/page.html` with the episodes as JSON and the
//! three.js viewer (`assets/viewer/viewer.js`, bundled from `viewer/src` by `viewer/build.mjs`
//! and committed) inline. It needs no network and no file beside it.
//!
//! Data layout (read by `viewer/src/main.js`): `meshes[]` holds each distinct shape's
//! tessellation once (zoo's own, [`zoo_envs::render::tessellate`]) as base64 little-endian
//! `f32` positions and normals and `u16` indices; each episode's `parts[]` name a mesh, a
//! colour and a kind, and `poses` is base64 little-endian `i16`, 7 per part per frame: the
//! position divided by `poseScale` (the episode's largest coordinate maps to 32767, a step of
//! 0.1 mm for a scene within 3.3 m) and the quaternion `[x, y, z, w]` times 32767. That is 14
//! bytes per part and frame against about 70 for the same numbers as JSON text; delta coding
//! would not shrink it further without a compressor, which the page would then have to carry.

use super::episode::Episode;
use serde_json::{Value, json};
use std::collections::HashMap;
use zoo_envs::render::{Camera, tessellate};

/// The viewer bundle (three.js and `viewer/src/main.js`, minified).
const VIEWER: &str = include_str!("../../assets/viewer/viewer.js");
/// The page around it.
const TEMPLATE: &str = include_str!("page.html");

/// The page for `episodes`: `camera` is the initial view, `dt` the time per step (s), `label`
/// says what was replayed (shown in the title).
#[must_use]
pub fn page(episodes: &[Episode], camera: &Camera, dt: f32, label: &str) -> String {
    let data = data(episodes, camera, dt, label);
    // Inside <script>: `<` escaped so no "</script>" or "<!--" can end or bend the element.
    let json = serde_json::to_string(&data)
        .expect("a JSON value serialises")
        .replace('<', "\\u003c");
    let title = format!("zoo replay: {}", escape_html(label));
    fill(
        TEMPLATE,
        &[
            ("{{TITLE}}", &title),
            ("{{DATA}}", &json),
            ("{{VIEWER}}", VIEWER),
        ],
    )
}

/// `template` with each marker replaced once, in order (text put in is not searched again).
fn fill(template: &str, parts: &[(&str, &str)]) -> String {
    let mut out =
        String::with_capacity(template.len() + parts.iter().map(|p| p.1.len()).sum::<usize>());
    let mut rest = template;
    for (marker, text) in parts {
        let at = rest
            .find(marker)
            .expect("page.html holds every marker once, in order");
        out.push_str(&rest[..at]);
        out.push_str(text);
        rest = &rest[at + marker.len()..];
    }
    out.push_str(rest);
    out
}

fn escape_html(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The page's JSON document (see the module docs for the layout).
#[must_use]
pub fn data(episodes: &[Episode], camera: &Camera, dt: f32, label: &str) -> Value {
    let mut meshes: Vec<Value> = Vec::new();
    let mut mesh_of: HashMap<String, usize> = HashMap::new();
    let episodes: Vec<Value> = episodes
        .iter()
        .map(|e| {
            let parts: Vec<Value> = e
                .parts
                .iter()
                .map(|p| {
                    // f32's Debug form round-trips exactly: equal text, equal shape.
                    let key = format!("{:?}", p.shape);
                    let mesh = *mesh_of.entry(key).or_insert_with(|| {
                        meshes.push(mesh_json(&p.shape));
                        meshes.len() - 1
                    });
                    json!({"name": p.name, "kind": p.kind, "mesh": mesh, "color": p.color})
                })
                .collect();
            let (scale, poses) = quantised_poses(e);
            let contacts: Vec<Value> = e
                .contacts
                .iter()
                .enumerate()
                .filter(|(_, c)| c.any())
                .map(|(k, c)| {
                    json!([
                        k,
                        c.tips_on_object[0],
                        c.tips_on_object[1],
                        c.arm[0],
                        c.arm[1]
                    ])
                })
                .collect();
            let terms: Vec<Value> = e
                .terms
                .iter()
                .map(|t| json!({"name": t.name, "values": t.values}))
                .collect();
            json!({
                "seed": e.seed,
                "object": e.object,
                "success": e.success,
                "end": e.end.as_str(),
                "frames": e.frames(),
                "parts": parts,
                "poseScale": scale,
                "poses": base64(&poses),
                "contacts": contacts,
                "terms": terms,
            })
        })
        .collect();
    json!({
        "format": "zoo-replay-1",
        "label": label,
        "dt": dt,
        "camera": {"eye": camera.eye, "target": camera.target, "fov": camera.fov_y_deg},
        "meshes": meshes,
        "episodes": episodes,
    })
}

fn mesh_json(shape: &zoo_envs::render::Shape) -> Value {
    let m = tessellate(shape);
    let mut positions = Vec::with_capacity(12 * m.positions.len());
    m.positions
        .iter()
        .flatten()
        .for_each(|v| positions.extend(v.to_le_bytes()));
    let mut normals = Vec::with_capacity(12 * m.normals.len());
    m.normals
        .iter()
        .flatten()
        .for_each(|v| normals.extend(v.to_le_bytes()));
    let mut indices = Vec::with_capacity(6 * m.triangles.len());
    for &i in m.triangles.iter().flatten() {
        let i = u16::try_from(i).expect("a primitive's mesh has far fewer than 65536 vertices");
        indices.extend(i.to_le_bytes());
    }
    json!({"positions": base64(&positions), "normals": base64(&normals), "indices": base64(&indices)})
}

/// The episode's poses as little-endian `i16`s (7 per part per frame) and the position scale.
#[must_use]
pub fn quantised_poses(e: &Episode) -> (f32, Vec<u8>) {
    let max = e
        .poses
        .iter()
        .flatten()
        .flat_map(|p| p.position)
        .fold(0.0f32, |m, v| m.max(v.abs()));
    let scale = if max > 0.0 { max / 32767.0 } else { 1.0 };
    let q = |v: f32| (v.clamp(-32767.0, 32767.0).round() as i16).to_le_bytes();
    let mut out = Vec::with_capacity(14 * e.parts.len() * e.frames());
    for pose in e.poses.iter().flatten() {
        for v in pose.position {
            out.extend(q(v / scale));
        }
        let r = pose.rotation;
        let n = r
            .iter()
            .map(|v| v * v)
            .sum::<f32>()
            .sqrt()
            .max(f32::MIN_POSITIVE);
        for v in r {
            out.extend(q(v / n * 32767.0));
        }
    }
    (scale, out)
}

/// Standard base64 (RFC 4648, with padding), what the page's `atob` reads.
#[must_use]
pub fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = u32::from(b[0]) << 16 | u32::from(b[1]) << 8 | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ABC[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648_test_vectors() {
        // RFC 4648, section 10.
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded, "{plain:?}");
        }
    }

    #[test]
    fn quantised_poses_decode_within_half_a_step() {
        use crate::replay::episode::{Contact, End, Part, Pose};
        use zoo_envs::bimanual_catch::PartKind;
        use zoo_envs::render::Shape;
        let poses: Vec<Vec<Pose>> = (0..5)
            .map(|k| {
                let a = 0.3 * k as f32;
                vec![Pose {
                    position: [-0.3375 + 0.1 * k as f32, 0.1, 1.037 + 0.2 * k as f32],
                    rotation: [0.0, (a / 2.0).sin(), 0.0, (a / 2.0).cos()],
                }]
            })
            .collect();
        let e = Episode {
            seed: 1,
            object: "cube".into(),
            parts: vec![Part {
                name: "cube".into(),
                kind: PartKind::Object,
                shape: Shape::Sphere { radius: 0.1 },
                color: [255, 140, 0],
            }],
            poses: poses.clone(),
            contacts: vec![Contact::default(); 5],
            terms: Vec::new(),
            success: false,
            end: End::Cut,
        };
        let (scale, bytes) = quantised_poses(&e);
        assert_eq!(bytes.len(), 5 * 14);
        // The largest coordinate (z = 1.837) maps to 32767.
        assert!((scale * 32767.0 - 1.837).abs() < 1e-5, "{scale}");
        let q: Vec<i16> = bytes
            .chunks(2)
            .map(|b| i16::from_le_bytes([b[0], b[1]]))
            .collect();
        for (k, pose) in poses.iter().flatten().enumerate() {
            let got = &q[7 * k..7 * k + 7];
            for (i, (&g, &want)) in got[..3].iter().zip(&pose.position).enumerate() {
                let v = f32::from(g) * scale;
                assert!((v - want).abs() <= 0.5 * scale + 1e-7, "{k}/{i}");
            }
            for (i, (&g, &want)) in got[3..].iter().zip(&pose.rotation).enumerate() {
                let v = f32::from(g) / 32767.0;
                assert!((v - want).abs() <= 0.6 / 32767.0, "{k}/{i}");
            }
        }
    }

    #[test]
    fn fill_replaces_each_marker_once_and_leaves_inserted_text_alone() {
        let out = fill("a{{X}}b{{Y}}c", &[("{{X}}", "{{Y}}"), ("{{Y}}", "z")]);
        assert_eq!(out, "a{{Y}}bzc");
    }
}
