//! The stroboscopic samples as poincare.csv, streamed chunk by chunk: one row per sample, SI,
//! each value the shortest text that round-trips in the precision it was computed in.

use super::atomic::AtomicFile;
use super::csv::ParamColumns;
use crate::error::Result;
use crate::integrate::ensemble::{Instance, InstanceResult, Precision, Schedule};
use crate::model::equations::{STATE_COLUMNS, State};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Header of poincare.csv (the varied parameters' columns after `ic`).
pub fn poincare_header(cols: &ParamColumns) -> Vec<&'static str> {
    let mut h = vec!["omega_rad_s", "ic"];
    h.extend(&cols.names);
    h.extend(["n", "t_s"]);
    h.extend(STATE_COLUMNS);
    h
}

/// Writes the stroboscopic samples of one chunk of instances as rows of poincare.csv.
pub struct PoincareWriter {
    file: AtomicFile,
    precision: Precision,
    cols: ParamColumns,
    pub rows: u64,
}

impl PoincareWriter {
    pub fn create(dir: &Path, precision: Precision, cols: ParamColumns) -> Result<Self> {
        let mut file = AtomicFile::create(dir, "poincare.csv")?;
        file.write_str(&format!("{}\n", poincare_header(&cols).join(",")))?;
        Ok(PoincareWriter {
            file,
            precision,
            cols,
            rows: 0,
        })
    }

    pub fn write_chunk(
        &mut self,
        insts: &[Instance],
        results: &[InstanceResult],
        sched: &Schedule,
    ) -> Result<()> {
        for (inst, res) in insts.iter().zip(results) {
            self.write_instance(inst.omega, inst.ic, inst.cell, &res.samples, sched)?;
        }
        Ok(())
    }

    /// The rows of one instance (speed rad/s, IC, parameter cell) with samples `samples`.
    pub fn write_instance(
        &mut self,
        omega: f64,
        ic: u32,
        cell: u32,
        samples: &[State<f64>],
        sched: &Schedule,
    ) -> Result<()> {
        let text = self.rows_text(omega, ic, cell, 0, samples, sched);
        self.write_rows(&text, samples.len() as u64)
    }

    /// The text of `write_instance`'s rows for `samples`, the instance's from sample `first` on.
    /// It needs only `&self`: pieces of rows are formatted side by side on every core and written
    /// in order (formatting is most of the time here).
    pub fn rows_text(
        &self,
        omega: f64,
        ic: u32,
        cell: u32,
        first: usize,
        samples: &[State<f64>],
        sched: &Schedule,
    ) -> String {
        use std::fmt::Write as _;
        let f32p = self.precision == Precision::F32;
        let mut text = String::with_capacity(samples.len() * 320);
        let fields = self.cols.fields(cell);
        for (n, s) in (first..).zip(samples) {
            let t = (sched.transient_revs + n as u64) as f64 * std::f64::consts::TAU / omega;
            write!(text, "{omega},{ic}{fields},{n},{t}").unwrap();
            for v in s {
                // Shortest round-trip text of the value in the precision it was computed in.
                if f32p {
                    write!(text, ",{:e}", *v as f32).unwrap()
                } else {
                    write!(text, ",{v:e}").unwrap()
                }
            }
            text.push('\n');
        }
        text
    }

    /// Appends `rows` rows of `rows_text`.
    pub fn write_rows(&mut self, text: &str, rows: u64) -> Result<()> {
        self.file
            .writer()
            .write_all(text.as_bytes())
            .map_err(|e| self.file.error(e))?;
        self.rows += rows;
        Ok(())
    }

    pub fn commit(self) -> Result<PathBuf> {
        self.file.commit()
    }
}
