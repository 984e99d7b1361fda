//! `zoo compare` and `zoo eval --noise-scales` end to end through the binary (release:
//! `cargo test --release --workspace`). The smoke spec trains two tiny arms; the test checks every
//! report file and recomputes the report's tables from the evaluation CSVs with its own code.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

mod common;
use common::zoo;

/// numpy-style linear percentile, written independently of zoo's.
fn pct(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let h = (s.len() - 1) as f64 * q;
    let (i, f) = (h.floor() as usize, h - h.floor());
    if i + 1 < s.len() {
        s[i] * (1.0 - f) + s[i + 1] * f
    } else {
        s[i]
    }
}

/// `zoo eval --run RUN --episodes 12 --noise-scales NS --num-envs 6 EXTRA...`, asserting exit 0.
fn eval12(run: &Path, ns: &str, extra: &[&str]) {
    let mut args = vec![
        "eval",
        "--run",
        run.to_str().unwrap(),
        "--episodes",
        "12",
        "--noise-scales",
        ns,
        "--num-envs",
        "6",
    ];
    args.extend_from_slice(extra);
    let (code, stdout, stderr) = zoo(&args);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
}

/// `(catch_reward, success)` of every episode in an `eval/ns{X}.csv`.
fn read_eval_csv(path: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("episode,catch_reward,success,object_id,length")
    );
    lines
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            assert_eq!(f.len(), 5, "{l}");
            assert!(f[4] >= 1.0 && f[4] <= 60.0, "episode length {l}");
            (f[1], f[2])
        })
        .collect()
}

/// The rows of the report's "Results at ns = X" table: arm -> cells.
fn results_table(md: &str, ns: &str) -> BTreeMap<String, Vec<String>> {
    let head = format!("## Results at ns = {ns}");
    let start = md
        .find(&head)
        .unwrap_or_else(|| panic!("no `{head}` in report"));
    md[start..]
        .lines()
        .skip(4)
        .take_while(|l| l.starts_with('|'))
        .map(|l| {
            let cells: Vec<String> = l
                .trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect();
            (cells[0].clone(), cells[1..].to_vec())
        })
        .collect()
}

