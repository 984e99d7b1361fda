//! `zoo replay`: its arguments, and the 3D page and glb checked by real tools — the page in
//! Debian's headless Chromium (driven by playwright-core, `viewer/test/page.mjs`), the glb by the
//! Khronos glTF-Validator (`viewer/test/validate_glb.mjs`).
//!
//! The browser and validator tests run `scripts/setup_browser.sh` first (Chromium from Debian,
//! the viewer's pinned npm packages by `npm ci`; it needs root or sudo for the Debian package).
//! When that fails they are skipped with a message, except under `CI=true`, where they fail.
//! Run in release: `cargo test --release --test replay -- --nocapture`.

use std::path::{Path, PathBuf};
use std::process::Command;
use zoo::replay::{ReplayArgs, record_episodes};
use zoo_core::Registry;
use zoo_core::burn::tensor::Device;
use zoo_envs::bimanual_catch::PartKind;
use zoo_envs::render::{Camera, Image, render_plain};

mod common;
use common::{s, zoo};

#[test]
fn an_unknown_out_extension_exits_2_and_names_the_supported_ones() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["f.xyz", "noextension"] {
        let out = dir.path().join(name);
        let (code, _, err) = zoo(&["replay", "--env", "bimanual-catch", "--out", s(&out)]);
        assert_eq!(code, 2, "{name}: {err}");
        for ext in [".gif", ".png", ".html", ".glb"] {
            assert!(err.contains(ext), "{name}: names {ext}: {err}");
        }
        assert!(!out.exists(), "{name} was written");
    }
    let (_, _, err) = zoo(&["replay", "--out", s(&dir.path().join("f.xyz"))]);
    assert!(err.contains("unknown extension `.xyz`"), "{err}");
}

#[test]
fn replay_arguments_that_cannot_work_exit_2_naming_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let (html, png) = (dir.path().join("e.html"), dir.path().join("e.png"));
    let cases: [(Vec<&str>, &str); 5] = [
        (vec!["--out", s(&html), "--episodes", "0"], "--episodes"),
        (vec!["--out", s(&html), "--noise-scale=-1"], "--noise-scale"),
        (vec!["--out", s(&html), "--frame", "3"], "--out"),
        (vec!["--out", s(&png)], "--out"),
        (
            vec!["--out", s(&png), "--frame", "3", "--episodes", "2"],
            "--episodes",
        ),
    ];
    for (extra, named) in cases {
        let mut args = vec!["replay"];
        args.extend(&extra);
        let (code, _, err) = zoo(&args);
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(err.contains(named), "{extra:?} names {named}: {err}");
    }
}

/// Runs `scripts/setup_browser.sh` once per test binary (the tests run in parallel; two `npm ci`
/// at once would trip over each other); `false` (after a message) where the tools cannot be had
/// outside CI.
fn browser_tools() -> bool {
    static READY: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *READY.get_or_init(|| {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        Command::new(root.join("scripts/setup_browser.sh"))
            .status()
            .is_ok_and(|s| s.success())
    });
    if !ok {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "scripts/setup_browser.sh failed under CI=true"
        );
        eprintln!(
            "skipped: scripts/setup_browser.sh could not install Chromium and the viewer's npm packages"
        );
    }
    ok
}

/// `node viewer/SCRIPT ARGS...`'s stdout; panics with its output if it fails.
fn node_stdout(script: &str, args: &[&str]) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = Command::new("node")
        .arg(root.join("viewer").join(script))
        .args(args)
        .current_dir(root)
        .output()
        .expect("node runs");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "node {script}: {stdout}\n{stderr}");
    stdout.into_owned()
}

/// `node viewer/SCRIPT ARGS...`'s last line of stdout as JSON.
fn node(script: &str, args: &[&str]) -> serde_json::Value {
    let stdout = node_stdout(script, args);
    let last = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(last).unwrap_or_else(|e| panic!("node {script}: {e}: {stdout}"))
}

/// Pixels that differ from the flat magenta background, as a mask.
fn silhouette(img: &Image) -> Vec<bool> {
    img.rgb
        .chunks(3)
        .map(|p| {
            let d = (255 - i32::from(p[0])).abs() + i32::from(p[1]) + (255 - i32::from(p[2])).abs();
            d > 90
        })
        .collect()
}

fn read_png(path: &Path) -> Image {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let rgb = buf[..info.buffer_size()]
        .chunks(channels)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    Image {
        width: info.width,
        height: info.height,
        rgb,
    }
}

