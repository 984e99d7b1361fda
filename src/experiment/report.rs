//! The report of a comparison: `report.md`, `summary.csv` and the figures, every number
//! recomputed from the evaluation CSVs (so the tables can be checked against them).

use super::eval::{EpisodeRecord, NoiseEval, object_name};
use super::spec::{
    REFERENCES, Spec, arm_records, arm_summaries, policy_run, run_dir, train_command,
};
use super::stats::Describe;
use crate::plot::{self, BarChart, BoxChart, BoxGroup, BoxStats, LineChart, Series};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;
use zoo_core::ZooError;
use zoo_core::checkpoint::{read_json, write_atomic};

/// A per-episode quantity read from an evaluation record (its catcher reward, its success).
type EpisodeField = fn(&EpisodeRecord) -> f64;

/// An episode's catcher reward.
const CATCH_REWARD: EpisodeField = |r| r.catch_reward;
/// An episode's success (1 or 0).
const SUCCESS: EpisodeField = |r| r.success;

/// One row of the results tables: an arm at a noise scale, episodes pooled over its seeds.
#[derive(Clone, Debug)]
pub struct Row {
    /// Arm name.
    pub arm: String,
    /// Noise scale.
    pub noise_scale: f64,
    /// Runs (seeds) pooled.
    pub runs: usize,
    /// The pooled per-episode catcher reward.
    pub reward: Describe,
    /// Fraction of successful episodes.
    pub success_rate: f64,
    /// Mean catcher reward of each run (seed), in seed order.
    pub seed_means: Vec<f64>,
}

/// Computes a results row from each run's episodes.
#[must_use]
pub fn row(arm: &str, noise_scale: f64, runs: &[Vec<EpisodeRecord>]) -> Row {
    let all: Vec<f64> = runs.iter().flatten().map(|r| r.catch_reward).collect();
    let n = all.len().max(1) as f64;
    Row {
        arm: arm.into(),
        noise_scale,
        runs: runs.len(),
        reward: Describe::of(&all),
        success_rate: runs.iter().flatten().map(|r| r.success).sum::<f64>() / n,
        seed_means: runs
            .iter()
            .map(|r| r.iter().map(|e| e.catch_reward).sum::<f64>() / r.len().max(1) as f64)
            .collect(),
    }
}

/// The order arms appear in: the trained arms as declared, then `still`, `random`.
fn all_arms(spec: &Spec) -> Vec<String> {
    spec.arms
        .iter()
        .map(|a| a.name.clone())
        .chain(REFERENCES.iter().map(|s| (*s).to_string()))
        .collect()
}

fn or_all(list: &[String], spec: &Spec) -> Vec<String> {
    if list.is_empty() {
        spec.arms.iter().map(|a| a.name.clone()).collect()
    } else {
        list.to_vec()
    }
}

fn fmt_list(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.2}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The box of a results row: its catcher reward's quartiles and mean, the success rate under
/// the name.
fn box_of(r: &Row) -> BoxStats {
    let d = &r.reward;
    BoxStats {
        name: r.arm.clone(),
        q1: d.q1,
        median: d.median,
        q3: d.q3,
        mean: d.mean,
        low: d.p5,
        high: d.p95,
        note: Some(format!("{:.1} % success", 100.0 * r.success_rate)),
    }
}

