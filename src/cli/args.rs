//! The clap types: the command line, its subcommands and the argument groups they share (model,
//! schedule, engine), turned into specs and handed to their `commands` module.

use super::values::{
    parse_axis, parse_devices, parse_ic, parse_ics, parse_params, parse_shard, parse_speeds,
    shard_from_slurm,
};
use crate::cli::choices::{
    BackendArg, ContinuationArg, FormatArg, GpuApiArg, MethodArg, PrecisionArg, SpectrumBackendArg,
};
use crate::commands::basin::{BasinSpec, run_basin};
use crate::commands::map::run_map;
use crate::commands::merge::run_merge;
use crate::commands::orbit::{OrbitSpec, run_orbit};
use crate::commands::spec::{BasinRequest, SpeedGrid, SweepSpec};
use crate::commands::sweep::run_sweep;
use crate::engine::backend::EngineSpec;
use crate::error::{Error, Result};
use crate::integrate::ensemble::Schedule;
use crate::integrate::reference::Tolerances;
use crate::model::config::Config;
use crate::model::equations::{DIM, State, coord_index};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// Ensemble integration and nonlinear-dynamics analysis of a rolling bearing–rotor system.
///
/// Runs a sweep over shaft speed (rad/s) on the built-in JIS6306 preset unless --config names
/// another, and writes poincare.csv (stroboscopic samples, SI) and run.json (provenance).
#[derive(Parser, Debug)]
#[command(
    name = "gpusweep",
    version,
    about,
    allow_negative_numbers = true,
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    sweep: SweepArgs,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// One speed in detail: Poincaré map, dense window, time history, phase portrait, orbits,
    /// spectrum and motion class (CPU, f64 RK4).
    Orbit(OrbitArgs),
    /// Basins of attraction at one speed: a grid over two state coordinates, each point
    /// labelled by the attractor it reaches; map, label grid, uncertainty exponent.
    Basin(BasinArgs),
    /// A regime map over speed × one parameter (or parameter × parameter at one speed): motion
    /// class, pieces, λ1, amplitude and bearing loads per cell in map.csv, and five maps.
    Map(MapArgs),
    /// Combine the folders of a run's shards (each run with --shard I/N) into exactly the
    /// files the whole run writes; run.json lists the shards.
    Merge(MergeArgs),
    /// Print the embedded default configuration (configs/jis6306.toml, SI units, the source of
    /// every value in its comments) on stdout: a starting point for --config.
    Preset,
    /// List the GPU adapters in the order --devices indexes them: type, API, f64, timestamp
    /// queries, and why the kernel cannot run on one where it cannot.
    Devices(DevicesArgs),
}

#[derive(Args, Debug)]
struct DevicesArgs {
    /// The graphics API to list adapters of [auto: every one, or those WGPU_BACKEND names].
    #[arg(long, value_enum, default_value_t = GpuApiArg::Auto)]
    gpu_backend: GpuApiArg,
}

#[derive(Args, Debug)]
struct MergeArgs {
    /// The shard folders, every shard of one run, in any order.
    #[arg(required = true, value_name = "DIR")]
    dirs: Vec<PathBuf>,
    /// Output folder of the merged run.
    #[arg(long)]
    out: PathBuf,
    /// Replace another run's files in the output folder instead of refusing it.
    #[arg(long)]
    force: bool,
    /// Format of the sample, summary and map tables [auto: Parquet when the samples would
    /// exceed 1 GiB as CSV].
    #[arg(long, value_enum, default_value_t = FormatArg::Auto)]
    format: FormatArg,
    /// No list of written files on stderr.
    #[arg(long)]
    quiet: bool,
}

fn merge(
    dirs: &[PathBuf],
    out: &std::path::Path,
    force: bool,
    quiet: bool,
    format: crate::report::columnar::Format,
    command: Vec<String>,
) -> Result<()> {
    let files = run_merge(dirs, out, force, quiet, format, command)?;
    if !quiet {
        crate::error::say!(
            "gpusweep: merged {} shard folders into {}",
            dirs.len(),
            out.display()
        );
        for f in &files {
            crate::error::say!("  wrote {}", f.display());
        }
    }
    Ok(())
}

