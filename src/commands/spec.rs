//! What a sweep is asked to do: the speed grid, the initial conditions, the engine settings, the
//! analysis and outputs, with the validation that refuses a spec before any file is touched.

use crate::engine::backend::{EngineSpec, Method};
use crate::error::{Error, Result};
use crate::integrate::ensemble::{Axis, Instance, MAX_RECORD_REVS, Precision};
use crate::model::config::{Config, ModelParams, PARAMS};
use crate::model::equations::State;
use crate::report::columnar::Format;
use crate::report::parts::Shard;
use serde::Serialize;
use std::path::PathBuf;

/// Sweeps larger than this are refused outright (instance indices are 32-bit on the GPU).
pub const MAX_INSTANCES: u64 = u32::MAX as u64;

/// Fastest shaft speed accepted, rad/s (9.5·10⁶ rpm): far above any rolling bearing's (a
/// spindle bearing's speed limit, DN ≈ 3·10⁶ mm·rpm, is about 3·10⁴ rad/s for a 10 mm bore), so
/// that only a typo of orders of magnitude is refused.
pub const MAX_SPEED_RAD_S: f64 = 1e6;

/// Refuses a shaft speed `w` (rad/s) that is not positive, finite and at most MAX_SPEED_RAD_S,
/// naming the option `arg`.
pub fn check_speed(arg: &str, w: f64) -> Result<()> {
    if w.is_finite() && w > 0.0 && w <= MAX_SPEED_RAD_S {
        return Ok(());
    }
    Err(Error::arg(
        arg,
        format!("must be a shaft speed above 0 and at most {MAX_SPEED_RAD_S:e} rad/s, got {w}"),
    ))
}

/// An inclusive speed grid LO, LO+STEP, … ≤ HI (rad/s).
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct SpeedGrid {
    pub lo: f64,
    pub hi: f64,
    pub step: f64,
    pub count: usize,
}

impl SpeedGrid {
    /// A grid of the single speed `omega`.
    pub fn single(omega: f64) -> SpeedGrid {
        SpeedGrid {
            lo: omega,
            hi: omega,
            step: 1.0,
            count: 1,
        }
    }

    /// The i-th speed, computed from the index (never by accumulating STEP).
    pub fn speed(&self, i: usize) -> f64 {
        self.lo + i as f64 * self.step
    }
}

/// Which way a continuation follows the speed grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Continuation {
    Up,
    Down,
    Both,
}

/// One direction of a continuation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    Up,
    Down,
}

impl Direction {
    pub fn name(&self) -> &'static str {
        match self {
            Direction::Up => "up",
            Direction::Down => "down",
        }
    }
}

/// One model parameter varied across the ensemble: its config key and its values (SI).
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct ParamSweep {
    pub key: String,
    pub values: Vec<f64>,
}

impl ParamSweep {
    /// The parameter's TOML path, e.g. `bearing.gamma` (report::units names it by that).
    pub fn path(&self) -> String {
        let section = PARAMS
            .iter()
            .find(|p| p.0 == self.key)
            .map(|p| p.1)
            .expect("parsed keys are in PARAMS");
        format!("{section}.{}", self.key)
    }

    /// The CSV column of this parameter: its key and SI unit, e.g. `gamma_m`.
    pub fn column(&self) -> &'static str {
        PARAMS
            .iter()
            .find(|p| p.0 == self.key)
            .map(|p| p.2)
            .expect("parsed keys are in PARAMS")
    }
}

/// One combination of the varied parameters' values, and the model values it gives.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    pub values: Vec<f64>,
    pub params: ModelParams,
}

/// Speeds and the two axes of basin maps requested with a sweep.
#[derive(Clone, Debug, Default)]
pub struct BasinRequest {
    pub speeds: Vec<f64>,
    pub axes: Option<(Axis, Axis)>,
}