/// Writes the report of the comparison in `out` into `dir`.
pub fn write(
    spec: &Spec,
    spec_path: &Path,
    out: &Path,
    dir: &Path,
    invocation_s: f64,
) -> Result<(), ZooError> {
    let c = &spec.compare;
    let figures = dir.join("figures");
    std::fs::create_dir_all(&figures).map_err(|e| ZooError::io(&figures, e))?;
    let arms = all_arms(spec);
    // rows[arm][ns index]
    let mut rows: BTreeMap<String, Vec<Row>> = BTreeMap::new();
    let mut records: BTreeMap<(String, usize), Vec<Vec<EpisodeRecord>>> = BTreeMap::new();
    for arm in &arms {
        for (k, &ns) in c.noise_scales.iter().enumerate() {
            let runs = arm_records(spec, out, arm, ns)?;
            rows.entry(arm.clone())
                .or_default()
                .push(row(arm, ns, &runs));
            records.insert((arm.clone(), k), runs);
        }
    }

    // Wall times.
    let mut train_s = 0.0;
    let mut eval_s = 0.0;
    for arm in &spec.arms {
        for s in arm_summaries(spec, out, arm)? {
            train_s += s.wall_s;
        }
        for seed in spec.seeds(arm) {
            let e: NoiseEval = read_json(&run_dir(out, &arm.name, *seed).join("eval.json"))?;
            eval_s += e.wall_s;
        }
    }
    for r in REFERENCES {
        let e: NoiseEval = read_json(&out.join("reference").join(r).join("eval.json"))?;
        eval_s += e.wall_s;
    }

    let mut md = String::new();
    let _ = writeln!(md, "# {}\n", c.title);
    if !c.description.trim().is_empty() {
        let _ = writeln!(md, "{}\n", c.description.trim());
    }
    let _ = writeln!(
        md,
        "Command: `zoo compare --spec {} --out {}`\n",
        spec_path.display(),
        out.display()
    );
    let _ = writeln!(
        md,
        "Wall time: {:.0} s ({:.1} min) in all: training {:.0} s (summed over runs, earlier \
         sessions of resumed runs included), evaluation {:.0} s. (The invocation that wrote this \
         report took {:.0} s; it reuses finished runs and evaluations.)\n",
        train_s + eval_s,
        (train_s + eval_s) / 60.0,
        train_s,
        eval_s,
        invocation_s
    );
    let _ = writeln!(
        md,
        "Metric: per-episode sum of r_catch (the catcher's reward, counted once), {} episodes per \
         run and noise scale, uniform throws, deterministic actions, alpha ignored; evaluation \
         seed {} (every policy meets the same throws). Episodes are pooled over an arm's seeds; \
         std is the population standard deviation; IQR is the 25th–75th percentile; success = the \
         episode reached its time limit with the object held up. `still` = zero actions, \
         `random` = uniform random actions, both in the `{}` arm's env.\n",
        c.episodes,
        c.eval_seed,
        spec.baseline().name
    );

    let _ = writeln!(md, "## Arms\n");
    let _ = writeln!(md, "| arm | algo | env | seeds | env steps per run |");
    let _ = writeln!(md, "|---|---|---|---|---|");
    for arm in &spec.arms {
        let seeds = spec.seeds(arm);
        let algo = match &arm.pbt {
            None => arm.algo.clone(),
            Some(p) => format!(
                "{} + PBT ({} members per seed, the best evaluated; steps per member)",
                arm.algo, p.population
            ),
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} |",
            arm.name,
            algo,
            arm.env,
            seeds
                .iter()
                .map(u64::to_string)
                .collect::<Vec<_>>()
                .join(", "),
            arm.steps.unwrap_or(c.steps)
        );
    }
    let _ = writeln!(md, "\nEach run is equivalent to:\n\n```sh");
    for arm in &spec.arms {
        for &seed in spec.seeds(arm) {
            let _ = writeln!(
                md,
                "{}",
                train_command(spec, arm, seed, &run_dir(out, &arm.name, seed))
            );
        }
    }
    let _ = writeln!(md, "```\n");

    let mut csv = String::from(
        "arm,noise_scale,runs,episodes,mean,std,median,q1,q3,success_rate,seed_means\n",
    );
    for (k, &ns) in c.noise_scales.iter().enumerate() {
        let _ = writeln!(md, "## Results at ns = {ns:?}\n");
        let _ = writeln!(
            md,
            "| arm | runs | episodes | mean ± std | median | IQR | success rate | seed means |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
        for arm in &arms {
            let r = &rows[arm][k];
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.2} ± {:.2} | {:.2} | {:.2} – {:.2} | {:.3} | {} |",
                r.arm,
                r.runs,
                r.reward.n,
                r.reward.mean,
                r.reward.std,
                r.reward.median,
                r.reward.q1,
                r.reward.q3,
                r.success_rate,
                fmt_list(&r.seed_means)
            );
            let _ = writeln!(
                csv,
                "{},{ns:?},{},{},{},{},{},{},{},{},{}",
                r.arm,
                r.runs,
                r.reward.n,
                r.reward.mean,
                r.reward.std,
                r.reward.median,
                r.reward.q1,
                r.reward.q3,
                r.success_rate,
                r.seed_means
                    .iter()
                    .map(|v| v.to_string())
                    .collect::<Vec<_>>()
                    .join(";")
            );
        }
        let _ = writeln!(md);
    }

    // Comparison with the baseline, per noise scale.
    let base = &spec.baseline().name;
    let _ = writeln!(md, "## Verdict (computed from the tables above)\n");
    for (k, &ns) in c.noise_scales.iter().enumerate() {
        let trained: Vec<&Row> = spec.arms.iter().map(|a| &rows[&a.name][k]).collect();
        let best = trained
            .iter()
            .max_by(|a, b| a.reward.mean.total_cmp(&b.reward.mean))
            .expect("at least one arm");
        let still = &rows["still"][k];
        let random = &rows["random"][k];
        let b = &rows[base][k];
        let (blo, bhi) = range(&b.seed_means);
        let above: Vec<String> = trained
            .iter()
            .filter(|r| r.arm != *base)
            .filter(|r| range(&r.seed_means).0 > bhi)
            .map(|r| r.arm.clone())
            .collect();
        let below: Vec<String> = trained
            .iter()
            .filter(|r| r.arm != *base)
            .filter(|r| range(&r.seed_means).1 < blo)
            .map(|r| r.arm.clone())
            .collect();
        let list = |v: &[String]| {
            if v.is_empty() {
                "none".to_string()
            } else {
                v.join(", ")
            }
        };
        let _ = writeln!(
            md,
            "- ns {ns:?}: best trained arm `{}` ({:.2}); `still` {:.2}, `random` {:.2} — {} trained \
             arm beats doing nothing{}. Above `{base}` with no seed overlap: {}; below it with no \
             seed overlap: {}.",
            best.arm,
            best.reward.mean,
            still.reward.mean,
            random.reward.mean,
            if best.reward.mean > still.reward.mean {
                "a"
            } else {
                "no"
            },
            if trained.iter().all(|r| r.reward.mean > random.reward.mean) {
                " (every one beats random actions)"
            } else {
                ""
            },
            list(&above),
            list(&below)
        );
    }
    let _ = writeln!(md);
    let _ = writeln!(md, "## Against the baseline `{base}`\n");
    let counts: Vec<usize> = spec.arms.iter().map(|a| spec.seeds(a).len()).collect();
    let (few, many) = (
        counts.iter().copied().min().unwrap_or(0),
        counts.iter().copied().max().unwrap_or(0),
    );
    let seeds = match (few, many) {
        (1, 1) => "1 seed".to_string(),
        (f, m) if f == m => format!("{f} seeds"),
        (f, m) => format!("{f}-{m} seeds"),
    };
    let _ = writeln!(
        md,
        "Difference of pooled means, their ratio, and whether the seeds' ranges of run means \
         overlap (with {seeds} per arm, non-overlap is weak evidence, overlap means no \
         claim).\n"
    );
    let _ = writeln!(
        md,
        "| arm | ns | mean − {base} | mean / {base} | seed means | {base} seed means | ranges overlap |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for (k, &ns) in c.noise_scales.iter().enumerate() {
        let b = &rows[base][k];
        for arm in arms.iter().filter(|a| *a != base) {
            let r = &rows[arm][k];
            let (lo, hi) = range(&r.seed_means);
            let (blo, bhi) = range(&b.seed_means);
            let overlap = lo <= bhi && blo <= hi;
            let _ = writeln!(
                md,
                "| {arm} | {ns:?} | {:+.2} | {:.2} | {} | {} | {} |",
                r.reward.mean - b.reward.mean,
                r.reward.mean / b.reward.mean,
                fmt_list(&r.seed_means),
                fmt_list(&b.seed_means),
                if overlap { "yes" } else { "no" }
            );
        }
    }
    let _ = writeln!(md);

    // Per-object means at the first noise scale.
    let obj_arms = or_all(&spec.figures.objects, spec);
    let mut objects: Vec<(i64, String)> = Vec::new();
    for arm in &obj_arms {
        for r in records[&(arm.clone(), 0)].iter().flatten() {
            if r.object_id >= 0 && !objects.iter().any(|(i, _)| *i == r.object_id) {
                objects.push((r.object_id, object_name(r.object_id)));
            }
        }
    }
    objects.sort();
    // The mean of `f` over an arm's episodes (seeds pooled) that threw object `id`; NaN if none.
    let object_mean = |arm: &str, id: i64, f: EpisodeField| {
        let v: Vec<f64> = records[&(arm.to_string(), 0)]
            .iter()
            .flatten()
            .filter(|r| r.object_id == id)
            .map(f)
            .collect();
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let ns0 = c.noise_scales[0];
    // One table per quantity: a row per object, a column per arm, `decimals` after the point.
    let tables: [(&str, EpisodeField, usize); 2] = [
        ("mean catcher reward", CATCH_REWARD, 2),
        ("success rate", SUCCESS, 3),
    ];
    for (what, field, decimals) in tables {
        let _ = writeln!(md, "## Per-object {what} at ns = {ns0:?}\n");
        let _ = writeln!(md, "| object | {} |", obj_arms.join(" | "));
        let _ = writeln!(md, "|---|{}", "---|".repeat(obj_arms.len()));
        for (id, name) in &objects {
            let cells: Vec<String> = obj_arms
                .iter()
                .map(|a| format!("{:.decimals$}", object_mean(a, *id, field)))
                .collect();
            let _ = writeln!(md, "| {name} | {} |", cells.join(" | "));
        }
        let _ = writeln!(md);
    }

    // Figures.
    let y = "catcher reward per episode (sum of r_catch)".to_string();
    let mut fig5 = or_all(&spec.figures.sa_vs_ha, spec);
    fig5.extend(REFERENCES.iter().map(|s| (*s).to_string()));
    let boxes = |names: &[String], k: usize| BoxGroup {
        label: format!("ns {:?}", c.noise_scales[k]),
        boxes: names.iter().map(|a| box_of(&rows[a][k])).collect(),
    };
    let mut figs: Vec<(String, String)> = Vec::new();
    let single_group = |stem: &str, title: String, names: &[String]| {
        plot::box_chart(
            &figures.join(stem),
            &BoxChart {
                title,
                y_label: y.clone(),
                groups: vec![BoxGroup {
                    label: String::new(),
                    ..boxes(names, 0)
                }],
            },
        )
    };
    single_group(
        "fig5_sa_vs_ha",
        format!("Single-agent vs adversarial-cooperative (ns {ns0:?})"),
        &fig5,
    )?;
    figs.push((
        "fig5_sa_vs_ha".into(),
        "Catcher reward, box = 25th–75th percentile, line = median, number = mean, whiskers = \
         5th–95th percentile, under each name its success rate (cf. the paper's Fig. 5)"
            .into(),
    ));
    let sweep = or_all(&spec.figures.alpha_sweep, spec);
    single_group(
        "fig6_alpha_sweep",
        format!("alpha sweep (ns {ns0:?})"),
        &sweep,
    )?;
    figs.push((
        "fig6_alpha_sweep".into(),
        "The alpha sweep (cf. Fig. 6)".into(),
    ));
    let noise = or_all(&spec.figures.noise, spec);
    plot::box_chart(
        &figures.join("fig7_noise_scales"),
        &BoxChart {
            title: "Robustness to throw noise".into(),
            y_label: y.clone(),
            groups: (0..c.noise_scales.len())
                .map(|k| boxes(&noise, k))
                .collect(),
        },
    )?;
    figs.push((
        "fig7_noise_scales".into(),
        "Every noise scale (cf. Fig. 7)".into(),
    ));
    // Fig. 8 and its success twin: a bar per arm and object.
    let per_object_figs: [(&str, String, String, EpisodeField, &str); 2] = [
        (
            "fig8_per_object",
            format!("Mean catcher reward per object (ns {ns0:?})"),
            y.clone(),
            CATCH_REWARD,
            "Per-object mean catcher reward (cf. Fig. 8)",
        ),
        (
            "fig8_per_object_success",
            format!("Success rate per object (ns {ns0:?})"),
            "success rate (fraction of episodes)".into(),
            SUCCESS,
            "Per-object success rate, the same episodes as Fig. 8's",
        ),
    ];
    for (stem, title, y_label, field, caption) in per_object_figs {
        plot::bar_chart(
            &figures.join(stem),
            &BarChart {
                title,
                y_label,
                categories: objects.iter().map(|(_, n)| n.clone()).collect(),
                series: obj_arms
                    .iter()
                    .map(|a| {
                        let v = objects.iter().map(|(id, _)| object_mean(a, *id, field));
                        (a.clone(), v.collect())
                    })
                    .collect(),
            },
        )?;
        figs.push((stem.into(), caption.into()));
    }
    let mut curves = Vec::new();
    for arm in &spec.arms {
        let per_seed: Vec<Vec<(f64, f64)>> = spec
            .seeds(arm)
            .iter()
            .map(|s| learning_curve(&policy_run(out, arm, *s)?))
            .collect::<Result<_, _>>()?;
        curves.push(seed_band(&arm.name, &per_seed));
    }
    plot::line_chart(
        &figures.join("learning_curves"),
        &LineChart {
            title: "Training: catcher reward per episode".into(),
            x_label: "env steps".into(),
            y_label: "sum of r_catch per episode (training throws)".into(),
            series: curves,
        },
    )?;
    figs.push((
        "learning_curves".into(),
        "Learning curves: mean over seeds of the per-iteration mean training-episode r_catch \
         (rolling mean over 10 iterations); band = the seeds' min..max"
            .into(),
    ));
    let mut success = Vec::new();
    for arm in &spec.arms {
        let per_seed: Vec<Vec<(f64, f64)>> = spec
            .seeds(arm)
            .iter()
            .map(|s| success_curve(&policy_run(out, arm, *s)?))
            .collect::<Result<_, _>>()?;
        success.push(seed_band(&arm.name, &per_seed));
    }
    plot::line_chart(
        &figures.join("success_curves"),
        &LineChart {
            title: "Training: catch success".into(),
            x_label: "env steps".into(),
            y_label: "success rate of training episodes".into(),
            series: success,
        },
    )?;
    figs.push((
        "success_curves".into(),
        "Success curves: mean over seeds of the per-iteration success rate of finished training \
         episodes (stochastic actions, the arm's training throws; rolling mean over 10 \
         iterations); band = the seeds' min..max"
            .into(),
    ));
    let _ = writeln!(md, "## Figures\n");
    for (f, caption) in &figs {
        let _ = writeln!(
            md,
            "![{f}](figures/{f}.png)\n\n{caption}. [SVG](figures/{f}.svg)\n"
        );
    }
    write_atomic(&dir.join("summary.csv"), csv.as_bytes())?;
    write_atomic(&dir.join("report.md"), md.as_bytes())?;
    Ok(())
}

