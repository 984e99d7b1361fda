//! `zoo replay`: bimanual-catch episodes — random actions, or a trained policy from a run
//! directory — written as an animated GIF or one PNG frame (zoo's rasteriser, fixed camera), a
//! self-contained 3D web page (three.js), or glTF 2.0 binary with node animation.
//!
//! Every format is written from the same [`episode::Episode`] recordings.

pub mod episode;
pub mod gltf;
pub mod html;

use episode::{Actor, Episode};
use std::path::{Path, PathBuf};
use zoo_core::burn::tensor::Device;
use zoo_core::config::from_table;
use zoo_core::run::TrainSettings;
use zoo_core::{ConfigError, Registry, ZooError};
use zoo_envs::bimanual_catch::{BimanualCatch, CatchConfig, NAME, NAME_SA, STEP_DT};
use zoo_envs::render::{Camera, Image, render, write_gif, write_png};

/// What to replay and where to write it (the arguments of `zoo replay`).
#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    /// `bimanual-catch` or `bimanual-catch-sa` (without --run, whose config names the env).
    #[arg(long, default_value = "bimanual-catch")]
    pub env: String,
    /// Run directory whose latest checkpoint acts (deterministic actions); random actions without.
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// Output file: `.gif`, `.png` (with --frame), `.html` or `.glb` (the extension picks the format).
    #[arg(long)]
    pub out: PathBuf,
    /// Write only frame K (0 = the reset state) as a PNG.
    #[arg(long)]
    pub frame: Option<usize>,
    /// Seed of the first episode (episode i uses seed + i).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Episodes to record (one after another in a GIF; selectable in the page and the glb).
    #[arg(long, default_value_t = 1)]
    pub episodes: usize,
    /// Throw noise scale (`env.noise_scale`) instead of the env's or the run's own.
    #[arg(long)]
    pub noise_scale: Option<f64>,
}

/// The output formats, chosen by the `--out` file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// `.gif`: the episodes animated, from the fixed camera.
    Gif,
    /// `.png`: one frame (`--frame K`).
    Png,
    /// `.html`: the self-contained three.js viewer with the episodes.
    Html,
    /// `.glb`: glTF 2.0 binary, one scene and animation per episode.
    Glb,
}

impl Format {
    /// The extensions `zoo replay` writes, in [`Format`] order.
    pub const EXTENSIONS: [&'static str; 4] = ["gif", "png", "html", "glb"];

    /// The format `path`'s extension names (case-insensitive), or an error naming the
    /// supported ones.
    pub fn of(path: &Path) -> Result<Self, ZooError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("gif") => Ok(Self::Gif),
            Some("png") => Ok(Self::Png),
            Some("html") => Ok(Self::Html),
            Some("glb") => Ok(Self::Glb),
            other => Err(invalid(
                "--out",
                format!(
                    "{}: {}; zoo replay writes .gif, .png (with --frame K), .html or .glb",
                    path.display(),
                    match other {
                        Some(e) => format!("unknown extension `.{e}`"),
                        None => "no extension".into(),
                    }
                ),
            )),
        }
    }
}

fn invalid(key: &str, reason: String) -> ZooError {
    ZooError::Config(ConfigError::Invalid {
        key: key.into(),
        reason,
    })
}

/// Checks the combination of `--out`, `--frame` and `--episodes` before anything runs.
pub fn check_args(args: &ReplayArgs) -> Result<Format, ZooError> {
    let format = Format::of(&args.out)?;
    if args.frame.is_some() != (format == Format::Png) {
        return Err(invalid(
            "--out",
            "use a .png file with --frame K, and a .gif, .html or .glb file for whole episodes"
                .into(),
        ));
    }
    if args.episodes == 0 {
        return Err(invalid("--episodes", "must be at least 1".into()));
    }
    if format == Format::Png && args.episodes != 1 {
        return Err(invalid(
            "--episodes",
            "a .png holds one frame of one episode: use --seed to pick the episode".into(),
        ));
    }
    if let Some(ns) = args.noise_scale
        && !(ns.is_finite() && ns >= 0.0)
    {
        return Err(invalid(
            "--noise-scale",
            format!("must be a finite number >= 0, got {ns}"),
        ));
    }
    Ok(format)
}

/// The env a replay plays, who acts in it, and a line saying what that is.
struct Setup {
    env: BimanualCatch,
    policy: Option<Box<dyn zoo_core::Algorithm>>,
    label: String,
}