/// The model and the base initial state, shared by every command.
#[derive(Args, Debug)]
struct ModelArgs {
    /// TOML file overriding any subset of the preset's fields.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Initial state x_R,y_R,x_p,y_p,x_L,y_L,vx_R,vy_R,vx_p,vy_p,vx_L,vy_L (m, m/s); default rest.
    #[arg(long, value_name = "STATE", allow_hyphen_values = true)]
    ic: Option<String>,
}

impl ModelArgs {
    fn load(&self) -> Result<(Config, State<f64>)> {
        let cfg = match &self.config {
            Some(p) => Config::load(p)?,
            None => Config::preset(),
        };
        let ic = match &self.ic {
            Some(s) => parse_ic(s)?,
            None => [0.0; DIM],
        };
        Ok((cfg, ic))
    }

    /// The files these options name (the --config, the file of `--ics file:PATH`): what the
    /// command reads, which a run's --force must never remove.
    fn reads(&self, ics: Option<&str>) -> Vec<PathBuf> {
        let ics_file = ics.and_then(|s| s.strip_prefix("file:")).map(PathBuf::from);
        self.config.iter().cloned().chain(ics_file).collect()
    }
}

/// How long each instance runs: steps per revolution, transient, record and Lyapunov lengths.
/// The defaults differ by command (`RunLengths`), so they are applied when the spec is built
/// (a const-generic group would share one clap default across commands).
#[derive(Args, Debug)]
struct ScheduleArgs {
    /// RK4 steps per shaft revolution (samples land on step boundaries).
    #[arg(long, default_value_t = 256)]
    steps_per_rev: u32,
    /// Revolutions discarded as transient before the first sample.
    #[arg(long)]
    transient_revs: Option<u64>,
    /// Stroboscopic samples recorded per instance, one per revolution.
    #[arg(long)]
    record_revs: Option<u32>,
    /// Revolutions of the two-trajectory Lyapunov run per instance (motion classification).
    #[arg(long)]
    lyapunov_revs: Option<u32>,
    /// Longest a Lyapunov run is extended to (doubling) while its verdict is open: positive
    /// but not by 3 standard errors. Set it to --lyapunov-revs for no extension.
    #[arg(long, default_value_t = crate::analysis::summary::MAX_LYAPUNOV_REVS)]
    lyapunov_max_revs: u32,
    /// Latest revolution a record may start at while its response settles: an instance whose
    /// record has not settled (its halves differ, or λ1's contraction leaves more than 1 % of
    /// its extent) continues from the record's end until it settles or would pass this; one
    /// still unsettled is flagged. At most --transient-revs: no instance continues.
    #[arg(long, default_value_t = crate::analysis::summary::MAX_TRANSIENT_REVS)]
    max_transient_revs: u64,
}

/// A command's default run lengths: transient, recorded and Lyapunov revolutions.
struct RunLengths(u64, u32, u32);

const SWEEP_LENGTHS: RunLengths = RunLengths(500, 200, 200);
const BASIN_LENGTHS: RunLengths = RunLengths(300, 64, 100);
/// An orbit records what a sweep does, so that its verdict is a sweep's at that speed.
const ORBIT_LENGTHS: RunLengths = RunLengths(500, 200, 200);

impl RunLengths {
    /// Shows these as the defaults of the run-length options of `cmd`.
    fn show(&self, cmd: clap::Command) -> clap::Command {
        // clap keeps defaults as 'static text; four commands' three values, leaked once.
        let text = |v: String| -> &'static str { Box::leak(v.into_boxed_str()) };
        cmd.mut_arg("transient_revs", |a| {
            a.default_value(text(self.0.to_string()))
        })
        .mut_arg("record_revs", |a| a.default_value(text(self.1.to_string())))
        .mut_arg("lyapunov_revs", |a| {
            a.default_value(text(self.2.to_string()))
        })
    }
}

impl Cli {
    /// The command line, each command's help showing its own run-length defaults (a basin's
    /// 300 transient and 64 recorded revolutions).
    pub fn command_with_defaults() -> clap::Command {
        use clap::CommandFactory;
        let cmd = SWEEP_LENGTHS.show(Cli::command());
        let cmd = cmd.mut_subcommand("map", |c| SWEEP_LENGTHS.show(c));
        let cmd = cmd.mut_subcommand("basin", |c| BASIN_LENGTHS.show(c));
        cmd.mut_subcommand("orbit", |c| ORBIT_LENGTHS.show(c))
    }

