//! Per-iteration metrics: `metrics.csv` (a row per iteration), its units, and TensorBoard events.

use crate::algo::Scalar;
use crate::checkpoint::write_atomic;
use crate::error::{Result, ZooError};
use crate::tensorboard::EventWriter;
use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes a run's metrics.
pub struct MetricsWriter {
    csv: PathBuf,
    units: PathBuf,
    header: Option<Vec<String>>,
    tb: EventWriter,
    repaired: Option<String>,
}

impl MetricsWriter {
    /// Opens the metrics of run directory `run`. On resume from the checkpoint of iteration
    /// `keep_upto`, the file is audited against what the run trusts ([`audit`]): rows of
    /// iterations after the checkpoint are dropped (they will be run again), and a file that
    /// disagrees with the checkpoint or with its own columns is repaired (the original kept beside
    /// it as `metrics.csv.broken`, see [`MetricsWriter::repaired`]) or, where the columns cannot
    /// be known, refused with an error naming the file.
    pub fn open(run: &Path, keep_upto: Option<u64>) -> Result<Self> {
        let csv = run.join("metrics.csv");
        let units = run.join("metrics_units.csv");
        let mut header = None;
        let mut repaired = None;
        if let Some(upto) = keep_upto {
            if csv.exists() {
                let raw = std::fs::read(&csv).map_err(|e| ZooError::Checkpoint {
                    path: csv.clone(),
                    reason: e.to_string(),
                })?;
                let columns = std::fs::read_to_string(&units)
                    .ok()
                    .and_then(|t| unit_columns(&t));
                let a = audit(&String::from_utf8_lossy(&raw), columns.as_deref(), upto).map_err(
                    |reason| ZooError::Checkpoint {
                        path: csv.clone(),
                        reason,
                    },
                )?;
                if !a.problems.is_empty() {
                    // Nothing already written is lost: the file as it was goes beside it first.
                    let backup = free_name(&csv, "broken");
                    write_atomic(&backup, &raw)?;
                    repaired = Some(format!(
                        "{} disagrees with the checkpoint of iteration {upto}: {}; repaired: \
                         kept {} valid rows up to iteration {upto} under {} columns, the original \
                         is in {}",
                        csv.display(),
                        a.problems.join("; "),
                        a.rows,
                        a.header.len(),
                        backup.display()
                    ));
                }
                let mut kept = a.header.join(",");
                kept.push('\n');
                kept.push_str(&a.body);
                write_atomic(&csv, kept.as_bytes())?;
                header = Some(a.header);
            } else if upto > 0 {
                repaired = Some(format!(
                    "{} is missing: the rows of iterations 1..={upto} cannot be recovered; it \
                     starts again at iteration {}",
                    csv.display(),
                    upto + 1
                ));
            }
        }
        let tb = EventWriter::create(&run.join("tensorboard"))
            .map_err(|e| ZooError::io(run.join("tensorboard"), e))?;
        Ok(Self {
            csv,
            units,
            header,
            tb,
            repaired,
        })
    }

    /// What [`MetricsWriter::open`] found wrong with the file it resumed and did about it, if
    /// anything (for a warning).
    #[must_use]
    pub fn repaired(&self) -> Option<&str> {
        self.repaired.as_deref()
    }

    /// Appends one iteration's row (and TensorBoard event). The first row fixes the columns; a later
    /// scalar not among them is left out of the CSV (it still reaches TensorBoard).
    pub fn write(&mut self, iteration: u64, env_steps: u64, scalars: &[Scalar]) -> Result<()> {
        if self.header.is_none() {
            let mut h = vec!["iteration".to_string()];
            h.extend(scalars.iter().map(|s| s.name.clone()));
            let mut f = std::fs::File::create(&self.csv).map_err(|e| ZooError::io(&self.csv, e))?;
            writeln!(f, "{}", h.join(",")).map_err(|e| ZooError::io(&self.csv, e))?;
            let mut units = String::from("column,unit\niteration,1\n");
            for s in scalars {
                units.push_str(&format!("{},{}\n", s.name, s.unit));
            }
            write_atomic(&self.units, units.as_bytes())?;
            self.header = Some(h);
        }
        let header = self.header.as_ref().expect("header set");
        let mut row = vec![iteration.to_string()];
        for col in &header[1..] {
            let v = scalars.iter().find(|s| &s.name == col).map(|s| s.value);
            row.push(match v {
                Some(v) if v.is_finite() => format!("{v}"),
                _ => String::new(),
            });
        }
        let mut f = OpenOptions::new()
            .append(true)
            .open(&self.csv)
            .map_err(|e| ZooError::io(&self.csv, e))?;
        writeln!(f, "{}", row.join(",")).map_err(|e| ZooError::io(&self.csv, e))?;
        self.tb
            .scalars(
                env_steps as i64,
                scalars
                    .iter()
                    .filter(|s| s.value.is_finite())
                    .map(|s| (s.name.as_str(), s.value as f32)),
            )
            .map_err(|e| ZooError::io(self.tb.path(), e))
    }
}