/// Everything a sweep needs to know.
#[derive(Clone, Debug)]
pub struct SweepSpec {
    pub speeds: SpeedGrid,
    pub ics: Vec<State<f64>>,
    /// Model parameters varied per instance (empty: every instance has the config's values).
    pub params: Vec<ParamSweep>,
    pub engine: EngineSpec,
    pub out: PathBuf,
    /// Replace another run's files in `out` (--force) instead of refusing the folder.
    pub force: bool,
    /// Continue from the checkpoint in `out` (--resume).
    pub resume: bool,
    /// Compute only this shard's instances (--shard I/N or a Slurm array task); merge writes
    /// the files.
    pub shard: Option<Shard>,
    /// Instances per chunk, which is also a checkpoint part (--chunk); None: the engine's.
    pub chunk: Option<u64>,
    /// Format of the sample, summary and map tables (--format).
    pub format: Format,
    pub quiet: bool,
    /// Revolutions of the Benettin run per instance; None skips the whole analysis.
    pub lyapunov_revs: Option<u32>,
    /// Longest a Benettin run is extended to while its verdict is open (revolutions).
    pub lyapunov_max_revs: u32,
    /// Latest revolution a record may start at while its instance settles
    /// (commands::settling).
    pub max_transient_revs: u64,
    /// State index (a displacement, 0..6) on the bifurcation diagram's vertical axis.
    pub diagram: usize,
    /// Follow the speeds up and/or down, each speed starting from the last one's final state.
    pub continuation: Option<Continuation>,
    /// Basin maps to make after the sweep and link from its report.
    pub basins: BasinRequest,
    /// A regime map (`gpusweep map`): the pass keeps its per-instance results for map.csv and
    /// writes no samples, tables or plots of its own (a 10⁶-cell map's samples would be ~60 GB).
    pub map: bool,
    /// Also keep every sample in memory as columns (`SweepOutcome::samples`): for a library
    /// caller that takes them without reading poincare.csv back (the Python module). No option
    /// of the command line sets it; it changes no file.
    pub keep_samples: bool,
    /// The files this command reads (its --config, its --ics file): never removed by --force.
    pub reads: Vec<PathBuf>,
}

impl SweepSpec {
    /// An analysed run with no continuation, linked basins or map output (what basin and map
    /// start from); the Lyapunov run lengths are (first run, longest extension).
    pub fn analysed(
        speeds: SpeedGrid,
        ics: Vec<State<f64>>,
        params: Vec<ParamSweep>,
        engine: EngineSpec,
        lyap: (u32, u32),
        out: PathBuf,
        quiet: bool,
    ) -> SweepSpec {
        SweepSpec {
            speeds,
            ics,
            params,
            engine,
            out,
            force: false,
            resume: false,
            shard: None,
            chunk: None,
            format: Format::Auto,
            quiet,
            lyapunov_revs: Some(lyap.0),
            lyapunov_max_revs: lyap.1,
            max_transient_revs: crate::analysis::summary::MAX_TRANSIENT_REVS,
            diagram: 2,
            continuation: None,
            basins: BasinRequest::default(),
            map: false,
            keep_samples: false,
            reads: Vec::new(),
        }
    }

    pub fn instance_count(&self) -> u64 {
        self.speeds.count as u64 * self.cell_count() * self.ics.len() as u64
    }

    /// Parameter combinations per speed (1 without --param).
    pub fn cell_count(&self) -> u64 {
        self.params.iter().map(|p| p.values.len() as u64).product()
    }

    /// Instances per speed: every parameter cell times every initial condition.
    pub fn per_speed(&self) -> u64 {
        self.cell_count() * self.ics.len() as u64
    }

    /// Every parameter combination (the first --param varies slowest), each value validated
    /// like a config value; the error names the parameter.
    pub fn cells(&self, cfg: &Config) -> Result<Vec<Cell>> {
        let mut cells = vec![Cell {
            values: Vec::new(),
            params: cfg.params(),
        }];
        let mut configs = vec![cfg.clone()];
        for p in &self.params {
            let (mut next, mut next_cfg) = (Vec::new(), Vec::new());
            for (cell, c) in cells.iter().zip(&configs) {
                for &v in &p.values {
                    let changed = c
                        .with_value(&p.key, v)
                        .map_err(|e| Error::arg("--param", format!("{}={v}: {e}", p.key)))?;
                    let values = cell.values.iter().copied().chain([v]).collect();
                    next.push(Cell {
                        values,
                        params: changed.params(),
                    });
                    next_cfg.push(changed);
                }
            }
            (cells, configs) = (next, next_cfg);
        }
        Ok(cells)
    }

    /// The varied parameters' values of cell `c` (first --param slowest), without validation.
    pub fn cells_values(&self, c: usize) -> Vec<f64> {
        let mut rest = c;
        let mut out = vec![0.0; self.params.len()];
        for (k, p) in self.params.iter().enumerate().rev() {
            out[k] = p.values[rest % p.values.len()];
            rest /= p.values.len();
        }
        out
    }

    /// Instance `idx` of the ensemble: speeds vary slowest, then parameter cells, then initial
    /// conditions.
    pub fn instance(&self, cfg: &Config, cells: &[Cell], idx: u64) -> Instance {
        let n_ic = self.ics.len() as u64;
        let (si, ci, ii) = (
            (idx / self.per_speed()) as usize,
            ((idx / n_ic) % cells.len() as u64) as usize,
            (idx % n_ic) as usize,
        );
        let mut inst = Instance::new(cfg, self.speeds.speed(si), ii as u32, self.ics[ii]);
        inst.cell = ci as u32;
        inst.params = cells[ci].params;
        inst
    }

