//! `gpusweep orbit`: one instance in detail — its Poincaré map, a densely sampled window of the
//! steady state, time history, phase portrait, journal and disk orbits, bearing contact forces,
//! amplitude spectrum, and its motion class with the largest Lyapunov exponent (CPU, f64 RK4); with
//! --lyapunov-spectrum the leading exponents, on the CPU or in the GPU kernel.

use super::settling::{Batch, Rule, settle};
use crate::analysis::lyapunov_spectrum::{MAX_EXPONENTS, SpectrumEstimate, model_spectrum};
use crate::analysis::spectrum::{amplitude_spectrum, dominant_lines};
use crate::analysis::summary::scale;
use crate::analysis::summary::{self, AnalysisSettings, Summary};
use crate::analysis::torus::ball_pass_phase;
use crate::engine::backend::Engine;
use crate::engine::cpu::CpuEngine;
use crate::engine::gpu::device::{Gpu, GpuApi};
use crate::engine::gpu::engine::GpuEngine;
use crate::error::{Error, Result};
use crate::integrate::ensemble::{Instance, InstanceResult, Precision, Schedule, Tracking};
use crate::integrate::fixed;
use crate::integrate::loads::Loads;
use crate::model::config::Config;
use crate::model::equations::{State, XP};
use crate::report::figures::{OrbitPlots, write_orbit_plots};
use crate::report::samples::PoincareWriter;
use crate::report::{atomic, csv};
use std::path::PathBuf;
use std::sync::atomic::AtomicU64;

/// Where `orbit` computes the Lyapunov spectrum.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpectrumBackend {
    /// analysis::lyapunov_spectrum::model_spectrum: f64, Householder QR.
    Cpu,
    /// The kernel's spectrum mode (GpuEngine::lyapunov_spectrum), f64 where the adapter offers
    /// it, else f32.
    Gpu,
}

#[derive(Clone, Debug)]
pub struct OrbitSpec {
    /// Shaft speed, rad/s.
    pub omega: f64,
    pub ic: State<f64>,
    pub sched: Schedule,
    /// Revolutions of the densely sampled window (every RK4 step) after the Poincaré samples.
    pub dense_revs: u64,
    /// Revolutions of the dense window the time history and the contact forces show (the
    /// first ones; the spectrum uses all `dense_revs`).
    pub plot_revs: u64,
    /// The spectrum plot in dB re 1 μm (else linear, μm).
    pub spectrum_db: bool,
    pub lyapunov_revs: u32,
    /// Longest the Lyapunov run is extended to while its verdict is open.
    pub lyapunov_max_revs: u32,
    /// Latest revolution the record may start at while the response settles (as a sweep's).
    pub max_transient_revs: u64,
    /// Leading Lyapunov exponents from the variational equations (0: none; 1..=12), over
    /// `lyapunov_max_revs` revolutions.
    pub lyapunov_spectrum: usize,
    pub spectrum_backend: SpectrumBackend,
    /// The graphics API of the spectrum's GPU adapter (--gpu-backend).
    pub gpu_api: GpuApi,
    pub out: PathBuf,
    /// Replace another run's files in `out` (--force) instead of refusing the folder.
    pub force: bool,
    /// The files this command reads (its --config): never removed by --force.
    pub reads: Vec<PathBuf>,
    /// No estimate line on stderr.
    pub quiet: bool,
}