fn args(out: PathBuf, seed: u64, episodes: usize) -> ReplayArgs {
    ReplayArgs {
        env: "bimanual-catch".into(),
        run: None,
        out,
        frame: None,
        seed,
        episodes,
        noise_scale: None,
    }
}

/// The page of a 3-episode random-policy replay, opened in headless Chromium: frame 30 from zoo's
/// camera shows the robots and the object where zoo's own rasteriser draws them (silhouette
/// IoU ≥ 0.9 against a flat background, table hidden in both); play advances the timeline; each
/// of the 3 episodes can be selected and shows its own data; no console error.
#[test]
fn the_page_in_headless_chromium_matches_zoo_frames_plays_and_switches_episodes() {
    if !browser_tools() {
        return;
    }
    // The committed bundle is what viewer/src and the pinned three.js build (exit 1 otherwise).
    eprintln!("{}", node_stdout("build.mjs", &["--check"]).trim());
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("episodes.html");
    let (code, _, err) = zoo(&[
        "replay",
        "--env",
        "bimanual-catch",
        "--episodes",
        "3",
        "--seed",
        "7",
        "--out",
        s(&page),
    ]);
    assert_eq!(code, 0, "{err}");
    let frame = 30;
    let camera = Camera::bimanual_default();
    let v = |a: [f32; 3]| format!("{},{},{}", a[0], a[1], a[2]);
    let report = node(
        "test/page.mjs",
        &[
            s(&page),
            s(dir.path()),
            &frame.to_string(),
            &v(camera.eye),
            &v(camera.target),
            &camera.fov_y_deg.to_string(),
        ],
    );
    eprintln!("{report}");
    assert_eq!(
        report["errors"],
        serde_json::json!([]),
        "console errors: {report}"
    );
    assert_eq!(report["shownFrame"], frame, "{report}");

    // zoo's own frame of the same episode (the CLI path, recorded again: replays are deterministic).
    let registry = Registry::collect().unwrap();
    let (episodes, _) =
        record_episodes(&registry, &Device::default(), &args(page.clone(), 7, 1)).unwrap();
    let robot_and_object = episodes[0].primitives_where(frame, |k| k != PartKind::Table);
    let ours = render_plain(&robot_and_object, &camera, [255, 0, 255]);
    let theirs = read_png(&dir.path().join("silhouette.png"));
    assert_eq!((theirs.width, theirs.height), (camera.width, camera.height));
    let (a, b) = (silhouette(&ours), silhouette(&theirs));
    let inter = a.iter().zip(&b).filter(|(x, y)| **x && **y).count();
    let union = a.iter().zip(&b).filter(|(x, y)| **x || **y).count();
    let iou = inter as f64 / union as f64;
    eprintln!(
        "silhouette IoU {iou:.4} ({inter} / {union} pixels; zoo {}, page {})",
        a.iter().filter(|x| **x).count(),
        b.iter().filter(|x| **x).count()
    );
    assert!(union > 5000, "the robots cover {union} pixels only");
    assert!(iou >= 0.9, "silhouette IoU {iou:.4}");

    // Play advances the timeline.
    let played = &report["played"];
    assert!(played["frame"].as_u64().unwrap() > 0, "{report}");
    assert_eq!(played["frame"], played["timeline"], "{report}");
    // Three episodes, each selectable, each with its own summary.
    assert_eq!(report["options"].as_array().unwrap().len(), 3, "{report}");
    let switched = report["switched"].as_array().unwrap();
    let shown: Vec<u64> = switched
        .iter()
        .map(|s| s["episode"].as_u64().unwrap())
        .collect();
    assert_eq!(shown, [2, 1, 0], "{report}");
    for s in switched {
        assert_eq!(
            s["frame"], 0,
            "a newly chosen episode starts at frame 0: {report}"
        );
        let seed = 7 + s["episode"].as_u64().unwrap();
        assert!(
            s["summary"]
                .as_str()
                .unwrap()
                .contains(&format!("seed {seed}")),
            "{report}"
        );
    }
}

/// A 2-episode glb passes the Khronos glTF-Validator with 0 errors, with one animation per
/// episode.
#[test]
fn the_glb_passes_the_khronos_gltf_validator() {
    if !browser_tools() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let glb = dir.path().join("episodes.glb");
    let (code, _, err) = zoo(&[
        "replay",
        "--env",
        "bimanual-catch",
        "--episodes",
        "2",
        "--out",
        s(&glb),
    ]);
    assert_eq!(code, 0, "{err}");
    let report = node("test/validate_glb.mjs", &[s(&glb)]);
    eprintln!("{report}");
    assert_eq!(report["numErrors"], 0, "{report}");
    assert_eq!(report["animations"], 2, "{report}");
}