    /// Parses the process's arguments against `command_with_defaults`.
    pub fn try_parse_with_defaults() -> std::result::Result<Cli, clap::Error> {
        Cli::try_parse_from_with_defaults(std::env::args_os())
    }
}

impl ScheduleArgs {
    /// The schedule and the Lyapunov revolutions, with `d` where the user gave no value.
    fn resolve(&self, d: RunLengths) -> (Schedule, u32, u32) {
        let sched = Schedule {
            steps_per_rev: self.steps_per_rev,
            transient_revs: self.transient_revs.unwrap_or(d.0),
            record_revs: self.record_revs.unwrap_or(d.1),
        };
        (
            sched,
            self.lyapunov_revs.unwrap_or(d.2),
            self.lyapunov_max_revs,
        )
    }
}

/// Where and how to integrate, shared by the ensemble commands.
#[derive(Args, Debug)]
struct EngineArgs {
    /// Integrator.
    #[arg(long, value_enum, default_value_t = MethodArg::Rk4)]
    method: MethodArg,
    /// Arithmetic precision of the integrator [default: f32 on a GPU, f64 on the CPU].
    #[arg(long, value_enum)]
    precision: Option<PrecisionArg>,
    /// Relative tolerance of the adaptive integrator.
    #[arg(long, default_value = "1e-10")]
    rtol: f64,
    /// Absolute tolerance of the adaptive integrator (SI units of each state component).
    #[arg(long, default_value = "1e-15")]
    atol: f64,
    /// Where to integrate.
    #[arg(long, value_enum, default_value_t = BackendArg::Auto)]
    backend: BackendArg,
    /// GPU: RK4 steps each instance takes per dispatch, 1..=65536 [default: automatic, at most
    /// 1024 and about 2^26 instance-steps per dispatch]. The results do not depend on it.
    #[arg(long)]
    dispatch_steps: Option<u32>,
    /// GPU: split the run's chunks across these adapters, `all` (every GPU) or indices N,M,…
    /// (from 0, GPUs first, CPU drivers last, then by API as --gpu-backend ranks them; an index
    /// twice opens that adapter as two devices) [default: one adapter].
    #[arg(long, value_name = "all|N,M,…")]
    devices: Option<String>,
    /// GPU: the graphics API adapters are taken through; `auto` ranks every adapter of every
    /// API by type (discrete, integrated, virtual, CPU), then by API (Vulkan, Metal, DX12,
    /// GL), and honours wgpu's WGPU_BACKEND variable.
    #[arg(long, value_enum, default_value_t = GpuApiArg::Auto)]
    gpu_backend: GpuApiArg,
}

impl EngineArgs {
    fn spec(&self, sched: Schedule) -> Result<EngineSpec> {
        let tol = Tolerances {
            rtol: self.rtol,
            atol: self.atol,
            ..Tolerances::DEFAULT
        };
        tol.check()?;
        if let Some(d) = self
            .dispatch_steps
            .filter(|d| !(1..=MAX_DISPATCH_STEPS).contains(d))
        {
            return Err(Error::arg(
                "--dispatch-steps",
                format!("must be 1..={MAX_DISPATCH_STEPS}, got {d}"),
            ));
        }
        let devices = self.devices.as_deref().map(parse_devices).transpose()?;
        Ok(EngineSpec {
            backend: self.backend.into(),
            method: self.method.into(),
            precision: self.precision.map(Into::into),
            sched,
            tol,
            dispatch_steps: self.dispatch_steps,
            devices,
            gpu_api: self.gpu_backend.into(),
        })
    }
}

/// Largest --dispatch-steps: longer single dispatches risk driver watchdogs (and on lavapipe
/// returned nothing from ~1500 steps on; the automatic choice stays at 1024).
const MAX_DISPATCH_STEPS: u32 = 65536;

/// What every ensemble command (sweep, basin) shares: the model, the run lengths, the engine.
#[derive(Args, Debug)]
struct EnsembleArgs {
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    schedule: ScheduleArgs,
    #[command(flatten)]
    engine: EngineArgs,
}