impl OrbitSpec {
    fn validate(&self) -> Result<()> {
        super::spec::check_speed("--speed", self.omega)?;
        if self.dense_revs == 0 || self.dense_revs > 4096 {
            return Err(Error::arg(
                "--dense-revs",
                format!("must be 1..=4096, got {}", self.dense_revs),
            ));
        }
        if self.plot_revs == 0 || self.plot_revs > self.dense_revs {
            return Err(Error::arg(
                "--plot-revs",
                format!(
                    "must be 1..=--dense-revs ({}), got {}",
                    self.dense_revs, self.plot_revs
                ),
            ));
        }
        self.sched.check()?;
        if self.lyapunov_spectrum > MAX_EXPONENTS {
            return Err(Error::arg(
                "--lyapunov-spectrum",
                format!(
                    "must be 0..={MAX_EXPONENTS} (the state's dimension), got {}",
                    self.lyapunov_spectrum
                ),
            ));
        }
        super::spec::check_lyapunov_revs(Some(self.lyapunov_revs), self.lyapunov_max_revs)?;
        if self.lyapunov_revs < 20 || !self.lyapunov_revs.is_multiple_of(10) {
            return Err(Error::arg(
                "--lyapunov-revs",
                format!(
                    "must be a multiple of 10 and >= 20, got {}",
                    self.lyapunov_revs
                ),
            ));
        }
        Ok(())
    }
}

/// What `orbit` found, written as orbit.json.
#[derive(Clone, Debug, serde::Serialize)]
pub struct OrbitRecord {
    pub omega_rad_s: f64,
    pub motion: String,
    pub period: u32,
    /// Separated pieces of the Poincaré set (summary.csv's `pieces`).
    pub pieces: u32,
    /// The tests that decided the class (summary.csv's decided_by).
    pub decided_by: String,
    pub psi_cover: u32,
    pub psi_roughness: Option<f64>,
    pub lyapunov_1_s: Option<f64>,
    pub lyapunov_std_err_1_s: Option<f64>,
    /// The leading exponents from the variational equations, 1/s (with --lyapunov-spectrum).
    pub lyapunov_spectrum_1_s: Option<Vec<f64>>,
    pub lyapunov_spectrum_std_err_1_s: Option<Vec<f64>>,
    pub lyapunov_spectrum_revs: Option<u32>,
    /// Where and how the spectrum was computed (backend, precision, adapter).
    pub lyapunov_spectrum_by: Option<String>,
    /// Strongest lines of the dense x_p spectrum: (frequency / (ω/2π), amplitude m).
    pub spectrum_lines: Vec<(f64, f64)>,
    pub ball_pass_per_rev: f64,
    /// Revolutions before the record's first sample (the schedule's transient, or more where
    /// the response took longer to settle), and the settling evidence (summary.csv's columns).
    pub transient_revs: u64,
    pub settled: bool,
    pub settling: String,
    /// Bearing loads over the record window (the Poincaré samples' revolutions).
    pub loads: Option<Loads>,
    pub schedule: Schedule,
    pub dense_revs: u64,
    pub config: Config,
    pub files: Vec<PathBuf>,
}

/// Integrates the instance, settles it and classifies it as a sweep on the CPU would (the same
/// f64 RK4, settling rule and tests): the instance as settled (continued from its last record
/// where it had not), its record and its summary.
fn integrate(spec: &OrbitSpec, inst: &Instance) -> Result<(Instance, InstanceResult, Summary)> {
    let mut inst = inst.clone();
    let mut engine = CpuEngine::rk4_f64(spec.sched, "orbit");
    let progress = AtomicU64::new(0);
    let mut res = engine
        .integrate(std::slice::from_ref(&inst), &progress)?
        .take(0..1)?
        .remove(0);
    let set = AnalysisSettings {
        max_revs: spec.lyapunov_max_revs,
        max_transient_revs: spec.max_transient_revs,
        ..AnalysisSettings::for_precision(Precision::F64, spec.lyapunov_revs)
    };
    let inputs = summary::lyapunov_inputs(
        std::slice::from_ref(&inst),
        std::slice::from_ref(&res),
        &set,
    );
    let mut l = summary::lyapunov_chunk(
        &mut engine,
        std::slice::from_ref(&inst),
        &inputs,
        spec.sched.total_revs(),
        &set,
        None,
        &progress,
    )?;
    let track = Tracking::default();
    let rule = Rule {
        sched: spec.sched,
        set: &set,
        track: &track,
    };
    let (settling, _) = settle(
        &mut engine,
        &rule,
        Batch::of(
            std::slice::from_mut(&mut inst),
            std::slice::from_mut(&mut res),
            &mut l,
            0..1,
        ),
        &progress,
    )?;
    // A record that failed is never continued: this is its status, or that of the last round.
    if !res.status.is_ok() {
        return Err(Error::arg(
            "--speed",
            format!(
                "the instance at {} rad/s failed: {:?}",
                spec.omega, res.status
            ),
        ));
    }
    let mut summary = summary::summarize_chunk(
        std::slice::from_ref(&inst),
        std::slice::from_ref(&res),
        &l.est,
        &l.xp,
        &set,
    )
    .remove(0);
    summary.settling = settling.first().copied();
    Ok((inst, res, summary))
}