/// The column names of a `metrics_units.csv` text (`column,unit` then one row per column), or
/// `None` when it is not one.
fn unit_columns(text: &str) -> Option<Vec<String>> {
    let mut lines = text.lines();
    if lines.next()? != "column,unit" {
        return None;
    }
    let cols: Vec<String> = lines
        .map(|l| l.rsplit_once(',').map(|(c, _)| c.to_string()))
        .collect::<Option<_>>()?;
    (cols.first().map(String::as_str) == Some("iteration")).then_some(cols)
}

/// `path` with `.{suffix}` appended, or `.{suffix}.1`, `.{suffix}.2`, ... where that exists.
fn free_name(path: &Path, suffix: &str) -> PathBuf {
    let base = format!("{}.{suffix}", path.display());
    let mut candidate = PathBuf::from(&base);
    let mut k = 1;
    while candidate.exists() {
        candidate = PathBuf::from(format!("{base}.{k}"));
        k += 1;
    }
    candidate
}

/// What a resume keeps of a `metrics.csv` ([`audit`]).
#[derive(Debug, PartialEq)]
pub struct Audit {
    /// The columns the resumed run writes under.
    pub header: Vec<String>,
    /// The rows kept, each ending in a newline.
    pub body: String,
    /// How many rows were kept.
    pub rows: usize,
    /// What disagreed (empty when the file was sound and only rows after the checkpoint, which
    /// are run again, were dropped).
    pub problems: Vec<String>,
}

/// Audits `text`, a run's `metrics.csv`, for a resume from the checkpoint of iteration `upto`.
///
/// What it trusts: `columns` (from `metrics_units.csv`, written atomically with the first row),
/// when known, else the file's own header if it looks like one (`iteration,...`); a row counts
/// when it is complete (ends in a newline), has one value per column, and its iteration (first
/// value) is larger than the previous row's. Kept: the rows that count up to iteration `upto`.
/// A problem is each thing that disagrees: a header that is cut or differs from `columns`, rows
/// that do not count, or a last kept iteration short of `upto`. Without `columns` and without a
/// header to trust, the columns cannot be known: an error saying so.
pub fn audit(
    text: &str,
    columns: Option<&[String]>,
    upto: u64,
) -> std::result::Result<Audit, String> {
    let mut problems = Vec::new();
    let (complete, partial) = match text.rfind('\n') {
        Some(i) => (&text[..=i], &text[i + 1..]),
        None => ("", text),
    };
    let lines: Vec<&str> = complete.lines().collect();
    let fields = |l: &str| l.split(',').map(str::to_string).collect::<Vec<_>>();
    let is_row = |l: &str, width: usize| {
        let v: Vec<&str> = l.split(',').collect();
        v.len() == width && v[0].parse::<u64>().is_ok()
    };
    // Where the rows start: after the header, or at the first line when the header is gone and
    // the first line is already a row.
    let (header, from) = match (columns, lines.first()) {
        (Some(cols), Some(h)) if fields(h) == cols => (cols.to_vec(), 1),
        (Some(cols), found) => {
            let from = usize::from(found.is_some_and(|h| !is_row(h, cols.len())));
            problems.push(match found {
                Some(h) if from == 1 => format!(
                    "its header has {} columns ({}) where the run writes {} (metrics_units.csv)",
                    fields(h).len(),
                    abbreviate(h),
                    cols.len()
                ),
                Some(_) => "its header is missing".to_string(),
                None => format!("its header is cut ({})", abbreviate(partial)),
            });
            (cols.to_vec(), from)
        }
        (None, Some(h)) if fields(h).len() >= 2 && fields(h)[0] == "iteration" => (fields(h), 1),
        (None, found) => {
            return Err(format!(
                "its header ({}) is not a metrics header, and metrics_units.csv, which names the \
                 run's columns, is missing or malformed, so its rows cannot be trusted; move \
                 metrics.csv aside to resume with a fresh one",
                abbreviate(found.copied().unwrap_or(partial))
            ));
        }
    };
    if !lines.is_empty() && !partial.is_empty() {
        problems.push(format!("its last line is cut ({})", abbreviate(partial)));
    }
    let (mut body, mut rows, mut bad) = (String::new(), 0usize, 0usize);
    let (mut last, mut kept_last) = (None::<u64>, 0u64);
    for line in &lines[from.min(lines.len())..] {
        let values: Vec<&str> = line.split(',').collect();
        match values[0].parse::<u64>() {
            Ok(it) if values.len() == header.len() && last.is_none_or(|l| it > l) => {
                last = Some(it);
                if it <= upto {
                    body.push_str(line);
                    body.push('\n');
                    rows += 1;
                    kept_last = it;
                }
            }
            _ => bad += 1,
        }
    }
    if bad > 0 {
        problems.push(format!(
            "{bad} rows have not {} values or not an iteration after the previous row's",
            header.len()
        ));
    }
    if kept_last < upto {
        problems.push(format!(
            "its rows end at iteration {kept_last}, the checkpoint is at iteration {upto}"
        ));
    }
    Ok(Audit {
        header,
        body,
        rows,
        problems,
    })
}