#[test]
fn smoke_comparison_writes_every_file_and_its_tables_match_the_csvs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp");
    let out_s = out.to_str().unwrap();
    let (code, stdout, stderr) = zoo(&[
        "compare",
        "--spec",
        "assets/experiments/smoke.toml",
        "--out",
        out_s,
    ]);
    assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
    let report = out.join("report");
    let mut expected = vec!["report.md".to_string(), "summary.csv".to_string()];
    for f in [
        "fig5_sa_vs_ha",
        "fig6_alpha_sweep",
        "fig7_noise_scales",
        "fig8_per_object",
        "fig8_per_object_success",
        "learning_curves",
        "success_curves",
    ] {
        expected.push(format!("figures/{f}.png"));
        expected.push(format!("figures/{f}.svg"));
    }
    for f in &expected {
        let p = report.join(f);
        let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert!(bytes.len() > 100, "{} is nearly empty", p.display());
        if f.ends_with(".png") {
            assert_eq!(&bytes[1..4], b"PNG", "{f}");
        }
    }
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    assert!(md.contains("zoo compare --spec assets/experiments/smoke.toml"));
    // The smoke spec's one seed per arm, counted, not a fixed number.
    assert!(md.contains("(with 1 seed per arm, non-overlap"), "{md}");
    let dirs = [
        ("SA", out.join("runs/SA/seed1")),
        ("HA-fixed-0.7", out.join("runs/HA-fixed-0.7/seed1")),
        ("still", out.join("reference/still")),
        ("random", out.join("reference/random")),
    ];
    for ns in ["1.0", "1.5"] {
        let table = results_table(&md, ns);
        assert_eq!(table.len(), 4, "{table:?}");
        for (arm, d) in &dirs {
            let eps = read_eval_csv(&d.join(format!("eval/ns{ns}.csv")));
            assert_eq!(eps.len(), 12, "{arm}: episodes");
            let r: Vec<f64> = eps.iter().map(|e| e.0).collect();
            let n = r.len() as f64;
            let mean = r.iter().sum::<f64>() / n;
            let std = (r.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
            let success = eps.iter().map(|e| e.1).sum::<f64>() / n;
            let want = vec![
                "1".to_string(),
                "12".to_string(),
                format!("{mean:.2} ± {std:.2}"),
                format!("{:.2}", pct(&r, 0.5)),
                format!("{:.2} – {:.2}", pct(&r, 0.25), pct(&r, 0.75)),
                format!("{success:.3}"),
                format!("{mean:.2}"),
            ];
            assert_eq!(table[*arm], want, "{arm} at ns {ns}");
        }
    }
    // The per-object success table: each arm's rates are its eval CSV's, object by object.
    let head = "## Per-object success rate at ns = 1.0";
    let start = md
        .find(head)
        .unwrap_or_else(|| panic!("no `{head}` in report"));
    let mut lines = md[start..].lines().skip(2);
    let arms: Vec<String> = lines
        .next()
        .unwrap()
        .trim_matches('|')
        .split('|')
        .skip(1)
        .map(|c| c.trim().to_string())
        .collect();
    assert_eq!(arms, ["SA", "HA-fixed-0.7"]);
    let mut rows = 0;
    for l in lines.skip(1).take_while(|l| l.starts_with('|')) {
        let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
        for (arm, cell) in arms.iter().zip(&cells[1..]) {
            let text =
                std::fs::read_to_string(out.join(format!("runs/{arm}/seed1/eval/ns1.0.csv")))
                    .unwrap();
            let eps: Vec<(i64, f64)> = text
                .lines()
                .skip(1)
                .map(|l| {
                    let f: Vec<&str> = l.split(',').collect();
                    (f[3].parse().unwrap(), f[2].parse().unwrap())
                })
                .filter(|(id, _)| zoo::experiment::eval::object_name(*id) == cells[0])
                .collect();
            let want = if eps.is_empty() {
                "NaN".to_string()
            } else {
                format!(
                    "{:.3}",
                    eps.iter().map(|e| e.1).sum::<f64>() / eps.len() as f64
                )
            };
            assert_eq!(*cell, want, "{arm}, {}", cells[0]);
        }
        rows += 1;
    }
    assert!(rows > 0, "no objects in the per-object success table");
    // The still reference applies zero actions: its episodes must differ from random's.
    assert_ne!(
        read_eval_csv(&out.join("reference/still/eval/ns1.0.csv")),
        read_eval_csv(&out.join("reference/random/eval/ns1.0.csv"))
    );
    // Learning curves come from the runs' metrics; the summary CSV has a row per arm and ns.
    let summary = std::fs::read_to_string(report.join("summary.csv")).unwrap();
    assert_eq!(summary.lines().count(), 1 + 4 * 2);

    // A second invocation reuses every run and evaluation and reproduces the same tables.
    let (code, _, stderr) = zoo(&[
        "compare",
        "--spec",
        "assets/experiments/smoke.toml",
        "--out",
        out_s,
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("SA seed 1: trained"), "{stderr}");
    assert!(!stderr.contains("evaluating"), "{stderr}");
    let md2 = std::fs::read_to_string(report.join("report.md")).unwrap();
    for ns in ["1.0", "1.5"] {
        assert_eq!(results_table(&md, ns), results_table(&md2, ns));
    }

    // `zoo eval --noise-scales` on one of the runs writes the same protocol's files.
    let run = out.join("runs/HA-fixed-0.7/seed1");
    eval12(&run, "1.2", &[]);
    assert_eq!(read_eval_csv(&run.join("eval/ns1.2.csv")).len(), 12);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("eval.json")).unwrap()).unwrap();
    assert_eq!(json["noise_scales"][0]["noise_scale"], 1.2);
    assert_eq!(json["noise_scales"][0]["catch_reward"]["n"], 12);
    // Per-object success: one rate per thrown object, which weighted by its episodes is the
    // overall rate.
    let ns0 = &json["noise_scales"][0];
    let rates = ns0["per_object_success"].as_object().unwrap();
    let counts = ns0["per_object_episodes"].as_object().unwrap();
    assert_eq!(
        rates.keys().collect::<Vec<_>>(),
        counts.keys().collect::<Vec<_>>()
    );
    let successes: f64 = rates
        .iter()
        .map(|(o, r)| r.as_f64().unwrap() * counts[o].as_f64().unwrap())
        .sum();
    let csv_successes: f64 = read_eval_csv(&run.join("eval/ns1.2.csv"))
        .iter()
        .map(|e| e.1)
        .sum();
    assert!((successes - csv_successes).abs() < 1e-9, "{rates:?}");

    // `--stochastic` samples the actions and writes beside, under `stochastic/`; the
    // deterministic files stay as they were.
    let before = std::fs::read_to_string(run.join("eval.json")).unwrap();
    eval12(&run, "1.2", &["--stochastic"]);
    let sampled = read_eval_csv(&run.join("stochastic/eval/ns1.2.csv"));
    assert_eq!(sampled.len(), 12);
    assert_ne!(
        sampled,
        read_eval_csv(&run.join("eval/ns1.2.csv")),
        "sampled actions gave the mean's episodes"
    );
    assert_eq!(
        std::fs::read_to_string(run.join("eval.json")).unwrap(),
        before
    );
    assert!(run.join("stochastic/eval.json").exists());
    let (code, _, stderr) = zoo(&["eval", "--run", run.to_str().unwrap(), "--stochastic"]);
    assert_eq!(code, 2, "{stderr}");

    // `--reference still` on the baseline arm's run reproduces compare's own reference evaluation.
    let sa = out.join("runs/SA/seed1");
    eval12(&sa, "1.0", &["--reference", "still"]);
    assert_eq!(
        read_eval_csv(&sa.join("reference/still/eval/ns1.0.csv")),
        read_eval_csv(&out.join("reference/still/eval/ns1.0.csv"))
    );

    // `--reference` evaluates `still` or `random` in the run's env config and needs only its
    // config.toml: a directory holding nothing else is enough.
    let bare = dir.path().join("config-only");
    std::fs::create_dir_all(&bare).unwrap();
    std::fs::copy(run.join("config.toml"), bare.join("config.toml")).unwrap();
    let reference = |name: &str| {
        eval12(&bare, "1.2", &["--reference", name]);
        read_eval_csv(&bare.join(format!("reference/{name}/eval/ns1.2.csv")))
    };
    let still = reference("still");
    assert_eq!(still.len(), 12);
    assert!(bare.join("reference/still/eval.json").exists());
    assert_eq!(
        still,
        reference("still"),
        "the reference evaluation is not reproducible"
    );
    assert_ne!(
        still,
        reference("random"),
        "random actions gave still's episodes"
    );
    assert!(
        !bare.join("eval.json").exists(),
        "a reference writes only under reference/"
    );
    let (code, _, stderr) = zoo(&[
        "eval",
        "--run",
        bare.to_str().unwrap(),
        "--noise-scales",
        "1.0",
        "--reference",
        "lazy",
    ]);
    assert_eq!(code, 2, "{stderr}");
}