/// What the options shared by sweep, map and basin resolve to.
struct Ensemble {
    cfg: Config,
    /// The base initial state (`--ic`).
    ic: State<f64>,
    engine: EngineSpec,
    /// Lyapunov revolutions: the first round, and the most a verdict may extend to.
    lyapunov: (u32, u32),
    /// --max-transient-revs.
    max_transient_revs: u64,
}

impl EnsembleArgs {
    fn load(&self, d: RunLengths) -> Result<Ensemble> {
        let (cfg, ic) = self.model.load()?;
        let (sched, lyapunov_revs, max_revs) = self.schedule.resolve(d);
        Ok(Ensemble {
            cfg,
            ic,
            engine: self.engine.spec(sched)?,
            lyapunov: (lyapunov_revs, max_revs),
            max_transient_revs: self.schedule.max_transient_revs,
        })
    }
}

/// How a long run uses its output folder: replacing another run, resuming its own checkpoint,
/// one shard of several, the chunk (and checkpoint part) size.
#[derive(Args, Debug)]
struct RunArgs {
    /// Replace another run's files in the output folder (only those: the user's own files stay)
    /// instead of refusing it.
    #[arg(long)]
    force: bool,
    /// Continue the run whose checkpoint is in the output folder: the same command with
    /// --resume. Every completed chunk is kept as the run goes; only the backend may change.
    #[arg(long)]
    resume: bool,
    /// Compute only shard I of N (I from 0): disjoint, balanced parts, each speed's cell whole;
    /// `gpusweep merge` combines the shard folders. Default in a Slurm array job: the task's
    /// index from SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN of SLURM_ARRAY_TASK_COUNT.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Instances per chunk, which is also a checkpoint part (rounded down to whole speed
    /// cells) [default: on a GPU what it integrates at once; on the CPU a sixteenth of the
    /// run, at least 256]. The results do not depend on it.
    #[arg(long, value_name = "N")]
    chunk: Option<u64>,
}

impl RunArgs {
    /// Sets `spec`'s folder, resume, shard and chunk options.
    fn apply(&self, spec: &mut SweepSpec) -> Result<()> {
        spec.force = self.force;
        spec.resume = self.resume;
        spec.chunk = self.chunk;
        spec.shard = match &self.shard {
            Some(s) => Some(parse_shard(s)?),
            None => shard_from_slurm(|k| std::env::var(k).ok())?,
        };
        Ok(())
    }
}

/// The sweep (the command without a subcommand).
#[derive(Args, Debug)]
struct SweepArgs {
    /// Speed grid LO:HI:STEP in rad/s (HI included when on the grid), e.g. 1700:2500:0.5.
    #[arg(long, value_name = "LO:HI:STEP", allow_hyphen_values = true)]
    speeds: Option<String>,
    #[command(flatten)]
    ensemble: EnsembleArgs,
    /// Many initial conditions per speed, on top of --ic: grid:x_p=-60e-6..60e-6:16,y_p=…:16,
    /// random:256:seed=7:box=x_p=LO..HI,y_p=LO..HI, or file:PATH (CSV, header of coordinates).
    #[arg(long, value_name = "SPEC", allow_hyphen_values = true)]
    ics: Option<String>,
    /// Vary a model parameter per instance (repeatable; the ensemble is speeds × every
    /// parameter's values × ICs): NAME=V, NAME=V1,V2,…, NAME=LO..HI:N or NAME=LO..HI:N:log, with
    /// NAME a config key (m_p, m_L, m_R, k, c_p, c_b, e, gamma, k_b, N_b, R_o, R_i, g; SI units).
    #[arg(long = "param", value_name = "NAME=SPEC", allow_hyphen_values = true)]
    params: Vec<String>,
    /// Output folder.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    #[command(flatten)]
    run: RunArgs,
    /// Displacement on the bifurcation diagram's vertical axis.
    #[arg(long, default_value = "x_p", value_parser = ["x_R", "y_R", "x_p", "y_p", "x_L", "y_L"])]
    diagram: String,
    /// Follow the speed grid up, down or both ways, each speed starting from the previous
    /// speed's final state (one chain per initial condition); writes out/up, out/down, jumps.
    #[arg(long, value_enum)]
    continuation: Option<ContinuationArg>,
    /// Also map basins at these speeds (rad/s, comma-separated), linked from the report.
    #[arg(long, value_delimiter = ',')]
    basin_speeds: Vec<f64>,
    /// Horizontal axis of those basins, COORD=LO..HI:N.
    #[arg(long, allow_hyphen_values = true)]
    basin_x: Option<String>,
    /// Vertical axis of those basins, COORD=LO..HI:N.
    #[arg(long, allow_hyphen_values = true)]
    basin_y: Option<String>,
    /// Format of the sample and summary tables: csv, parquet (poincare.parquet,
    /// summary.parquet: the same columns and values), or auto: Parquet when the samples would
    /// exceed 1 GiB as CSV.
    #[arg(long, value_enum, default_value_t = FormatArg::Auto)]
    format: FormatArg,
    /// Write only poincare.csv and run.json: no classification, regimes or plots.
    #[arg(long)]
    no_analysis: bool,
    /// No progress bar or backend line on stderr.
    #[arg(long)]
    quiet: bool,
}