/// Runs one instance on the CPU (f64 RK4) and writes its data and plots into `spec.out`.
pub fn run_orbit(cfg: &Config, spec: &OrbitSpec) -> Result<OrbitRecord> {
    spec.validate()?;
    let estimate = super::estimate::estimate_orbit(&super::estimate::OrbitShape {
        sched: spec.sched,
        dense_revs: spec.dense_revs,
        lyapunov_revs: spec.lyapunov_revs,
        exponents: spec.lyapunov_spectrum,
        spectrum_revs: spec.lyapunov_max_revs,
    });
    if !spec.quiet {
        crate::error::say!("{}", estimate.line());
    }
    estimate.check(&spec.out)?;
    atomic::prepare_dir(&spec.out, spec.force, &spec.reads)?;
    let sched = spec.sched;
    let (inst, res, summary) = integrate(spec, &Instance::new(cfg, spec.omega, 0, spec.ic))?;
    let (n, total) = (sched.steps_per_rev as u64, sched.total_revs());
    let period = std::f64::consts::TAU / spec.omega;
    let dense = fixed::dense(
        &inst,
        *res.samples.last().expect("samples"),
        total,
        spec.dense_revs,
        sched.steps_per_rev,
    );
    let contacts = fixed::dense_contacts(
        &inst,
        *res.samples.last().expect("samples"),
        total,
        spec.dense_revs,
        sched.steps_per_rev,
    );
    let t_of = |k: usize| (total * n + k as u64) as f64 * period / n as f64;

    let mut pw = PoincareWriter::create(&spec.out, Precision::F64, Default::default())?;
    pw.write_chunk(
        std::slice::from_ref(&inst),
        std::slice::from_ref(&res),
        &sched,
    )?;
    let mut files = vec![
        pw.commit()?,
        csv::write_dense_window(&spec.out, &dense, t_of)?,
        csv::write_contact_trace(&spec.out, &contacts, t_of)?,
    ];

    // Spectrum of x_p over the dense window, frequency in Hz and in multiples of ω/2π.
    let xp: Vec<f64> = dense.iter().map(|s| s[XP]).collect();
    let (fr, amp) = amplitude_spectrum(&xp[..xp.len() - 1], period / n as f64);
    let f_rev = spec.omega / std::f64::consts::TAU;
    files.push(csv::write_spectrum(&spec.out, &fr, &amp, f_rev)?);
    let lines: Vec<(f64, f64)> = dominant_lines(&fr, &amp, 5)
        .into_iter()
        .map(|(a, b)| (a / f_rev, b))
        .collect();

    let vc = cfg.bearing.n_b as f64 * cfg.cage_ratio();
    let first_rev = sched.transient_revs;
    let psi: Vec<f64> = (0..res.samples.len() as u64)
        .map(|n| ball_pass_phase(&inst, first_rev + n))
        .collect();
    let plots = OrbitPlots {
        spectrum_db: spec.spectrum_db,
        plot_points: (spec.plot_revs * sched.steps_per_rev as u64) as usize + 1,
        omega: spec.omega,
        motion: summary.motion.label(),
        dense: &dense,
        times: (0..dense.len()).map(t_of).collect(),
        samples: &res.samples,
        spectrum: fr.iter().zip(&amp).map(|(a, b)| (a / f_rev, *b)).collect(),
        ball_pass: vc,
        contacts: &contacts,
        psi,
        pieces: summary.pieces,
    };
    files.extend(write_orbit_plots(&spec.out, &plots)?);
    let (l, le) = summary.lyapunov_per_second();
    let start = *res.samples.last().expect("samples");
    let (spectrum, spectrum_by) = match (spec.lyapunov_spectrum, spec.spectrum_backend) {
        (0, _) => (None, None),
        (k, SpectrumBackend::Cpu) => (
            model_spectrum(
                &inst,
                start,
                total,
                k,
                spec.lyapunov_max_revs,
                sched.steps_per_rev,
                &scale(&inst),
            ),
            Some("cpu f64, Householder QR".to_string()),
        ),
        (_, SpectrumBackend::Gpu) => {
            let (s, by) = gpu_spectrum(&inst, start, total, spec)?;
            (s, Some(by))
        }
    };
    let spectrum = spectrum.map(|s| s.per_second(period));
    let mut record = OrbitRecord {
        omega_rad_s: spec.omega,
        motion: summary.motion.label(),
        period: summary.motion.period(),
        pieces: summary.pieces,
        decided_by: summary.decided_by.label().into(),
        psi_cover: summary.psi_cover,
        psi_roughness: summary
            .psi_roughness
            .is_finite()
            .then_some(summary.psi_roughness),
        lyapunov_1_s: summary.lyapunov.map(|_| l),
        lyapunov_std_err_1_s: summary.lyapunov.map(|_| le),
        lyapunov_spectrum_revs: spectrum.as_ref().map(|_| spec.lyapunov_max_revs),
        lyapunov_spectrum_by: spectrum_by,
        lyapunov_spectrum_std_err_1_s: spectrum.as_ref().map(|s| s.1.clone()),
        lyapunov_spectrum_1_s: spectrum.map(|s| s.0),
        spectrum_lines: lines,
        ball_pass_per_rev: vc,
        transient_revs: summary
            .settling
            .map_or(sched.transient_revs, |s| s.transient_revs),
        settled: summary.settling.is_none_or(|s| s.settled()),
        settling: summary
            .settling
            .map_or("-", |s| s.evidence.verdict.label())
            .into(),
        loads: res.loads,
        schedule: sched,
        dense_revs: spec.dense_revs,
        config: cfg.clone(),
        files,
    };
    record.files.push(spec.out.join("orbit.json"));
    atomic::write_json(&spec.out, "orbit.json", &record)?;
    Ok(record)
}
/// The spectrum of `spec` (its `lyapunov_spectrum` exponents over `lyapunov_max_revs`
/// revolutions from `start` at revolution `rev0`) in the GPU kernel, on an adapter of
/// `spec.gpu_api`: f64 where the adapter has SHADER_F64, else f32; also says which (for
/// orbit.json).
fn gpu_spectrum(
    inst: &Instance,
    start: State<f64>,
    rev0: u64,
    spec: &OrbitSpec,
) -> Result<(Option<SpectrumEstimate>, String)> {
    let (k, revs, sched) = (spec.lyapunov_spectrum, spec.lyapunov_max_revs, spec.sched);
    let gpu = Gpu::open_on(spec.gpu_api, false)
        .map_err(|e| Error::Gpu(format!("--spectrum-backend gpu: {e}")))?;
    let precision = if gpu.has_f64 {
        Precision::F64
    } else {
        Precision::F32
    };
    let by = format!(
        "gpu {}, modified Gram-Schmidt, on {}",
        if gpu.has_f64 { "f64" } else { "f32" },
        gpu.describe()
    );
    let engine = GpuEngine::new(gpu, precision, sched, "orbit --spectrum-backend gpu".into())?;
    let mut out = engine.lyapunov_spectrum(
        std::slice::from_ref(inst),
        &[start],
        rev0,
        k,
        revs,
        &[scale(inst)],
    )?;
    Ok((out.pop().flatten(), by))
}