fn range(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(*x), b.max(*x))
        })
}

/// `(env steps, training catcher reward)` per iteration of a run, from its `metrics.csv`:
/// `env/r_catch` where the env logs it (multi-agent), else `return_mean` (single-agent, whose
/// reward is r_catch). Iterations without finished episodes are skipped.
pub fn learning_curve(run: &Path) -> Result<Vec<(f64, f64)>, ZooError> {
    metric_curve(run, &["env/r_catch", "return_mean"])
}

/// `(env steps, training success rate)` per iteration of a run (`env/success`: the fraction of
/// the iteration's finished training episodes that were successes).
pub fn success_curve(run: &Path) -> Result<Vec<(f64, f64)>, ZooError> {
    metric_curve(run, &["env/success"])
}

/// `(env steps, value)` per iteration of a run's `metrics.csv`, the value from the first of
/// `columns` present; iterations where it is empty or not a number are skipped.
///
/// # Errors
/// The file cannot be read, or has none of the columns.
pub fn metric_curve(run: &Path, columns: &[&str]) -> Result<Vec<(f64, f64)>, ZooError> {
    let path = run.join("metrics.csv");
    let text = std::fs::read_to_string(&path).map_err(|e| ZooError::Checkpoint {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n);
    let (Some(x), Some(y)) = (col("env_steps"), columns.iter().find_map(|c| col(c))) else {
        return Err(ZooError::Checkpoint {
            path,
            reason: format!("no env_steps / {} column", columns.join(" or ")),
        });
    };
    Ok(lines
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let y: f64 = f.get(y)?.parse().ok()?;
            Some((f.get(x)?.parse().ok()?, y)).filter(|_| y.is_finite())
        })
        .collect())
}