#[test]
fn bad_specs_and_noise_scales_on_other_envs_are_input_errors() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("bad.toml");
    let smoke = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/experiments/smoke.toml"),
    )
    .unwrap();
    let out = dir.path().join("o");
    // (what the spec gets wrong, what the error must name)
    let cases = [
        (
            (
                "alpha_sweep = [\"HA-fixed-0.7\"]",
                "alpha_sweep = [\"HA-0.3\"]",
            ),
            ["figures.alpha_sweep", "HA-0.3"],
        ),
        (
            ("\"ppo.horizon=16\"", "\"ppo.horizn=16\""),
            ["ppo.horizn", "ppo.horizn"],
        ),
        // A progress interval that is no number of seconds.
        (
            ("baseline = \"SA\"", "baseline = \"SA\"\nprogress_s = -1.0"),
            ["compare.progress_s", "-1"],
        ),
    ];
    for ((from, to), names) in cases {
        let text = smoke.replace(from, to);
        assert_ne!(text, smoke, "{from}");
        std::fs::write(&spec, text).unwrap();
        let (code, _, stderr) = zoo(&[
            "compare",
            "--spec",
            spec.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 2, "{stderr}");
        assert!(names.iter().all(|n| stderr.contains(n)), "{stderr}");
        assert!(!out.exists(), "nothing is written for a bad spec");
    }

    // Noise scales on an env without throws.
    let run = dir.path().join("cp");
    let (code, _, stderr) = zoo(&[
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--steps",
        "256",
        "--quiet",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let (code, _, stderr) = zoo(&[
        "eval",
        "--run",
        run.to_str().unwrap(),
        "--noise-scales",
        "1.0",
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("--noise-scales") && stderr.contains("cartpole"),
        "{stderr}"
    );
}

/// A `pbt = {...}` arm trains each seed as a `zoo pbt` population and evaluates its best member.
#[test]
fn pbt_arm_trains_a_population_and_evaluates_its_best_member() {
    let dir = tempfile::tempdir().unwrap();
    let smoke = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/experiments/smoke.toml"),
    )
    .unwrap();
    let pbt_arm = r#"[[arm]]
name = "SA-PBT"
algo = "ppo"
env = "bimanual-catch-sa"
pbt = { population = 2, workers = 2 }
set = ["ppo.horizon=16", "ppo.minibatch_size=64", "ppo.hidden=[32, 32]", "pbt.interval_steps=64", "train.threads=1"]

[[arm]]
name = "HA-fixed-0.7""#;
    let spec = dir.path().join("pbt.toml");
    std::fs::write(
        &spec,
        smoke.replace("[[arm]]\nname = \"HA-fixed-0.7\"", pbt_arm),
    )
    .unwrap();
    let out = dir.path().join("o");
    let (code, stdout, stderr) = zoo(&[
        "compare",
        "--spec",
        spec.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let ws = out.join("runs/SA-PBT/seed1");
    for k in 0..2 {
        assert!(
            ws.join(format!("{k}/run/summary.json")).exists(),
            "member {k}"
        );
    }
    assert_eq!(read_eval_csv(&ws.join("eval/ns1.5.csv")).len(), 12);
    let (code, status, stderr) = zoo(&[
        "compare",
        "--spec",
        spec.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--status",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        status.contains("SA-PBT seed 1: trained (population of 2); evaluated: catcher reward at"),
        "{status}"
    );
    let md = std::fs::read_to_string(out.join("report/report.md")).unwrap();
    assert!(
        md.contains("zoo pbt --algo ppo --env bimanual-catch-sa --population 2"),
        "{md}"
    );
    assert_eq!(results_table(&md, "1.0").len(), 5);
}

/// The shipped specs parse, and every run they declare resolves to a valid config.
#[test]
fn shipped_specs_resolve() {
    let registry = zoo_core::Registry::collect().unwrap();
    for name in ["paper", "cpu", "cpu-12m", "smoke"] {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("assets/experiments/{name}.toml"));
        let spec = zoo::experiment::spec::Spec::load(&path).unwrap();
        assert!(spec.arms.len() >= 2, "{name}");
        for arm in &spec.arms {
            for &seed in spec.seeds(arm) {
                let mut sets = spec.run_sets(arm, seed);
                sets.retain(|s| arm.pbt.is_none() || !s.starts_with("pbt."));
                let c = zoo::run::resolve_train_config(
                    &registry, &arm.algo, &arm.env, None, &sets, true,
                )
                .unwrap_or_else(|e| panic!("{name}: {}: {e}", arm.name));
                zoo_core::run::validate(&registry, &c).unwrap();
            }
        }
    }
}

/// Writes `dir/name`: the smoke spec with `workers = 2` (and `compare_keys` after it in
/// `[compare]`), one thread per run, and each `(from, to)` of `replace` applied.
fn workers_spec(dir: &Path, name: &str, compare_keys: &str, replace: &[(&str, &str)]) -> PathBuf {
    let smoke = std::fs::read_to_string("assets/experiments/smoke.toml").unwrap();
    let mut text = smoke
        .replace(
            "baseline = \"SA\"",
            &format!("baseline = \"SA\"\nworkers = 2{compare_keys}"),
        )
        .replace("set = [\n", "set = [\n  \"train.threads=1\",\n");
    for (from, to) in replace {
        text = text.replace(from, to);
    }
    assert_ne!(text, smoke);
    let spec = dir.join(name);
    std::fs::write(&spec, &text).unwrap();
    spec
}

/// `[compare] workers = 2`: the runs train as `zoo train` child processes, two at a time, with a
/// log each, and each is evaluated as soon as it is trained, by a `zoo eval` child process; the
/// report is written, and a second invocation reuses the runs and their evaluations. A trained run
/// whose evaluation is missing is evaluated in a child process too.
#[test]
fn workers_train_runs_as_child_processes() {
    let dir = tempfile::tempdir().unwrap();
    let spec = workers_spec(dir.path(), "workers.toml", "", &[]);
    let out = dir.path().join("cmp");
    let args = [
        "compare",
        "--spec",
        spec.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let status = || compare_status(&spec, &out);
    let before = status();
    assert!(before.contains("SA seed 1: not started\n"), "{before}");
    assert!(
        before.contains("0 of 2 runs trained, 0 evaluated; report: not written yet"),
        "{before}"
    );
    assert!(!out.exists(), "--status writes nothing");
    let (code, stdout, stderr) = zoo(&args);
    assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
    let after = status();
    assert!(
        after.contains("SA seed 1: trained; evaluated: catcher reward at ns 1.0 "),
        "{after}"
    );
    assert!(
        after.contains("reference `still`: evaluated: catcher reward at ns 1.0 "),
        "{after}"
    );
    assert!(
        after.contains("2 of 2 runs trained, 2 evaluated; report: "),
        "{after}"
    );
    for (arm, tag) in [("SA", "SA seed 1"), ("HA-fixed-0.7", "HA-fixed-0.7 seed 1")] {
        assert!(
            stderr.contains(&format!("{tag}: training in a child process")),
            "{stderr}"
        );
        assert!(stderr.contains(&format!("{tag}: trained in")), "{stderr}");
        assert!(
            stderr.contains(&format!("{tag}: evaluating in a child process")),
            "{stderr}"
        );
        assert!(
            stderr.contains(&format!("{tag}: evaluated in"))
                && stderr.contains("s: catcher reward at ns 1.0 "),
            "{stderr}"
        );
        // Not again by compare itself.
        assert!(
            !stderr.contains(&format!("evaluating {arm} seed 1")),
            "{stderr}"
        );
        let log = out.join(format!("logs/{arm}-seed1.log"));
        assert!(log.exists(), "{}", log.display());
        // The evaluation's table is in the run's log.
        let text = std::fs::read_to_string(&log).unwrap();
        assert!(text.contains("score: sum of r_catch per episode"), "{text}");
        assert!(out.join(format!("runs/{arm}/seed1/summary.json")).exists());
        assert!(
            out.join(format!("runs/{arm}/seed1/eval/ns1.0.csv"))
                .exists()
        );
    }
    assert!(out.join("report/report.md").exists());
    assert!(out.join("report/figures/success_curves.png").exists());
    // The report less its wall-time line (which counts the evaluations' time).
    let tables = || {
        std::fs::read_to_string(out.join("report/report.md"))
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with("Wall time:"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    let report = tables();
    let (code, _, stderr) = zoo(&args);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("SA seed 1: trained\n"), "{stderr}");
    assert!(!stderr.contains("child process"), "{stderr}");
    // SA seed 1's evaluation lost: only it is redone, in a child process, with the same numbers.
    std::fs::remove_file(out.join("runs/SA/seed1/eval.json")).unwrap();
    let (code, _, stderr) = zoo(&args);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stderr.contains("SA seed 1: evaluating in a child process"),
        "{stderr}"
    );
    assert!(
        !stderr.contains("HA-fixed-0.7 seed 1: evaluating"),
        "{stderr}"
    );
    assert!(!stderr.contains("training in a child process"), "{stderr}");
    assert_eq!(tables(), report);
    // A policy that cannot be loaded: its evaluation child fails, compare's own pass names the
    // broken checkpoint, and the report already written is kept.
    std::fs::remove_file(out.join("runs/SA/seed1/eval.json")).unwrap();
    let ckpt = out.join("runs/SA/seed1/checkpoints");
    let latest = std::fs::read_to_string(ckpt.join("latest")).unwrap();
    std::fs::write(
        ckpt.join(latest.trim()).join("algo/weights.bin"),
        b"not weights",
    )
    .unwrap();
    let (code, _, stderr) = zoo(&args);
    assert_ne!(code, 0, "{stderr}");
    assert!(
        stderr.contains("SA seed 1: evaluation failed") && stderr.contains("weights.bin"),
        "{stderr}"
    );
    assert_eq!(tables(), report, "the report written before is kept");
}

/// The output of `zoo compare --spec SPEC --out OUT --status` (which must succeed).
fn compare_status(spec: &Path, out: &Path) -> String {
    let (code, stdout, stderr) = zoo(&[
        "compare",
        "--spec",
        common::s(spec),
        "--out",
        common::s(out),
        "--status",
    ]);
    assert_eq!(code, 0, "{stderr}");
    stdout
}

/// `zoo compare --spec SPEC --out OUT` in the background, its stderr to `err`.
fn spawn_compare(spec: &Path, out: &Path, err: &Path) -> std::process::Child {
    std::process::Command::new(env!("CARGO_BIN_EXE_zoo"))
        .args([
            "compare",
            "--spec",
            common::s(spec),
            "--out",
            common::s(out),
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(err).unwrap())
        .spawn()
        .unwrap()
}

/// Sends SIGTERM to `compare` (as `kill PID` does) and waits up to 240 s for it to exit.
fn terminate(compare: &mut std::process::Child, err: &Path) -> std::process::ExitStatus {
    use std::time::{Duration, Instant};
    let ok = std::process::Command::new("kill")
        .args(["-TERM", &compare.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
    let t0 = Instant::now();
    loop {
        if let Some(s) = compare.try_wait().unwrap() {
            return s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(240),
            "compare did not stop after SIGTERM: {}",
            std::fs::read_to_string(err).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// SIGTERM to `zoo compare` alone (as `kill PID` sends it) reaches its training children: each
/// stops after a checkpoint, no child is left running, and compare exits 143 like `zoo train`.
/// Before that, compare prints the children's progress (`progress_s = 1`).
#[test]
fn sigterm_to_compare_stops_its_children_after_a_checkpoint() {
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    // Long runs (far more steps than the test waits for), both started at once.
    let spec = workers_spec(
        dir.path(),
        "long.toml",
        "\nprogress_s = 1.0",
        &[("steps = 128", "steps = 100000000")],
    );
    let out = dir.path().join("cmp");
    let err_path = dir.path().join("compare.err");
    let mut compare = spawn_compare(&spec, &out, &err_path);
    // Wait until both children have written a metrics row.
    let rows = |arm: &str| {
        std::fs::read_to_string(out.join(format!("runs/{arm}/seed1/metrics.csv")))
            .map_or(0, |t| t.lines().count().saturating_sub(1))
    };
    let t0 = Instant::now();
    while rows("SA") < 1 || rows("HA-fixed-0.7") < 1 {
        assert!(compare.try_wait().unwrap().is_none(), "compare ended early");
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no training in 120 s"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // A progress line for each child: `TAG: N/100000000 env steps (0 %)`, with a rate from the
    // second line on.
    let progressed = |tag: &str| {
        let err = std::fs::read_to_string(&err_path).unwrap();
        err.lines().any(|l| {
            l.split_once(&format!("{tag}: "))
                .is_some_and(|(_, r)| r.contains("/100000000 env steps (") && r.contains("ETA "))
        })
    };
    while !progressed("SA seed 1") || !progressed("HA-fixed-0.7 seed 1") {
        assert!(compare.try_wait().unwrap().is_none(), "compare ended early");
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no progress lines in 120 s: {}",
            std::fs::read_to_string(&err_path).unwrap()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    // `--status` beside the running compare: both runs training, nothing trained.
    let stdout = compare_status(&spec, &out);
    for tag in ["SA seed 1", "HA-fixed-0.7 seed 1"] {
        assert!(
            stdout.contains(&format!("{tag}: training: "))
                && stdout.contains("/100000000 env steps"),
            "{stdout}"
        );
    }
    assert!(stdout.contains("0 of 2 runs trained"), "{stdout}");
    let status = terminate(&mut compare, &err_path);
    let stderr = std::fs::read_to_string(&err_path).unwrap();
    assert_eq!(status.code(), Some(143), "{stderr}");
    for (arm, tag) in [("SA", "SA seed 1"), ("HA-fixed-0.7", "HA-fixed-0.7 seed 1")] {
        assert!(
            stderr.contains(&format!(
                "{tag}: stop request passed on to its child process"
            )),
            "{stderr}"
        );
        assert!(
            stderr.contains(&format!("{tag}: stopped by a signal after a checkpoint")),
            "{stderr}"
        );
        let log = std::fs::read_to_string(out.join(format!("logs/{arm}-seed1.log"))).unwrap();
        assert!(log.contains("stopped at the end of iteration"), "{log}");
        assert!(
            out.join(format!("runs/{arm}/seed1/checkpoints/latest"))
                .exists()
        );
        // The child is gone (reaped by compare, not orphaned).
        let pid = stderr
            .lines()
            .find_map(|l| {
                l.split_once(&format!("{tag}: training in a child process (pid "))
                    .and_then(|(_, r)| r.split(',').next())
            })
            .unwrap_or_else(|| panic!("{stderr}"));
        assert!(
            !Path::new(&format!("/proc/{pid}")).exists(),
            "child {pid} still running"
        );
    }
}

/// SIGTERM to `zoo compare` while an evaluation child runs: the child is stopped (not left
/// running), its run is trained but not marked evaluated (no `eval.json`, so the next invocation
/// evaluates it again), and compare exits 143.
#[test]
fn sigterm_to_compare_stops_an_evaluation_child() {
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    // Far more evaluation episodes than the test waits for.
    let spec = workers_spec(
        dir.path(),
        "long-eval.toml",
        "",
        &[("episodes = 12", "episodes = 1000000")],
    );
    let out = dir.path().join("cmp");
    let err_path = dir.path().join("compare.err");
    let mut compare = spawn_compare(&spec, &out, &err_path);
    let stderr = || std::fs::read_to_string(&err_path).unwrap();
    let t0 = Instant::now();
    let tag = "SA seed 1";
    let started = format!("{tag}: evaluating in a child process (pid ");
    while !stderr().contains(&started) {
        assert!(compare.try_wait().unwrap().is_none(), "{}", stderr());
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no evaluation child in 120 s: {}",
            stderr()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // Let it evaluate for a moment, then stop compare.
    std::thread::sleep(Duration::from_millis(500));
    let status = terminate(&mut compare, &err_path);
    let err = stderr();
    assert_eq!(status.code(), Some(143), "{err}");
    assert!(
        err.contains(&format!("{tag}: evaluation stopped by a signal")),
        "{err}"
    );
    let run = out.join("runs/SA/seed1");
    assert!(run.join("summary.json").exists(), "trained");
    assert!(!run.join("eval.json").exists(), "not marked evaluated");
    let pid = err
        .lines()
        .find_map(|l| {
            l.split_once(&started)
                .and_then(|(_, r)| r.split(',').next())
        })
        .unwrap_or_else(|| panic!("{err}"));
    assert!(
        !Path::new(&format!("/proc/{pid}")).exists(),
        "evaluation child {pid} still running"
    );
    // `--status` agrees: trained, not evaluated.
    let stdout = compare_status(&spec, &out);
    assert!(stdout.contains("SA seed 1: trained\n"), "{stdout}");
}