impl SweepArgs {
    fn spec(&self) -> Result<(Config, SweepSpec)> {
        let Some(speeds) = &self.speeds else {
            return Err(Error::arg(
                "--speeds",
                "required: the speed grid LO:HI:STEP in rad/s (or a subcommand: orbit)",
            ));
        };
        let Ensemble {
            cfg,
            ic,
            engine,
            lyapunov: (lyapunov_revs, lyapunov_max_revs),
            max_transient_revs,
        } = self.ensemble.load(SWEEP_LENGTHS)?;
        let ics = match &self.ics {
            Some(spec) => parse_ics(spec, ic)?,
            None => vec![ic],
        };
        let axes = match (&self.basin_x, &self.basin_y) {
            (Some(x), Some(y)) => Some((parse_axis("--basin-x", x)?, parse_axis("--basin-y", y)?)),
            _ => None,
        };
        let mut spec = SweepSpec {
            speeds: parse_speeds(speeds)?,
            ics,
            params: parse_params(&self.params)?,
            engine,
            out: self.out.clone(),
            force: false,
            resume: false,
            shard: None,
            chunk: None,
            format: self.format.into(),
            quiet: self.quiet,
            lyapunov_revs: (!self.no_analysis).then_some(lyapunov_revs),
            lyapunov_max_revs,
            max_transient_revs,
            diagram: coord_index(&self.diagram).expect("clap checked the name"),
            continuation: self.continuation.map(Into::into),
            basins: BasinRequest {
                speeds: self.basin_speeds.clone(),
                axes,
            },
            map: false,
            keep_samples: false,
            reads: self.ensemble.model.reads(self.ics.as_deref()),
        };
        self.run.apply(&mut spec)?;
        Ok((cfg, spec))
    }
}

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
struct BasinArgs {
    /// Shaft speed, rad/s.
    #[arg(long)]
    speed: f64,
    /// Horizontal axis COORD=LO..HI:N (SI), e.g. x_p=-60e-6..60e-6:512; the coordinates on
    /// neither axis come from --ic.
    #[arg(long, allow_hyphen_values = true)]
    x: String,
    /// Vertical axis COORD=LO..HI:N (SI).
    #[arg(long, allow_hyphen_values = true)]
    y: String,
    #[command(flatten)]
    ensemble: EnsembleArgs,
    /// Output folder.
    #[arg(long, default_value = "out/basin")]
    out: PathBuf,
    #[command(flatten)]
    run: RunArgs,
    /// Every point at full length (the schedule, then λ1 and the class) instead of stopping a
    /// point once its returns stay on an attractor already confirmed at full length.
    #[arg(long)]
    full_length: bool,
    /// No progress bar or backend line on stderr.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
struct MapArgs {
    /// Speed grid LO:HI:STEP in rad/s (a single speed LO:LO:1 for a parameter × parameter map).
    #[arg(long, value_name = "LO:HI:STEP")]
    speeds: String,
    /// The map's parameter axis NAME=SPEC (twice at a single speed), as for the sweep's --param.
    #[arg(
        long = "param",
        value_name = "NAME=SPEC",
        allow_hyphen_values = true,
        required = true
    )]
    params: Vec<String>,
    /// Initial conditions per cell, on top of --ic (as for the sweep); map.csv then counts the
    /// attractors of each cell.
    #[arg(long, value_name = "SPEC", allow_hyphen_values = true)]
    ics: Option<String>,
    #[command(flatten)]
    ensemble: EnsembleArgs,
    /// Format of map.csv (map.parquet: the same columns and values).
    #[arg(long, value_enum, default_value_t = FormatArg::Auto)]
    format: FormatArg,
    /// Output folder.
    #[arg(long, default_value = "out/map")]
    out: PathBuf,
    #[command(flatten)]
    run: RunArgs,
    /// No progress bar or backend line on stderr.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
