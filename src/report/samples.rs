//! The stroboscopic samples as poincare.csv, streamed chunk by chunk: one row per sample, SI,
//! each value the shortest text that round-trips in the precision it was computed in.

use super::atomic::AtomicFile;
use super::csv::ParamColumns;
use crate::error::Result;
use crate::integrate::ensemble::{Instance, InstanceResult, Precision, Schedule};
use crate::model::equations::{DIM, STATE_COLUMNS, State};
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

/// The time of sample `n` (s): t_n = (transient_revs + n)·2π/ω, the one formula of the CSV, the
/// Parquet file and the in-memory columns.
pub fn sample_time(sched: &Schedule, n: usize, omega: f64) -> f64 {
    (sched.transient_revs + n as u64) as f64 * std::f64::consts::TAU / omega
}

/// The samples as columns in poincare.csv's order and units (omega, ic, the varied
/// parameters, n, t, the state): a Parquet row group, or every sample of a run for a library
/// caller that takes them in memory (`SweepSpec::keep_samples`, the Python module).
#[derive(Clone, Debug, Default)]
pub struct SampleColumns {
    /// Shaft speed, rad/s.
    pub omega: Vec<f64>,
    /// Initial-condition index.
    pub ic: Vec<i64>,
    /// The varied parameters' values, SI, one column per parameter.
    pub params: Vec<Vec<f64>>,
    /// Sample index from the first recorded revolution.
    pub n: Vec<i64>,
    /// Sample time, s.
    pub t: Vec<f64>,
    /// The DIM state columns (m, m/s), as computed (f32 values held exactly in f64).
    pub state: Vec<Vec<f64>>,
}

impl SampleColumns {
    /// Empty columns for `params` varied parameters.
    pub fn new(params: usize) -> Self {
        SampleColumns {
            params: vec![Vec::new(); params],
            state: vec![Vec::new(); DIM],
            ..Default::default()
        }
    }

    /// Appends sample `n` (state `s`) of an instance at `omega` from IC `ic` whose parameters
    /// are `params`.
    pub fn push(
        &mut self,
        omega: f64,
        ic: u32,
        params: &[f64],
        n: usize,
        s: &State<f64>,
        sched: &Schedule,
    ) {
        self.omega.push(omega);
        self.ic.push(ic as i64);
        for (col, v) in self.params.iter_mut().zip(params) {
            col.push(*v);
        }
        self.n.push(n as i64);
        self.t.push(sample_time(sched, n, omega));
        for (col, v) in self.state.iter_mut().zip(s) {
            col.push(*v);
        }
    }

    /// Appends every sample of one instance.
    pub fn push_instance(
        &mut self,
        omega: f64,
        ic: u32,
        params: &[f64],
        samples: &[State<f64>],
        sched: &Schedule,
    ) {
        for (n, s) in samples.iter().enumerate() {
            self.push(omega, ic, params, n, s, sched);
        }
    }

    pub fn rows(&self) -> usize {
        self.omega.len()
    }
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
            let t = sample_time(sched, n, omega);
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
