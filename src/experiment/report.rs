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

/// The y label of the catcher-reward figures.
const REWARD_LABEL: &str = "catcher reward per episode (sum of r_catch)";

/// Every arm's results, read once from the evaluation CSVs: what the tables and figures show.
struct Results {
    /// The arms in report order: the trained arms as declared, then `still`, `random`.
    arms: Vec<String>,
    /// `rows[arm][k]`: the arm's results row at the `k`-th noise scale.
    rows: BTreeMap<String, Vec<Row>>,
    /// `records[(arm, k)]`: the episodes of each of the arm's runs at the `k`-th noise scale.
    records: BTreeMap<(String, usize), Vec<Vec<EpisodeRecord>>>,
}

impl Results {
    /// Reads every arm's episodes at every noise scale and computes its rows.
    fn read(spec: &Spec, out: &Path) -> Result<Self, ZooError> {
        let arms = all_arms(spec);
        let mut rows: BTreeMap<String, Vec<Row>> = BTreeMap::new();
        let mut records = BTreeMap::new();
        for arm in &arms {
            for (k, &ns) in spec.compare.noise_scales.iter().enumerate() {
                let runs = arm_records(spec, out, arm, ns)?;
                rows.entry(arm.clone())
                    .or_default()
                    .push(row(arm, ns, &runs));
                records.insert((arm.clone(), k), runs);
            }
        }
        Ok(Self {
            arms,
            rows,
            records,
        })
    }
}

/// A figure of the report: its file stem under `figures/` and its caption.
type Figure = (String, String);

/// Writes the report of the comparison in `out` into `dir`.
pub fn write(
    spec: &Spec,
    spec_path: &Path,
    out: &Path,
    dir: &Path,
    invocation_s: f64,
) -> Result<(), ZooError> {
    let figures = dir.join("figures");
    std::fs::create_dir_all(&figures).map_err(|e| ZooError::io(&figures, e))?;
    let results = Results::read(spec, out)?;
    let (train_s, eval_s) = wall_times(spec, out)?;

    let mut md = String::new();
    write_header(
        &mut md,
        spec,
        spec_path,
        out,
        (train_s, eval_s),
        invocation_s,
    );
    write_arms(&mut md, spec, out);
    let csv = write_results_tables(&mut md, spec, &results);
    write_verdict(&mut md, spec, &results);
    write_against_baseline(&mut md, spec, &results);
    let objects = PerObject::new(spec, &results);
    write_per_object_tables(&mut md, spec, &objects);

    let mut figs = box_figures(spec, &results, &figures)?;
    figs.extend(per_object_figures(spec, &objects, &figures)?);
    figs.extend(training_figures(spec, out, &figures)?);
    write_figure_list(&mut md, &figs);

    write_atomic(&dir.join("summary.csv"), csv.as_bytes())?;
    write_atomic(&dir.join("report.md"), md.as_bytes())?;
    Ok(())
}

/// The wall times `(training, evaluation)` in seconds, summed over the runs (training: every
/// session of a resumed run) and, for evaluation, the two references.
fn wall_times(spec: &Spec, out: &Path) -> Result<(f64, f64), ZooError> {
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
    Ok((train_s, eval_s))
}

/// The title, description, command, wall times (`(training, evaluation)` seconds) and metric.
fn write_header(
    md: &mut String,
    spec: &Spec,
    spec_path: &Path,
    out: &Path,
    (train_s, eval_s): (f64, f64),
    invocation_s: f64,
) {
    let c = &spec.compare;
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
}

/// The `## Arms` table and the equivalent `zoo train` command of every run.
fn write_arms(md: &mut String, spec: &Spec, out: &Path) {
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
            arm.steps.unwrap_or(spec.compare.steps)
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
}