/// The env `args` replays and who acts in it, built from the run's config or the env's defaults.
fn build(registry: &Registry, device: &Device, args: &ReplayArgs) -> Result<Setup, ZooError> {
    let (env_name, mut env_table, policy, source) = match &args.run {
        Some(dir) => {
            let config = crate::run::read_run_config(dir)?;
            let settings: TrainSettings = config.typed("train")?;
            let algo = crate::run::load_policy(registry, device, dir, &config)?;
            let source = format!("the policy of run {}", dir.display());
            (
                settings.env,
                config.section("env")?.clone(),
                Some(algo),
                source,
            )
        }
        None => {
            let plugin = registry.env(&args.env)?;
            let table = (plugin.default_config)(registry);
            (args.env.clone(), table, None, "a random policy".to_string())
        }
    };
    if env_name != NAME && env_name != NAME_SA {
        return Err(ZooError::Incompatible(format!(
            "zoo replay renders `{NAME}` and `{NAME_SA}`; got `{env_name}`"
        )));
    }
    if let Some(ns) = args.noise_scale {
        env_table.insert("noise_scale".into(), zoo_core::toml::Value::Float(ns));
    }
    let cfg: CatchConfig = from_table(&env_table, "env")?;
    let env = BimanualCatch::new(&cfg, env_name == NAME, registry)?;
    let label = format!("{env_name}, {source}, noise scale {}", cfg.noise_scale);
    Ok(Setup { env, policy, label })
}

/// Records the episodes `args` asks for (checked by [`check_args`]), printing one line per
/// episode to stderr; also returns a label saying what was replayed.
pub fn record_episodes(
    registry: &Registry,
    device: &Device,
    args: &ReplayArgs,
) -> Result<(Vec<Episode>, String), ZooError> {
    let Setup {
        mut env,
        mut policy,
        label,
    } = build(registry, device, args)?;
    let mut actor = match policy.as_deref_mut() {
        Some(p) => Actor::Policy(p),
        None => Actor::Random,
    };
    let max_frames = args.frame.map(|k| k + 1);
    let episodes = (0..args.episodes as u64)
        .map(|i| {
            let e = episode::record(&mut env, &mut actor, args.seed + i, max_frames);
            eprintln!(
                "episode {} (seed {}, {}): {} steps, {}{}",
                i + 1,
                e.seed,
                e.object,
                e.frames() - 1,
                e.end.as_str(),
                if e.success { ", success" } else { "" }
            );
            e
        })
        .collect();
    Ok((episodes, label))
}

/// Records the episodes and writes them in the format of `args.out`.
pub fn replay(registry: &Registry, device: &Device, args: &ReplayArgs) -> Result<(), ZooError> {
    let format = check_args(args)?;
    let (episodes, label) = record_episodes(registry, device, args)?;
    if let Some(parent) = args.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| ZooError::io(parent, e))?;
    }
    let io = |e: std::io::Error| ZooError::io(&args.out, e);
    let camera = Camera::bimanual_default();
    match format {
        Format::Png => {
            let k = args.frame.unwrap_or(0);
            let e = &episodes[0];
            if k >= e.frames() {
                return Err(ZooError::Incompatible(format!(
                    "--frame {k}: the episode has {} frames",
                    e.frames()
                )));
            }
            write_png(&args.out, &render(&e.primitives(k), &camera)).map_err(io)?;
        }
        Format::Gif => {
            let frames: Vec<Image> = episodes
                .iter()
                .flat_map(|e| (0..e.frames()).map(|k| render(&e.primitives(k), &camera)))
                .collect();
            write_gif(&args.out, &frames, 4).map_err(io)?;
        }
        Format::Html => {
            let page = html::page(&episodes, &camera, STEP_DT, &label);
            std::fs::write(&args.out, page).map_err(io)?;
        }
        Format::Glb => {
            let glb = gltf::glb(&episodes, STEP_DT, &label);
            std::fs::write(&args.out, glb).map_err(io)?;
        }
    }
    let frames: usize = episodes.iter().map(Episode::frames).sum();
    println!(
        "wrote {} ({} episode(s), {} frame(s))",
        args.out.display(),
        episodes.len(),
        if format == Format::Png { 1 } else { frames }
    );
    Ok(())
}