/// Rolling mean of `v`'s values over the last `window` points (at least 1).
#[must_use]
pub fn rolling_mean(v: &[(f64, f64)], window: usize) -> Vec<(f64, f64)> {
    (0..v.len())
        .map(|i| {
            let w = &v[i.saturating_sub(window.max(1) - 1)..=i];
            (v[i].0, w.iter().map(|p| p.1).sum::<f64>() / w.len() as f64)
        })
        .collect()
}

/// Mean over seeds (aligned by iteration), smoothed over 10 iterations, with the min..max band.
fn seed_band(name: &str, per_seed: &[Vec<(f64, f64)>]) -> Series {
    let s: Vec<Vec<(f64, f64)>> = per_seed.iter().map(|v| rolling_mean(v, 10)).collect();
    let len = s.iter().map(Vec::len).min().unwrap_or(0);
    let mut out = Series {
        name: name.into(),
        ..Series::default()
    };
    let (mut lo, mut hi) = (Vec::new(), Vec::new());
    for i in 0..len {
        let ys: Vec<f64> = s.iter().map(|v| v[i].1).collect();
        out.x.push(s[0][i].0);
        out.y.push(ys.iter().sum::<f64>() / ys.len() as f64);
        let (a, b) = range(&ys);
        lo.push(a);
        hi.push(b);
    }
    out.band = Some((lo, hi));
    out
}