/// `text` for a message: at most 60 characters, quoted.
fn abbreviate(text: &str) -> String {
    let short: String = text.chars().take(60).collect();
    if short.len() < text.len() {
        format!("{short:?}...")
    } else {
        format!("{short:?}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cols(n: usize) -> Vec<String> {
        let mut c = vec!["iteration".to_string()];
        c.extend((1..n).map(|k| format!("c{k}")));
        c
    }

    fn rows(iterations: std::ops::RangeInclusive<u64>, width: usize) -> String {
        iterations
            .map(|it| {
                let mut v = vec![it.to_string()];
                v.extend((1..width).map(|k| format!("{}", it * 10 + k as u64)));
                v.join(",") + "\n"
            })
            .collect()
    }

    #[test]
    fn a_sound_file_keeps_its_rows_up_to_the_checkpoint_without_a_problem() {
        let c = cols(3);
        let text = format!("{}\n{}", c.join(","), rows(1..=5, 3));
        for known in [Some(c.as_slice()), None] {
            let a = audit(&text, known, 3).unwrap();
            assert_eq!(a.header, c);
            assert_eq!(a.body, rows(1..=3, 3));
            assert_eq!(a.rows, 3);
            assert!(a.problems.is_empty(), "{:?}", a.problems);
        }
    }

    /// Issue 37: the header cut, then rows of the full width appended under it: the header comes
    /// back from metrics_units.csv and the full rows are kept; rows of the cut width are not.
    #[test]
    fn a_cut_header_is_restored_from_the_units_and_rows_of_another_width_are_dropped() {
        let c = cols(4);
        let text = format!("iteration,c1\n1,11\n{}", rows(2..=4, 4));
        let a = audit(&text, Some(&c), 4).unwrap();
        assert_eq!(a.header, c);
        assert_eq!(a.body, rows(2..=4, 4));
        let all = a.problems.join("; ");
        assert!(all.contains("header has 2 columns"), "{all}");
        assert!(all.contains("1 rows have not 4 values"), "{all}");
        // Without the units there is nothing to trust but a header that is one, and this one
        // does not fit its rows: the later rows are bad, and the run stops short of the
        // checkpoint.
        let a = audit(&text, None, 4).unwrap();
        assert_eq!(a.header, vec!["iteration", "c1"]);
        assert_eq!(a.body, "1,11\n");
        assert!(
            a.problems
                .join("; ")
                .contains("rows end at iteration 1, the checkpoint is at iteration 4"),
            "{:?}",
            a.problems
        );
    }

    #[test]
    fn a_file_cut_inside_its_header_or_with_the_header_gone_is_repaired_from_the_units() {
        let c = cols(3);
        let a = audit("itera", Some(&c), 2).unwrap();
        assert_eq!((a.header.clone(), a.rows), (c.clone(), 0));
        let all = a.problems.join("; ");
        assert!(
            all.contains("header is cut") && all.contains("end at iteration 0"),
            "{all}"
        );
        // The header line gone, the rows intact: the first line is a row, kept.
        let a = audit(&rows(1..=2, 3), Some(&c), 2).unwrap();
        assert_eq!(a.body, rows(1..=2, 3));
        assert_eq!(a.problems, vec!["its header is missing".to_string()]);
    }

    #[test]
    fn a_cut_last_line_and_rows_short_of_the_checkpoint_are_problems() {
        let c = cols(3);
        let text = format!("{}\n{}4,4", c.join(","), rows(1..=3, 3));
        let a = audit(&text, Some(&c), 4).unwrap();
        assert_eq!(a.body, rows(1..=3, 3));
        let all = a.problems.join("; ");
        assert!(all.contains("last line is cut (\"4,4\")"), "{all}");
        assert!(
            all.contains("end at iteration 3, the checkpoint is at iteration 4"),
            "{all}"
        );
        // Iterations that go back are not trusted either.
        let text = format!("{}\n{}{}", c.join(","), rows(1..=3, 3), rows(2..=2, 3));
        let a = audit(&text, Some(&c), 3).unwrap();
        assert_eq!(a.body, rows(1..=3, 3));
        assert_eq!(a.problems.len(), 1, "{:?}", a.problems);
    }

    #[test]
    fn without_units_or_a_header_the_file_is_refused() {
        let e = audit("garbage\n1,2,3\n", None, 1).unwrap_err();
        assert!(e.contains("metrics_units.csv") && e.contains("move"), "{e}");
        assert!(audit("", None, 1).is_err());
    }

    #[test]
    fn the_units_file_names_the_columns() {
        let units = "column,unit\niteration,1\nenv_steps,steps\nwall_s,s\n";
        assert_eq!(
            unit_columns(units),
            Some(vec![
                "iteration".into(),
                "env_steps".into(),
                "wall_s".into()
            ])
        );
        assert_eq!(unit_columns("column,unit\nenv_steps,steps\n"), None);
        assert_eq!(unit_columns("iteration,1\n"), None);
    }
}