/// A `## Results at ns = X` table per noise scale, a row per arm; returns the same rows at full
/// precision as `summary.csv`.
fn write_results_tables(md: &mut String, spec: &Spec, results: &Results) -> String {
    let mut csv = String::from(
        "arm,noise_scale,runs,episodes,mean,std,median,q1,q3,success_rate,seed_means\n",
    );
    for (k, &ns) in spec.compare.noise_scales.iter().enumerate() {
        let _ = writeln!(md, "## Results at ns = {ns:?}\n");
        let _ = writeln!(
            md,
            "| arm | runs | episodes | mean ± std | median | IQR | success rate | seed means |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
        for arm in &results.arms {
            let r = &results.rows[arm][k];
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
            let _ = writeln!(csv, "{}", summary_line(r, ns));
        }
        let _ = writeln!(md);
    }
    csv
}

/// A row of `summary.csv`: the results row `r` at noise scale `ns`, full precision, the seed
/// means `;`-separated.
fn summary_line(r: &Row, ns: f64) -> String {
    let d = &r.reward;
    let numbers = [d.mean, d.std, d.median, d.q1, d.q3, r.success_rate].map(|v| v.to_string());
    let seed_means: Vec<String> = r.seed_means.iter().map(|v| v.to_string()).collect();
    format!(
        "{},{ns:?},{},{},{},{}",
        r.arm,
        r.runs,
        d.n,
        numbers.join(","),
        seed_means.join(";")
    )
}

/// `## Verdict`: a line per noise scale, computed from the results rows.
fn write_verdict(md: &mut String, spec: &Spec, results: &Results) {
    let _ = writeln!(md, "## Verdict (computed from the tables above)\n");
    for (k, &ns) in spec.compare.noise_scales.iter().enumerate() {
        let _ = writeln!(md, "{}", verdict_line(spec, results, k, ns));
    }
    let _ = writeln!(md);
}

/// The verdict at the `k`-th noise scale `ns`: the best trained arm against `still` and
/// `random`, and the arms above and below the baseline with no seed overlap.
fn verdict_line(spec: &Spec, results: &Results, k: usize, ns: f64) -> String {
    let rows = &results.rows;
    let base = &spec.baseline().name;
    let trained: Vec<&Row> = spec.arms.iter().map(|a| &rows[&a.name][k]).collect();
    let best = trained
        .iter()
        .max_by(|a, b| a.reward.mean.total_cmp(&b.reward.mean))
        .expect("at least one arm");
    let still = &rows["still"][k];
    let random = &rows["random"][k];
    let (blo, bhi) = range(&rows[base][k].seed_means);
    let others = || trained.iter().filter(|r| r.arm != *base);
    let above: Vec<String> = others()
        .filter(|r| range(&r.seed_means).0 > bhi)
        .map(|r| r.arm.clone())
        .collect();
    let below: Vec<String> = others()
        .filter(|r| range(&r.seed_means).1 < blo)
        .map(|r| r.arm.clone())
        .collect();
    format!(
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
        names_or_none(&above),
        names_or_none(&below)
    )
}

/// `a, b` or `none`.
fn names_or_none(v: &[String]) -> String {
    if v.is_empty() {
        "none".to_string()
    } else {
        v.join(", ")
    }
}

/// `1 seed`, `3 seeds` or `2-3 seeds`: how many seeds the trained arms have.
fn seeds_per_arm(spec: &Spec) -> String {
    let counts: Vec<usize> = spec.arms.iter().map(|a| spec.seeds(a).len()).collect();
    let (few, many) = (
        counts.iter().copied().min().unwrap_or(0),
        counts.iter().copied().max().unwrap_or(0),
    );
    match (few, many) {
        (1, 1) => "1 seed".to_string(),
        (f, m) if f == m => format!("{f} seeds"),
        (f, m) => format!("{f}-{m} seeds"),
    }
}

/// `## Against the baseline`: every other arm's difference and ratio to the baseline, and
/// whether their seeds' ranges overlap, at each noise scale.
fn write_against_baseline(md: &mut String, spec: &Spec, results: &Results) {
    let base = &spec.baseline().name;
    let _ = writeln!(md, "## Against the baseline `{base}`\n");
    let seeds = seeds_per_arm(spec);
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
    for (k, &ns) in spec.compare.noise_scales.iter().enumerate() {
        let b = &results.rows[base][k];
        for arm in results.arms.iter().filter(|a| *a != base) {
            let r = &results.rows[arm][k];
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
}

/// The per-object view at the first noise scale: the arms of `[figures] objects` and the objects
/// their episodes threw.
struct PerObject<'a> {
    /// The arms shown.
    arms: Vec<String>,
    /// `(id, name)` of every object thrown to one of them, by id.
    objects: Vec<(i64, String)>,
    /// The episodes (see [`Results::records`]).
    records: &'a BTreeMap<(String, usize), Vec<Vec<EpisodeRecord>>>,
}

impl<'a> PerObject<'a> {
    fn new(spec: &Spec, results: &'a Results) -> Self {
        let arms = or_all(&spec.figures.objects, spec);
        let mut objects: Vec<(i64, String)> = Vec::new();
        for arm in &arms {
            for r in results.records[&(arm.clone(), 0)].iter().flatten() {
                if r.object_id >= 0 && !objects.iter().any(|(i, _)| *i == r.object_id) {
                    objects.push((r.object_id, object_name(r.object_id)));
                }
            }
        }
        objects.sort();
        Self {
            arms,
            objects,
            records: &results.records,
        }
    }

    /// The mean of `f` over an arm's episodes (seeds pooled) that threw object `id`; NaN if none.
    fn mean(&self, arm: &str, id: i64, f: EpisodeField) -> f64 {
        let v: Vec<f64> = self.records[&(arm.to_string(), 0)]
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
    }
}

/// The per-object tables at the first noise scale: one per quantity (catcher reward, success), a
/// row per object, a column per arm.
fn write_per_object_tables(md: &mut String, spec: &Spec, objects: &PerObject<'_>) {
    let ns0 = spec.compare.noise_scales[0];
    // `decimals` after the point.
    let tables: [(&str, EpisodeField, usize); 2] = [
        ("mean catcher reward", CATCH_REWARD, 2),
        ("success rate", SUCCESS, 3),
    ];
    let arms = &objects.arms;
    for (what, field, decimals) in tables {
        let _ = writeln!(md, "## Per-object {what} at ns = {ns0:?}\n");
        let _ = writeln!(md, "| object | {} |", arms.join(" | "));
        let _ = writeln!(md, "|---|{}", "---|".repeat(arms.len()));
        for (id, name) in &objects.objects {
            let cells: Vec<String> = arms
                .iter()
                .map(|a| format!("{:.decimals$}", objects.mean(a, *id, field)))
                .collect();
            let _ = writeln!(md, "| {name} | {} |", cells.join(" | "));
        }
        let _ = writeln!(md);
    }
}

/// The boxes of the arms `names` at the `k`-th noise scale.
fn box_group(spec: &Spec, results: &Results, names: &[String], k: usize) -> BoxGroup {
    BoxGroup {
        label: format!("ns {:?}", spec.compare.noise_scales[k]),
        boxes: names.iter().map(|a| box_of(&results.rows[a][k])).collect(),
    }
}

/// Figs. 5, 6 and 7: catcher-reward boxes of the SA-vs-HA arms (with the references) and of the
/// alpha sweep at the first noise scale, and of the noise arms at every noise scale.
fn box_figures(spec: &Spec, results: &Results, figures: &Path) -> Result<Vec<Figure>, ZooError> {
    let ns0 = spec.compare.noise_scales[0];
    let mut fig5 = or_all(&spec.figures.sa_vs_ha, spec);
    fig5.extend(REFERENCES.iter().map(|s| (*s).to_string()));
    let single_groups = [
        (
            "fig5_sa_vs_ha",
            format!("Single-agent vs adversarial-cooperative (ns {ns0:?})"),
            fig5,
            "Catcher reward, box = 25th–75th percentile, line = median, number = mean, whiskers = \
             5th–95th percentile, under each name its success rate (cf. the paper's Fig. 5)",
        ),
        (
            "fig6_alpha_sweep",
            format!("alpha sweep (ns {ns0:?})"),
            or_all(&spec.figures.alpha_sweep, spec),
            "The alpha sweep (cf. Fig. 6)",
        ),
    ];
    let mut figs = Vec::new();
    for (stem, title, names, caption) in single_groups {
        plot::box_chart(
            &figures.join(stem),
            &BoxChart {
                title,
                y_label: REWARD_LABEL.into(),
                groups: vec![BoxGroup {
                    label: String::new(),
                    ..box_group(spec, results, &names, 0)
                }],
            },
        )?;
        figs.push((stem.into(), caption.into()));
    }
    let noise = or_all(&spec.figures.noise, spec);
    plot::box_chart(
        &figures.join("fig7_noise_scales"),
        &BoxChart {
            title: "Robustness to throw noise".into(),
            y_label: REWARD_LABEL.into(),
            groups: (0..spec.compare.noise_scales.len())
                .map(|k| box_group(spec, results, &noise, k))
                .collect(),
        },
    )?;
    figs.push((
        "fig7_noise_scales".into(),
        "Every noise scale (cf. Fig. 7)".into(),
    ));
    Ok(figs)
}

/// Fig. 8 and its success twin: a bar per arm and object.
fn per_object_figures(
    spec: &Spec,
    objects: &PerObject<'_>,
    figures: &Path,
) -> Result<Vec<Figure>, ZooError> {
    let ns0 = spec.compare.noise_scales[0];
    let per_object_figs: [(&str, String, String, EpisodeField, &str); 2] = [
        (
            "fig8_per_object",
            format!("Mean catcher reward per object (ns {ns0:?})"),
            REWARD_LABEL.into(),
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
    let mut figs = Vec::new();
    for (stem, title, y_label, field, caption) in per_object_figs {
        plot::bar_chart(
            &figures.join(stem),
            &BarChart {
                title,
                y_label,
                categories: objects.objects.iter().map(|(_, n)| n.clone()).collect(),
                series: objects
                    .arms
                    .iter()
                    .map(|a| {
                        let v = objects
                            .objects
                            .iter()
                            .map(|(id, _)| objects.mean(a, *id, field));
                        (a.clone(), v.collect())
                    })
                    .collect(),
            },
        )?;
        figs.push((stem.into(), caption.into()));
    }
    Ok(figs)
}

/// A run's `(env steps, value)` per iteration.
type Curve = Vec<(f64, f64)>;

/// A training-curve figure: a line per trained arm, read from each run's `metrics.csv`.
struct CurveFigure {
    /// File stem under `figures/`.
    stem: &'static str,
    /// A run's `(env steps, value)` per iteration.
    curve: fn(&Path) -> Result<Curve, ZooError>,
    /// Chart title.
    title: &'static str,
    /// y-axis label.
    y_label: &'static str,
    /// The report's caption.
    caption: &'static str,
}

/// The learning and success curves of the trained arms.
fn training_figures(spec: &Spec, out: &Path, figures: &Path) -> Result<Vec<Figure>, ZooError> {
    let curves = [
        CurveFigure {
            stem: "learning_curves",
            curve: learning_curve,
            title: "Training: catcher reward per episode",
            y_label: "sum of r_catch per episode (training throws)",
            caption: "Learning curves: mean over seeds of the per-iteration mean training-episode \
                      r_catch (rolling mean over 10 iterations); band = the seeds' min..max",
        },
        CurveFigure {
            stem: "success_curves",
            curve: success_curve,
            title: "Training: catch success",
            y_label: "success rate of training episodes",
            caption: "Success curves: mean over seeds of the per-iteration success rate of \
                      finished training episodes (stochastic actions, the arm's training throws; \
                      rolling mean over 10 iterations); band = the seeds' min..max",
        },
    ];
    let mut figs = Vec::new();
    for f in curves {
        training_figure(spec, out, figures, &f)?;
        figs.push((f.stem.into(), f.caption.into()));
    }
    Ok(figs)
}

/// Draws `f`: per trained arm, the mean over its seeds' curves with their min..max band.
fn training_figure(
    spec: &Spec,
    out: &Path,
    figures: &Path,
    f: &CurveFigure,
) -> Result<(), ZooError> {
    let mut series = Vec::new();
    for arm in &spec.arms {
        let per_seed: Vec<Curve> = spec
            .seeds(arm)
            .iter()
            .map(|s| (f.curve)(&policy_run(out, arm, *s)?))
            .collect::<Result<_, _>>()?;
        series.push(seed_band(&arm.name, &per_seed));
    }
    plot::line_chart(
        &figures.join(f.stem),
        &LineChart {
            title: f.title.into(),
            x_label: "env steps".into(),
            y_label: f.y_label.into(),
            series,
        },
    )?;
    Ok(())
}

/// `## Figures`: each figure's PNG, caption and SVG link.
fn write_figure_list(md: &mut String, figs: &[Figure]) {
    let _ = writeln!(md, "## Figures\n");
    for (f, caption) in figs {
        let _ = writeln!(
            md,
            "![{f}](figures/{f}.png)\n\n{caption}. [SVG](figures/{f}.svg)\n"
        );
    }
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