struct OrbitArgs {
    /// Shaft speed, rad/s.
    #[arg(long)]
    speed: f64,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    schedule: ScheduleArgs,
    /// Revolutions sampled at every step for the orbits and the spectrum (its resolution is
    /// 1/dense-revs of an order).
    #[arg(long, default_value_t = 128)]
    dense_revs: u64,
    /// Of those, the revolutions the time history and the contact forces show.
    #[arg(long, default_value_t = 4)]
    plot_revs: u64,
    /// The spectrum plot in μm instead of dB re 1 μm.
    #[arg(long)]
    linear_spectrum: bool,
    /// Also the leading K Lyapunov exponents (1..=12) from the variational equations, over
    /// --lyapunov-max-revs revolutions (orbit.json's lyapunov_spectrum_1_s); 0 for none.
    #[arg(long, default_value_t = 0, value_name = "K")]
    lyapunov_spectrum: usize,
    /// Where the spectrum is computed.
    #[arg(long, value_enum, default_value_t = SpectrumBackendArg::Cpu)]
    spectrum_backend: SpectrumBackendArg,
    /// With --spectrum-backend gpu: the graphics API the adapter is taken through (as for a
    /// sweep's --gpu-backend).
    #[arg(long, value_enum, default_value_t = GpuApiArg::Auto)]
    gpu_backend: GpuApiArg,
    /// Output folder.
    #[arg(long, default_value = "out/orbit")]
    out: PathBuf,
    /// Replace another run's files in the output folder (only those: the user's own files stay)
    /// instead of refusing it.
    #[arg(long)]
    force: bool,
    /// No summary lines on stderr.
    #[arg(long)]
    quiet: bool,
}

impl BasinArgs {
    fn spec(self) -> Result<(Config, BasinSpec)> {
        let Ensemble {
            cfg,
            ic: base,
            engine,
            lyapunov: (lyapunov_revs, lyapunov_max_revs),
            max_transient_revs,
        } = self.ensemble.load(BASIN_LENGTHS)?;
        let (x, y) = (parse_axis("--x", &self.x)?, parse_axis("--y", &self.y)?);
        let mut sweep = SweepSpec::analysed(
            SpeedGrid::single(self.speed),
            vec![base],
            Vec::new(),
            engine,
            (lyapunov_revs, lyapunov_max_revs),
            self.out,
            self.quiet,
        );
        sweep.reads = self.ensemble.model.reads(None);
        sweep.max_transient_revs = max_transient_revs;
        self.run.apply(&mut sweep)?;
        let spec = BasinSpec {
            early_stop: !self.full_length,
            ..BasinSpec::new(sweep, x, y)?
        };
        Ok((cfg, spec))
    }
}

fn basin(cfg: &Config, spec: &BasinSpec) -> Result<()> {
    let r = run_basin(cfg, spec)?;
    if !spec.sweep.quiet && !r.shard_only {
        for at in &r.attractors {
            crate::error::say!(
                "gpusweep: A{} {}: {:.1} % of the grid",
                at.attractor,
                at.motion,
                100.0 * at.share
            );
        }
        let u = match (r.uncertainty_exponent, r.uncertainty_exponent_std_err) {
            (Some(v), Some(e)) => format!("{v:.3} ± {e:.3}"),
            (Some(v), None) => format!("{v:.2} (from two spacings: no error estimate)"),
            (None, _) => "n/a (one basin)".into(),
        };
        crate::error::say!(
            "gpusweep: {}×{} grid in {:.1} s, uncertainty exponent {u}",
            r.nx,
            r.ny,
            r.wall_time_s
        );
        let e = &r.early_stop;
        if let Some(rev) = e.mean_stop_rev {
            crate::error::say!(
                "gpusweep: {} of {} points stopped early (at revolution {rev:.0} on average), \
                    {} ran at full length",
                e.points_stopped,
                r.nx * r.ny,
                e.points_full_length
            );
        }
    }
    Ok(())
}

