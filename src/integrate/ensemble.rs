//! What an ensemble is (instances, schedule) and what integrating one returns (samples, status),
//! independent of the backend that does the work.

use super::dop853::StepStats;
use super::loads::Loads;
use super::pairs::PairEnd;
use crate::model::config::{Config, ModelParams};
use crate::model::equations::State;
use serde::Serialize;

/// One independent rotor: a speed, an initial state and its own parameter values.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Instance {
    /// Shaft speed ω, rad/s.
    pub omega: f64,
    /// Index of the initial condition (0 for a single IC).
    pub ic: u32,
    /// Index of the parameter cell (0 unless the ensemble varies model parameters).
    pub cell: u32,
    /// State at t = 0 (SI), in model state order.
    pub state0: State<f64>,
    /// The instance's model values (the config's unless an ensemble varies them).
    pub params: ModelParams,
    /// Cage phase at t = 0, rad (0 for a run from rest; the carried phase for continuation).
    pub cage_phase0: f64,
}

impl Instance {
    /// An instance of `cfg` at speed `omega` (rad/s) from `state0`, cage phase 0.
    pub fn new(cfg: &Config, omega: f64, ic: u32, state0: State<f64>) -> Instance {
        Instance {
            omega,
            ic,
            cell: 0,
            state0,
            params: cfg.params(),
            cage_phase0: 0.0,
        }
    }

    /// This instance continued from `state` at the start of its revolution `rev`: the forcing
    /// is at phase 0 there, and the cage has turned by `rev` revolutions' worth (from the
    /// integer count, so that no time accumulates).
    pub fn continued(&self, state: State<f64>, rev: u64) -> Instance {
        let turned = crate::model::equations::cage_phase_at_rev(self.params.cage_ratio, rev);
        Instance {
            state0: state,
            cage_phase0: (self.cage_phase0 + turned).rem_euclid(std::f64::consts::TAU),
            ..self.clone()
        }
    }
}

/// The scale that makes a state dimensionless: the clearance for displacements, γω for
/// velocities (the separations of a Benettin run are measured in it).
pub fn scale(inst: &Instance) -> State<f64> {
    std::array::from_fn(|c| {
        if c < 6 {
            inst.params.gamma
        } else {
            inst.params.gamma * inst.omega
        }
    })
}

/// Consecutive runs of `insts` that share phase and ball tables (cage ratio and ball count), in
/// order: a backend builds its tables once per run.
pub fn table_groups(insts: &[Instance]) -> Vec<std::ops::Range<usize>> {
    let mut out: Vec<std::ops::Range<usize>> = Vec::new();
    for (i, inst) in insts.iter().enumerate() {
        match out.last_mut() {
            Some(r) if insts[r.start].params.table_key() == inst.params.table_key() => {
                r.end = i + 1
            }
            _ => out.push(i..i + 1),
        }
    }
    out
}

/// One axis of an initial-condition grid over state coordinate `coord` (a state index): N evenly
/// spaced values LO … HI (SI), both ends included.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Axis {
    pub coord: usize,
    pub lo: f64,
    pub hi: f64,
    pub n: usize,
}

impl Axis {
    pub fn value(&self, i: usize) -> f64 {
        grid_value(self.lo, self.hi, i, self.n)
    }
}

/// Value `i` of `n` evenly spaced from `lo` to `hi`: both ends exact, never outside [lo, hi],
/// finite for finite ends. (LO·(N−1−i) + HI·i)/(N−1) rounds decimal grids such as 1e-5..3e-5:3
/// to the values typed (LO + i·(HI−LO)/(N−1) gives 1.9999999999999998e-5); where its products
/// overflow (ends near ±1e308), each end is scaled down first.
pub fn grid_value(lo: f64, hi: f64, i: usize, n: usize) -> f64 {
    if n <= 1 || i == 0 {
        return lo;
    }
    if i >= n - 1 {
        return hi;
    }
    let (m, a, b) = ((n - 1) as f64, (n - 1 - i) as f64, i as f64);
    let v = (lo * a + hi * b) / m;
    let v = if v.is_finite() {
        v
    } else {
        lo / m * a + hi / m * b
    };
    v.clamp(lo, hi)
}

/// When to sample: integer steps per revolution, revolutions of transient, then record.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Schedule {
    /// Fixed-step RK4 steps per shaft revolution; the adaptive integrator evaluates the bearing
    /// loads at as many instants per revolution (from its dense output).
    pub steps_per_rev: u32,
    /// Revolutions integrated before the first sample.
    pub transient_revs: u64,
    /// Stroboscopic samples recorded: at t_n = (transient_revs + n)·2π/ω, n = 0 … record_revs−1.
    pub record_revs: u32,
}

/// Most RK4 steps per revolution: the phase tables (64 bytes a step in f64) stay near 67 MB, and
/// a step is then 2π/ω/2²⁰, far below any time scale of the model.
pub const MAX_STEPS_PER_REV: u32 = 1 << 20;
/// Most transient revolutions: 10⁹ is about a month of rotor time at 2000 rad/s.
pub const MAX_TRANSIENT_REVS: u64 = 1_000_000_000;
/// Most recorded revolutions per instance (and Lyapunov revolutions): 10⁷ samples are 1 GB of
/// one instance's states in f64.
pub const MAX_RECORD_REVS: u32 = 10_000_000;

impl Schedule {
    /// Revolutions actually integrated (the last sample ends the run).
    pub fn total_revs(&self) -> u64 {
        self.transient_revs + self.record_revs.max(1) as u64 - 1
    }