    /// Rejects settings that cannot produce a result, before any file is touched.
    pub fn validate(&self) -> Result<()> {
        let e = &self.engine;
        e.sched.check()?;
        check_lyapunov_revs(self.lyapunov_revs, self.lyapunov_max_revs)?;
        if !self.basins.speeds.is_empty()
            && (self.basins.axes.is_none()
                || self.lyapunov_revs.is_none()
                || self.continuation.is_some())
        {
            return Err(Error::arg(
                "--basin-speeds",
                "needs --basin-x and --basin-y, the analysis, and no --continuation",
            ));
        }
        for &w in &self.basins.speeds {
            check_speed("--basin-speeds", w)?;
        }
        if let Some(l) = self.lyapunov_revs
            && (l < 20 || l % 10 != 0)
        {
            return Err(Error::arg(
                "--lyapunov-revs",
                format!(
                    "must be a multiple of 10 and >= 20 (10 equal blocks for the error \
                            estimate), got {l}"
                ),
            ));
        }
        if self.continuation.is_some() && (self.shard.is_some_and(|s| s.count > 1) || self.resume) {
            let opt = if self.resume { "--resume" } else { "--shard" };
            return Err(Error::arg(
                opt,
                "a continuation is one chain per initial condition through every speed in turn, so \
                    it is neither split into shards nor checkpointed",
            ));
        }
        if !self.basins.speeds.is_empty() && self.shard.is_some_and(|s| s.count > 1) {
            return Err(Error::arg(
                "--shard",
                "cannot be combined with --basin-speeds: map those basins with `gpusweep basin \
                    --shard` and merge them on their own",
            ));
        }
        if self.continuation.is_some() && e.devices.is_some() {
            return Err(Error::arg(
                "--devices",
                "a continuation follows its chains speed by speed on one device",
            ));
        }
        if self.chunk == Some(0) {
            return Err(Error::arg("--chunk", "must be >= 1 instance"));
        }
        if self.resume && self.force {
            return Err(Error::arg(
                "--resume",
                "cannot be combined with --force (which would clear the checkpoint)",
            ));
        }
        if e.method == Method::Adaptive {
            if e.precision == Some(Precision::F32) {
                return Err(Error::arg(
                    "--precision",
                    "the adaptive reference integrator runs in f64 only",
                ));
            }
            for (name, v) in [("--rtol", e.tol.rtol), ("--atol", e.tol.atol)] {
                if !(v.is_finite() && v > 0.0 && v < 1.0) {
                    return Err(Error::arg(name, format!("must be in (0, 1), got {v}")));
                }
            }
        }
        self.validate_size()
    }

    /// Refuses ensembles whose bookkeeping alone would not fit in memory.
    fn validate_size(&self) -> Result<()> {
        // Checked: a product of --param value counts can exceed any integer.
        let n = self
            .params
            .iter()
            .try_fold(
                (self.speeds.count as u64).checked_mul(self.ics.len() as u64),
                |n, p| n.map(|n| n.checked_mul(p.values.len() as u64)),
            )
            .flatten()
            .unwrap_or(u64::MAX);
        if n > MAX_INSTANCES {
            return Err(Error::arg(
                "--speeds",
                format!("{n} instances exceed the limit of {MAX_INSTANCES}"),
            ));
        }
        // Resident memory per instance: its description and status (samples are streamed out).
        let need = n.saturating_mul(size_of::<Instance>() as u64 + 64);
        if let Some(avail) = available_memory()
            && need > avail / 2
        {
            let gib = |b: u64| b as f64 / 1073741824.0;
            return Err(Error::arg(
                "--speeds",
                format!(
                    "{n} instances need about {:.1} GiB of memory for their bookkeeping, more \
                            than half of the {:.1} GiB available; use a coarser STEP or fewer ICs",
                    gib(need),
                    gib(avail)
                ),
            ));
        }
        Ok(())
    }
}

/// Refuses Lyapunov lengths beyond the stated limit (`MAX_RECORD_REVS`, like the samples).
pub fn check_lyapunov_revs(revs: Option<u32>, max_revs: u32) -> Result<()> {
    for (name, v) in [
        ("--lyapunov-revs", revs.unwrap_or(0)),
        ("--lyapunov-max-revs", max_revs),
    ] {
        if v > MAX_RECORD_REVS {
            return Err(Error::arg(
                name,
                format!("must be at most {MAX_RECORD_REVS}, got {v}"),
            ));
        }
    }
    Ok(())
}

/// MemAvailable from /proc/meminfo, bytes (None where unknown).
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}