impl MapArgs {
    fn spec(self) -> Result<(Config, SweepSpec)> {
        let Ensemble {
            cfg,
            ic,
            engine,
            lyapunov: (lyapunov_revs, lyapunov_max_revs),
            max_transient_revs,
        } = self.ensemble.load(SWEEP_LENGTHS)?;
        let ics = match &self.ics {
            Some(spec) => parse_ics(spec, ic)?,
            None => vec![ic],
        };
        let mut spec = SweepSpec {
            map: true,
            max_transient_revs,
            format: self.format.into(),
            reads: self.ensemble.model.reads(self.ics.as_deref()),
            ..SweepSpec::analysed(
                parse_speeds(&self.speeds)?,
                ics,
                parse_params(&self.params)?,
                engine,
                (lyapunov_revs, lyapunov_max_revs),
                self.out,
                self.quiet,
            )
        };
        self.run.apply(&mut spec)?;
        Ok((cfg, spec))
    }
}

fn map(cfg: &Config, spec: &SweepSpec, command: Vec<String>) -> Result<()> {
    let r = run_map(cfg, spec, command)?;
    if !spec.quiet && spec.shard.is_none_or(|s| s.count == 1) {
        crate::error::say!("gpusweep: {} cells in {:.1} s", r.cells, r.wall_time_s);
        for f in &r.files {
            crate::error::say!("  wrote {}", f.display());
        }
    }
    Ok(())
}

impl OrbitArgs {
    fn spec(self) -> Result<(Config, OrbitSpec)> {
        let (cfg, ic) = self.model.load()?;
        let (sched, lyapunov_revs, lyapunov_max_revs) = self.schedule.resolve(ORBIT_LENGTHS);
        let spec = OrbitSpec {
            omega: self.speed,
            ic,
            sched,
            dense_revs: self.dense_revs,
            plot_revs: self.plot_revs,
            spectrum_db: !self.linear_spectrum,
            lyapunov_revs,
            lyapunov_max_revs,
            max_transient_revs: self.schedule.max_transient_revs,
            lyapunov_spectrum: self.lyapunov_spectrum,
            spectrum_backend: self.spectrum_backend.into(),
            gpu_api: self.gpu_backend.into(),
            out: self.out,
            force: self.force,
            reads: self.model.reads(None),
            quiet: self.quiet,
        };
        Ok((cfg, spec))
    }
}

fn orbit(cfg: &Config, spec: &OrbitSpec, quiet: bool) -> Result<()> {
    let r = run_orbit(cfg, spec)?;
    if !quiet {
        let l = r
            .lyapunov_1_s
            .map(|v| format!("{v:.2} 1/s"))
            .unwrap_or_else(|| "n/a".into());
        crate::error::say!(
            "gpusweep: {} rad/s: {} ({}; λ1 {l})",
            r.omega_rad_s,
            r.motion,
            r.decided_by
        );
        if let (Some(sp), Some(se)) = (&r.lyapunov_spectrum_1_s, &r.lyapunov_spectrum_std_err_1_s) {
            let terms: Vec<String> = sp
                .iter()
                .zip(se)
                .map(|(l, e)| format!("{l:.2} ± {e:.2}"))
                .collect();
            crate::error::say!(
                "gpusweep: Lyapunov spectrum (1/s): {} ({})",
                terms.join(", "),
                r.lyapunov_spectrum_by.as_deref().unwrap_or("")
            );
        }
        for f in &r.files {
            crate::error::say!("  wrote {}", f.display());
        }
    }
    Ok(())
}

fn sweep(cfg: &Config, spec: &SweepSpec, command: Vec<String>) -> Result<()> {
    let outcome = run_sweep(cfg, spec, command)?;
    if !spec.quiet && !outcome.shard_only {
        let r = &outcome.record;
        crate::error::say!(
            "gpusweep: {} instances ({} failed), {} samples in {:.2} s",
            r.instances,
            r.instances_failed,
            r.samples_written,
            r.wall_time_s
        );
        for f in &outcome.files {
            crate::error::say!("  wrote {}", f.display());
        }
    }
    Ok(())
}