    /// Refuses a schedule outside the stated limits, naming the option: within them every count
    /// derived from it (steps, samples, bytes) fits in a u64 with room for 2³² instances.
    pub fn check(&self) -> crate::error::Result<()> {
        use crate::error::Error;
        if !(4..=MAX_STEPS_PER_REV).contains(&self.steps_per_rev) {
            return Err(Error::arg(
                "--steps-per-rev",
                format!(
                    "must be 4..={MAX_STEPS_PER_REV}, got {}",
                    self.steps_per_rev
                ),
            ));
        }
        if self.transient_revs > MAX_TRANSIENT_REVS {
            return Err(Error::arg(
                "--transient-revs",
                format!(
                    "must be at most {MAX_TRANSIENT_REVS}, got {}",
                    self.transient_revs
                ),
            ));
        }
        if !(1..=MAX_RECORD_REVS).contains(&self.record_revs) {
            return Err(Error::arg(
                "--record-revs",
                format!("must be 1..={MAX_RECORD_REVS}, got {}", self.record_revs),
            ));
        }
        Ok(())
    }
}

/// A state component this large (m or m/s) means the integration has diverged: the bearing gap
/// is micrometres, so no physical response comes within orders of magnitude of it.
pub const DIVERGED_SI: f64 = 1.0e3;

/// Whether a state is still a usable number (finite and below DIVERGED_SI).
pub fn is_sane(s: impl IntoIterator<Item = f64>) -> bool {
    s.into_iter().all(|v| v.abs() < DIVERGED_SI)
}

/// Outcome of one instance.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
#[serde(tag = "status")]
pub enum Status {
    Ok,
    /// During revolution `rev` (0-based) the state became NaN/inf or left |s_i| < DIVERGED_SI.
    Diverged {
        rev: u64,
    },
    /// Adaptive step size underflow at time t_s.
    StepUnderflow {
        t_s: f64,
    },
    /// Adaptive step limit hit at time t_s.
    StepLimit {
        t_s: f64,
    },
}

impl Status {
    pub fn is_ok(&self) -> bool {
        matches!(self, Status::Ok)
    }
    pub fn label(&self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Diverged { .. } => "diverged",
            Status::StepUnderflow { .. } => "step-underflow",
            Status::StepLimit { .. } => "step-limit",
        }
    }
}

/// Stroboscopic samples of one instance: `samples[n]` is the state at t_n (SI), and its bearing
/// loads over the record window. Empty unless the status is Ok: a failed instance reports no
/// numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct InstanceResult {
    pub status: Status,
    pub samples: Vec<State<f64>>,
    pub stats: StepStats,
    /// None when the record window has no instants (one sample) or the instance failed.
    pub loads: Option<Loads>,
    /// What the run's tail left (`Tracking`), where the engine followed one (boxed: most
    /// results of most runs have none).
    pub tail: Option<Box<Tail>>,
}

impl InstanceResult {
    pub fn failed(status: Status, stats: StepStats) -> Self {
        InstanceResult {
            status,
            samples: Vec::new(),
            stats,
            loads: None,
            tail: None,
        }
    }

    /// An ok result with room for `record` samples, to be filled.
    pub fn recording(record: u32) -> Self {
        InstanceResult {
            status: Status::Ok,
            samples: Vec::with_capacity(record as usize),
            stats: StepStats::default(),
            loads: None,
            tail: None,
        }
    }
}

/// What a pass follows beside each instance's run besides its record, in the same integration:
/// a tail of `revs` revolutions past the record's last sample (t_N), along which the reference
/// goes on (its x_p once a revolution continues the record for the 0–1 and ψ tests), its
/// Benettin partner starts at t_N (the first round of λ1), and the first `dense.revs` are
/// sampled at every step (the spectra). The record, its samples and loads are those of the run
/// without a tail. An engine that cannot leaves `InstanceResult::tail` empty, and the pass
/// integrates these after the record instead.
#[derive(Clone, Copy, Default)]
pub struct Tracking<'a> {
    /// Revolutions past the record (0: no tail).
    pub revs: u32,
    /// The partner's scaled separation d0 (in `scale`), renormalised after every
    /// revolution; None: no partner.
    pub pair_d0: Option<f64>,
    pub dense: Option<DenseWindow<'a>>,
}

/// x_p (m) at the start of every step of the first `revs` revolutions of the tail (at most the
/// tail), handed to `reduce` where it was integrated: a 64-revolution window is 16 384 values
/// an instance, too many to keep for a whole chunk.
#[derive(Clone, Copy)]
pub struct DenseWindow<'a> {
    pub revs: u32,
    pub reduce: &'a (dyn Fn(&Instance, &[f64]) -> DenseSpectrum + Sync),
}

/// What the tail of one instance left (`Tracking`).
#[derive(Clone, Debug, PartialEq)]
pub struct Tail {
    /// x_p (m) at the end of each tail revolution, while the state stayed sane.
    pub xp: Vec<f64>,
    /// The reference's state at the tail's end, SI.
    pub state: State<f64>,
    /// The Benettin partner's first round (false `ok` where the tail's reference failed).
    pub pair: Option<PairEnd>,
    pub dense: Option<DenseSpectrum>,
}

/// What a dense window leaves (analysis::summary makes it): its peak-to-peak x_p, its two
/// strongest spectral lines, and its amplitude spectrum up to a few ω/2π (the waterfall's).
#[derive(Clone, Debug, PartialEq)]
pub struct DenseSpectrum {
    /// max − min of x_p over the window, m.
    pub xp_pp: f64,
    /// (frequency Hz, amplitude m) of the two strongest lines (NaN where fewer).
    pub lines_hz: [(f64, f64); 2],
    /// (frequency / (ω/2π), amplitude m) up to the waterfall's highest order.
    pub low: Vec<(f64, f64)>,
}

/// Numeric precision of an integration path.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    F64,
    F32,
}
