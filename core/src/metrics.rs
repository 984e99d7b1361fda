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
}

impl MetricsWriter {
    /// Opens the metrics of run directory `run`. On resume, `keep_upto` drops rows of iterations
    /// after the checkpoint being resumed (they will be run again).
    pub fn open(run: &Path, keep_upto: Option<u64>) -> Result<Self> {
        let csv = run.join("metrics.csv");
        let mut header = None;
        if let Some(upto) = keep_upto
            && csv.exists()
        {
            let text = std::fs::read_to_string(&csv).map_err(|e| ZooError::Checkpoint {
                path: csv.clone(),
                reason: e.to_string(),
            })?;
            let mut lines = text.lines();
            if let Some(h) = lines.next() {
                header = Some(h.split(',').map(str::to_string).collect::<Vec<_>>());
                let mut kept = format!("{h}\n");
                for line in lines {
                    let it: Option<u64> = line.split(',').next().and_then(|v| v.parse().ok());
                    if it.is_some_and(|it| it <= upto) {
                        kept.push_str(line);
                        kept.push('\n');
                    }
                }
                write_atomic(&csv, kept.as_bytes())?;
            }
        }
        let tb = EventWriter::create(&run.join("tensorboard"))
            .map_err(|e| ZooError::io(run.join("tensorboard"), e))?;
        Ok(Self {
            csv,
            units: run.join("metrics_units.csv"),
            header,
            tb,
        })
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