/// What a command line asks for, parsed and checked: the configuration and the spec of one
/// command, ready to run. `run` runs it and prints what the binary prints; a library caller
/// (the Python module) runs the spec itself, to keep the results in memory.
#[derive(Debug)]
pub enum Request {
    Sweep(Config, SweepSpec),
    Basin(Config, BasinSpec),
    Map(Config, SweepSpec),
    Orbit {
        cfg: Config,
        spec: OrbitSpec,
        /// No summary lines on stderr (`orbit --quiet`).
        quiet: bool,
    },
    Merge {
        dirs: Vec<PathBuf>,
        out: PathBuf,
        force: bool,
        quiet: bool,
        format: crate::report::columnar::Format,
    },
    Preset,
    Devices(crate::engine::gpu::device::GpuApi),
}

impl Cli {
    /// Parses `argv` (the program's name first) as the binary parses its own arguments.
    pub fn try_parse_from_with_defaults<I, T>(argv: I) -> std::result::Result<Cli, clap::Error>
    where
        I: IntoIterator<Item = T>,
        T: Into<std::ffi::OsString> + Clone,
    {
        use clap::FromArgMatches;
        Cli::from_arg_matches(&Cli::command_with_defaults().try_get_matches_from(argv)?)
    }

    /// The command's configuration and spec: every file it names read, every value checked.
    pub fn request(self) -> Result<Request> {
        Ok(match self.command {
            Some(Command::Orbit(a)) => {
                let quiet = a.quiet;
                let (cfg, spec) = a.spec()?;
                Request::Orbit { cfg, spec, quiet }
            }
            Some(Command::Basin(a)) => {
                let (cfg, spec) = a.spec()?;
                Request::Basin(cfg, spec)
            }
            Some(Command::Map(a)) => {
                let (cfg, spec) = a.spec()?;
                Request::Map(cfg, spec)
            }
            Some(Command::Merge(a)) => Request::Merge {
                dirs: a.dirs,
                out: a.out,
                force: a.force,
                quiet: a.quiet,
                format: a.format.into(),
            },
            Some(Command::Preset) => Request::Preset,
            Some(Command::Devices(a)) => Request::Devices(a.gpu_backend.into()),
            None => {
                let (cfg, spec) = self.sweep.spec()?;
                Request::Sweep(cfg, spec)
            }
        })
    }
}

/// Runs what the command line asks for; run.json records `command` as the command line.
pub fn run(cli: Cli, command: Vec<String>) -> Result<()> {
    match cli.request()? {
        Request::Orbit { cfg, spec, quiet } => orbit(&cfg, &spec, quiet),
        Request::Basin(cfg, spec) => basin(&cfg, &spec),
        Request::Map(cfg, spec) => map(&cfg, &spec, command),
        Request::Merge {
            dirs,
            out,
            force,
            quiet,
            format,
        } => merge(&dirs, &out, force, quiet, format, command),
        Request::Preset => to_stdout(crate::model::config::DEFAULT_TOML),
        Request::Devices(api) => {
            let mut lines = crate::engine::gpu::device::adapter_list(api);
            if lines.is_empty() {
                lines.push(format!("no GPU adapter found through {}", api.names()));
            }
            to_stdout(&lines.iter().map(|l| format!("{l}\n")).collect::<String>())
        }
        Request::Sweep(cfg, spec) => sweep(&cfg, &spec, command),
    }
}

/// Writes `text` to stdout. A reader that stops early (`| head -1`) is no error: it has what it
/// asked for.
fn to_stdout(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(Error::io("<standard output>", e))
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod default_tests {
    use super::*;

    #[test]
    fn the_tolerance_defaults_shown_are_the_reference_integrators() {
        // The help prints them as written ("1e-10"); their values are Tolerances::DEFAULT's.
        let cmd = Cli::command_with_defaults();
        let default = |id: &str| -> f64 {
            let a = cmd.get_arguments().find(|a| a.get_id() == id).unwrap();
            a.get_default_values()[0].to_str().unwrap().parse().unwrap()
        };
        assert_eq!(default("rtol"), Tolerances::DEFAULT.rtol);
        assert_eq!(default("atol"), Tolerances::DEFAULT.atol);
    }
}
