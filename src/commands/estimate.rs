//! Estimate, then run: a sweep's host memory, output size and time from its shape, before
//! anything large is allocated; a run that cannot fit in memory or on the output disk is refused
//! with the figure and the option to change, and the estimate is the first line on stderr.

use super::spec::{SweepSpec, available_memory};
use crate::analysis::summary::{
    DENSE_GROUP, DENSE_LIMIT, DENSE_REVS, Summary, WATERFALL_SPEEDS, tail_plan,
};
use crate::engine::backend::{BackendInfo, Engine, Method};
use crate::error::{Error, Result};
use crate::integrate::ensemble::{Instance, Precision};
use crate::model::equations::DIM;
use crate::report::figures::{MAX_SECTION_PANELS, SECTION_SAMPLES};
use std::path::Path;

/// Bytes of poincare.csv per sample row, measured on the main sweep (95 MB for 320 200 rows in
/// f64, 61 MB in f32), plus about 12 per varied-parameter column.
const ROW_BYTES_F64: u64 = 300;
const ROW_BYTES_F32: u64 = 190;

/// Bytes of the output files besides the sample table: run.json and the manifest; the report's
/// pages and PNGs; summary.csv and attractors.csv per instance; bifurcation.svg per point, at
/// most SVG_MOST (the main sweep's 320 200 points make 7.4 MB); waterfall.csv and .svg per
/// picked speed.
const RUN_FILES: u64 = 2_000;
const PAGE_FILES: u64 = 150_000;
const ANALYSED_ROWS: u64 = 750;
/// The diagram's SVG merges marks that land on one another: 85 bytes a point where the points
/// spread (chaos, tori), 10 where each speed's samples coincide (101 period-1 speeds: 206 kB for
/// 20 200 points); 40 between the two.
const SVG_POINT: u64 = 40;
const SVG_MOST: u64 = 7_500_000;
const WATERFALL_SPEED: u64 = 9_500;
/// Double sections: SVG and PNG bytes per drawn point (paper-like at 10 rad/s: 12 panels of
/// 400 points in 470 kB), and MessagePack bytes per kept point in the checkpoint (a kept speed
/// at most every speed, where the class changes at each).
const SECTION_POINT: u64 = 100;
const SECTION_KEPT_POINT: u64 = 10;
/// An analysed sweep instance's MessagePack in the checkpoint: its summary (about 1 kB) and the
/// sets the attractors and the diagram use, about 60 bytes a recorded revolution (101 speeds
/// with 200 recorded: 3.43 MB of checkpoint; 201 speeds with 50: 1.96 MB).
const SWEEP_PART_INSTANCE: u64 = 1_000;
const SWEEP_PART_RECORD: u64 = 60;
/// A map's files: map.csv (about 145 bytes a cell), the page (125 bytes a cell besides 13 kB)
/// and the five maps as SVG and PNG (155 kB, and about 310 bytes a cell): 196 kB for 11 × 4
/// cells, 275 kB for 21 × 8.
const MAP_FILES: u64 = 171_000;
const MAP_CELL: u64 = 584;
/// A basin's files: basin.csv (about 50 bytes a point), basin.json, the label grid as SVG and
/// PNG, which grow with the grid until the plot's cells fill it: 43.7 kB for 12 × 12 points,
/// 73.7 kB for 24 × 16, 184 kB for 48 × 48.
const BASIN_FILES: u64 = 40_000;
const BASIN_POINT: u64 = 50;
const BASIN_PLOT_POINT: u64 = 40;
const BASIN_PLOT_MOST: u64 = 25_000;
/// A basin point's MessagePack in the checkpoint: a point stopped early on a known attractor
/// keeps about 130–260 bytes, one that ends on a torus or chaos its whole set (1 960 bytes at
/// 2407.5 rad/s on the default preset): the estimate is the larger, which the disk check needs.
const BASIN_PART_POINT: u64 = 2_000;

/// Instance-steps per second per CPU thread, from docs/PERFORMANCE.md (2 threads: SIMD RK4 15.2
/// M/s in f64 and 30.7 M/s in f32; lavapipe 11.4 and 17.4 M/s).
const CPU_RATE: [f64; 2] = [7.6e6, 15.3e6];
const CPU_DRIVER_RATE: [f64; 2] = [5.7e6, 8.7e6];

/// Host thread-seconds of analysis per analysed instance (classification, the 0–1 test, pieces,
/// plots, report), measured on the main sweep here: 74.5 s wall on 2 threads against 31 s of
/// integration at the rates above.
const ANALYSIS_THREAD_S: f64 = 0.054;

/// Resident memory of the program itself before any ensemble (binary, allocator, threads): a
/// one-instance sweep without analysis peaks at 7.7 MB here (`/usr/bin/time -v`, the shapes
/// of tests/safety.rs item4).
const BASE_MEMORY: u64 = 9_000_000;
/// Host bytes per recorded revolution of a result being read (twice its 96 bytes of f64 state,
/// and their bookkeeping).
const HOST_RECORD: u64 = 224;
/// What a CPU Vulkan driver adds (its device memory is host memory; llvmpipe compiles the
/// pipelines): 96 MB peak for a 21-instance sweep on lavapipe without analysis (92 MB before the
/// kernel gained its spectrum mode, which every pipeline compiles beside its own).
const CPU_DRIVER_MEMORY: u64 = 91_000_000;
/// What listing the Vulkan adapters leaves loaded when the run then uses the CPU (`--backend
/// auto`): 68 MB peak (WGPU_BACKEND=vulkan) for the one-instance sweep that peaks at 7.7 MB with
/// `--backend cpu`.
const DRIVER_PROBE_MEMORY: u64 = 70_000_000;
/// What listing the GL adapters adds (EGL and Mesa's GL driver): the same sweep peaks at 79.0 MB
/// with Vulkan and GL listed, and lavapipe's 21-instance sweep at 105.6 MB against 94.7 MB.
/// Where no Vulkan driver is installed, GL alone brings most of what Vulkan would have (the
/// one-instance sweep peaks at 68.3 MB with only llvmpipe's GL adapter found).
const GL_PROBE_MEMORY: u64 = 12_000_000;
const GL_ALONE_PROBE_MEMORY: u64 = 61_000_000;
/// The analysis: fixed costs (plots, report; the allocator's arenas of the analysis threads),
/// and on a GPU its pairs and dense pipelines (121 MB peak for the same lavapipe sweep
/// analysed). A sweep's: a 26-speed sweep peaks at 25.9 MB, its integration alone at 9.5 MB; a
/// map's: 22.0 MB for 11 × 4 cells; a basin's (one plot): 21.5 MB for 12 × 12 points.
const SWEEP_ANALYSIS_MEMORY: u64 = 16_000_000;
const MAP_ANALYSIS_MEMORY: u64 = 12_000_000;
const BASIN_ANALYSIS_MEMORY: u64 = 12_000_000;
/// Per basin point: its summary, grouping set and marks while the labels are made (21.5 MB
/// peak for 24 × 16 points, 32.9 MB for 48 × 48).
const BASIN_POINT_MEMORY: u64 = 6_500;
/// On lavapipe the analysed sweeps peak at 220.9 MB (101 speeds), 235.2 MB (201 speeds, 50
/// recorded) and 291.0 MB (1700:2500:5, where the λ1 rounds extend more instances).
const GPU_ANALYSIS_MEMORY: u64 = 65_000_000;
/// Per analysed sweep instance, and per recorded revolution of it (its summary, attractor
/// sets, diagram points), fitted to the main sweep (1601 speeds, 200 recorded revolutions:
/// 75.0 MB peak with `--backend cpu`, 127.4 MB with `--backend auto`) and to 2000:2400:1
/// (48.9 MB). What an instance keeps depends on its motion: the same speeds after a
/// 10-revolution transient, far from settled, peaked at 138 MB with `--backend cpu`.
const ANALYSED_INSTANCE: u64 = 12_000;
const ANALYSED_RECORD: u64 = 25;

/// What a run is expected to take.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    pub instances: u64,
    /// RK4 steps over all instances (integration, λ1 pairs and dense windows).
    pub instance_steps: f64,
    /// Peak host memory, bytes.
    pub memory: u64,
    /// Bytes written to the output folder.
    pub output: u64,
    /// Bytes of the checkpoint, which holds every completed chunk until the final files are
    /// written (a shard keeps it for merge).
    pub checkpoint: u64,
    /// Wall time, s, where this machine's figures give one (a GPU not yet benchmarked: None).
    pub seconds: Option<f64>,
}

/// Instances per chunk when --chunk does not say: what a GPU integrates at once (it needs the
/// whole device filled); on the CPU, which is as fast on a few hundred instances as on
/// thousands, a sixteenth of the run (at least 256 instances), so that even a run of one chunk's
/// size is checkpointed in parts and a signal stops it within a sixteenth of its time.
pub fn default_chunk(engine: &dyn Engine, instances: u64) -> u64 {
    let most = engine.chunk_size() as u64;
    if engine.info().kind == "cpu" {
        (instances / 16).clamp(256, most.max(256))
    } else {
        most
    }
}

/// The command an estimate is for: what it keeps and writes per instance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// Writes poincare.csv, draws the diagram and integrates the dense windows.
    Sweep,
    Map,
    /// `windowed`: the points stop early on a known attractor and are read window by window
    /// (basin_points), so no point's whole record is on the host at once.
    Basin {
        windowed: bool,
    },
}

/// The estimate for `spec` on `engine`.
pub fn estimate(spec: &SweepSpec, engine: &dyn Engine) -> Estimate {
    let kind = if spec.map { Kind::Map } else { Kind::Sweep };
    estimate_for(spec, engine, spec.instance_count(), kind)
}

/// A map cell's kept returns for the attractor marks (analysis::attractors::MARK_POINTS pairs of
/// f64, 9 bytes each in MessagePack, as 16 in memory, with a little besides).
const BASIN_MARK_BYTES: u64 = crate::analysis::attractors::MARK_POINTS as u64 * 2 * 9 + 64;

/// The estimate for a basin of `points` initial conditions (no samples written: one basin.csv
/// row and one summary each); `early`: the points stop on a known attractor (Kind::Basin).
pub fn estimate_basin(spec: &SweepSpec, engine: &dyn Engine, points: u64, early: bool) -> Estimate {
    estimate_for(spec, engine, points, Kind::Basin { windowed: early })
}

/// `n` instances of `spec`'s schedule on `engine`, for the command `kind`.
fn estimate_for(spec: &SweepSpec, engine: &dyn Engine, n: u64, kind: Kind) -> Estimate {
    let sweep_outputs = kind == Kind::Sweep;
    let s = spec.engine.sched;
    let record = s.record_revs.max(1) as u64;
    let section_points = record.min(SECTION_SAMPLES as u64);
    let analysed = spec.lyapunov_revs.is_some();
    let chunk = spec
        .chunk
        .unwrap_or_else(|| default_chunk(engine, n))
        .min(n);
    let batch = (engine.batch_size() as u64).min(chunk);
    // A result's samples are on the host twice while a batch is read (its own f64 states and
    // what is streamed into the part): 215 bytes a revolution measured, about 300 besides.
    let per_result = if kind == (Kind::Basin { windowed: true }) {
        0
    } else {
        record * HOST_RECORD + 300
    };
    let on_cpu_driver = engine.info().device_type.as_deref() == Some("Cpu");
    let gpu = engine.info().kind != "cpu";
    use crate::engine::gpu::device::{probed_gl, probed_vulkan};
    let driver = if on_cpu_driver {
        CPU_DRIVER_MEMORY
    } else if probed_vulkan() && !gpu {
        // `--backend auto` listed the adapters before it chose the CPU.
        DRIVER_PROBE_MEMORY
    } else {
        0
    } + match (probed_gl(), probed_vulkan() || on_cpu_driver) {
        (true, true) => GL_PROBE_MEMORY,
        (true, false) => GL_ALONE_PROBE_MEMORY,
        (false, _) => 0,
    };
    // Phase tables: four arrays of 2N+1 values, built once on the CPU; a GPU keeps an f64
    // build, its own copy and the device buffer (host memory on a CPU driver).
    let table_copies = if gpu { 3 } else { 1 };
    let tables = table_copies * 4 * (2 * s.steps_per_rev as u64 + 1) * 8;
    // A CPU driver's device buffers are host memory: a chunk's samples and their staging copy.
    let device = if on_cpu_driver {
        2 * chunk
            * record
            * DIM as u64
            * if engine.precision() == Precision::F32 {
                4
            } else {
                8
            }
    } else {
        0
    };
    let mut memory = BASE_MEMORY
        + driver
        + device
        + tables
        + batch * per_result
        + chunk * (size_of::<Instance>() as u64 + 64);
    if analysed {
        if gpu {
            memory += GPU_ANALYSIS_MEMORY;
        }
        // Settling continues a batch's unsettled instances beside the batch (at most all of it).
        if spec.max_transient_revs >= s.transient_revs + s.total_revs() {
            memory += batch * per_result;
        }
        match kind {
            Kind::Sweep => {
                // Each analysed instance's summary, sets and diagram points, and the dense windows
                // of a group.
                memory += n * (ANALYSED_INSTANCE + record * ANALYSED_RECORD);
                let window = DENSE_REVS * s.steps_per_rev as u64 * 8;
                let lyap = spec.lyapunov_revs.unwrap_or(0);
                let in_tail = engine.follows_tail() && tail_plan(lyap, n <= DENSE_LIMIT).1;
                // The dense windows are integrated and reduced before the plots and pages are
                // made: the larger of the two counts (201 speeds with --lyapunov-revs 20, windows
                // apart from the tail: 41.1 MB peak, of which 26 MB windows).
                let windows = if in_tail {
                    // Each result of a chunk holds its tail (x_p once a revolution, a reduced
                    // spectrum of about 4·DENSE_REVS lines); each worker one block of windows.
                    memory += chunk * (lyap as u64 * 8 + (4 * DENSE_REVS + 1) * 16 + 300);
                    rayon::current_num_threads() as u64 * 8 * window
                } else if n <= DENSE_LIMIT {
                    n.min(DENSE_GROUP as u64) * window
                } else {
                    0
                };
                memory += windows.max(SWEEP_ANALYSIS_MEMORY);
            }
            Kind::Map => {
                memory += MAP_ANALYSIS_MEMORY
                    + n * (size_of::<Summary>() as u64 + 4000 + BASIN_MARK_BYTES);
            }
            Kind::Basin { .. } => memory += BASIN_ANALYSIS_MEMORY + n * BASIN_POINT_MEMORY,
        }
    }
    let row = if engine.precision() == Precision::F32 {
        ROW_BYTES_F32
    } else {
        ROW_BYTES_F64
    } + 12 * spec.params.len() as u64;
    let samples = if sweep_outputs { n * record * row } else { 0 };
    if sweep_outputs {
        // The sample rows being written: a batch's samples and their text (assemble::BATCH_ROWS).
        memory += (n * record).min(super::assemble::BATCH_ROWS as u64) * (row + DIM as u64 * 8);
    }
    // Measured file sizes (tests/safety.rs item7): run.json; with the analysis, the pages and
    // plots, a summary and attractor row per instance, the diagram's SVG (a mark per point until
    // the marks fill its plot) and a waterfall spectrum per picked speed.
    let mut output = RUN_FILES + samples;
    if analysed {
        output += match kind {
            Kind::Sweep => {
                n * ANALYSED_ROWS
                    + PAGE_FILES
                    + (n * record * SVG_POINT).min(SVG_MOST)
                    + n.min(WATERFALL_SPEEDS as u64) * WATERFALL_SPEED
                    + (MAX_SECTION_PANELS as u64).min(n) * section_points * SECTION_POINT
            }
            Kind::Map => MAP_FILES + n * MAP_CELL,
            Kind::Basin { .. } => {
                BASIN_FILES + n * BASIN_POINT + (n * BASIN_PLOT_POINT).min(BASIN_PLOT_MOST)
            }
        };
    }
    // Parts: the samples as binary f64 with a 20-byte head per instance, and each instance's
    // analysis as MessagePack (about 1 kB; a basin's grouping sets up to 3 kB more).
    let part_samples = if sweep_outputs {
        n * (record * DIM as u64 * 8 + 20)
    } else {
        0
    };
    let kept_sections = if analysed && sweep_outputs {
        spec.speeds.count as u64 * section_points * SECTION_KEPT_POINT
    } else {
        0
    };
    let checkpoint = part_samples
        + kept_sections
        + match (analysed, kind) {
            (false, _) => 0,
            (true, Kind::Sweep) => n * (SWEEP_PART_INSTANCE + record * SWEEP_PART_RECORD),
            (true, Kind::Map) => n * SWEEP_PART_INSTANCE,
            (true, Kind::Basin { .. }) => n * BASIN_PART_POINT,
        };
    // A tail holds the dense window; an engine without one integrates it after the first round.
    let in_tail = engine.follows_tail()
        && tail_plan(
            spec.lyapunov_revs.unwrap_or(0),
            n <= DENSE_LIMIT && sweep_outputs,
        )
        .1;
    let dense = if analysed && n <= DENSE_LIMIT && sweep_outputs && !in_tail {
        DENSE_REVS
    } else {
        0
    };
    let revs = s.total_revs() + 2 * spec.lyapunov_revs.unwrap_or(0) as u64 + dense;
    let instance_steps = n as f64 * revs as f64 * s.steps_per_rev as f64;
    let threads = rayon::current_num_threads() as f64;
    let host = if analysed {
        n as f64 * ANALYSIS_THREAD_S / threads
    } else {
        0.0
    };
    let seconds = rate(&engine.info(), engine.precision(), spec.engine.method)
        .map(|r| instance_steps / r + host);
    Estimate {
        instances: n,
        instance_steps,
        memory,
        output,
        checkpoint,
        seconds,
    }
}

/// `orbit`'s files: per point of the dense window (every RK4 step) orbit.csv (282 bytes),
/// contact_force.csv (145), spectrum.csv (28), orbits.svg (16) and phase_portrait.svg (8); per
/// Poincaré sample poincare.csv (221) and the two section SVGs (138); the plots' PNGs and the
/// rest: 16.20 MB at the defaults (32 769 dense points, 200 samples), 125.9 MB with
/// --dense-revs 1024.
const ORBIT_DENSE_POINT: u64 = 480;
const ORBIT_SAMPLE: u64 = 359;
const ORBIT_FILES: u64 = 397_000;
/// `orbit`'s peak memory: the program, the plots' pixmaps and fonts, and about 274 bytes a
/// dense point (its states, contact forces, times and spectrum): 24.0 MB at the defaults,
/// 86.8 MB with --dense-revs 1024.
const ORBIT_MEMORY: u64 = 15_500_000;
const ORBIT_DENSE_MEMORY: u64 = 280;
/// Instance-steps per second of `orbit`'s one f64 instance (scalar RK4 with its loads),
/// measured with --transient-revs 20000 (5.0 M steps more in 2.0 s), and what a tangent
/// vector of the spectrum costs beside the state (about as much again).
const ORBIT_RATE: f64 = 2.5e6;

/// What `orbit` integrates: its schedule, the dense window's revolutions, the Lyapunov pair's
/// first length, and the spectrum's exponents and revolutions.
pub struct OrbitShape {
    pub sched: crate::integrate::ensemble::Schedule,
    pub dense_revs: u64,
    pub lyapunov_revs: u32,
    pub exponents: usize,
    pub spectrum_revs: u32,
}

/// The estimate for `orbit`: one instance on the CPU, no checkpoint.
pub fn estimate_orbit(o: &OrbitShape) -> Estimate {
    let s = o.sched;
    let n = s.steps_per_rev as u64;
    let dense_points = o.dense_revs * n + 1;
    // The Lyapunov pair, extended up to its longest while the verdict is open (the usual
    // case is its first length); the dense window twice (states, then contact forces).
    let revs = s.total_revs() + 2 * o.lyapunov_revs as u64 + 2 * o.dense_revs;
    let tangent = o.exponents as u64 * o.spectrum_revs as u64;
    let instance_steps = ((revs + tangent) * n) as f64;
    Estimate {
        instances: 1,
        instance_steps,
        memory: ORBIT_MEMORY + dense_points * ORBIT_DENSE_MEMORY,
        output: ORBIT_FILES
            + dense_points * ORBIT_DENSE_POINT
            + s.record_revs as u64 * ORBIT_SAMPLE,
        checkpoint: 0,
        seconds: Some(instance_steps / ORBIT_RATE),
    }
}

/// Instance-steps per second of this backend, where measured.
fn rate(info: &BackendInfo, p: Precision, method: Method) -> Option<f64> {
    if method == Method::Adaptive {
        return None;
    }
    let k = usize::from(p == Precision::F32);
    match info.device_type.as_deref() {
        None => Some(CPU_RATE[k] * info.threads.unwrap_or(1) as f64),
        Some("Cpu") => Some(
            CPU_DRIVER_RATE[k] * std::thread::available_parallelism().map_or(1, |v| v.get()) as f64,
        ),
        Some(_) => None,
    }
}

/// Bytes in kB, MB or GB with three significant digits.
fn human(b: u64) -> String {
    let (v, unit) = match b as f64 {
        b if b >= 1e9 => (b / 1e9, "GB"),
        b if b >= 1e6 => (b / 1e6, "MB"),
        b => (b / 1e3, "kB"),
    };
    let decimals = if v >= 100.0 {
        0
    } else if v >= 10.0 {
        1
    } else {
        2
    };
    format!("{v:.decimals$} {unit}")
}

impl Estimate {
    /// The estimate as one stderr line.
    pub fn line(&self) -> String {
        let time = match self.seconds {
            Some(t) if t >= 120.0 => format!(", about {:.0} min", t / 60.0),
            Some(t) => format!(", about {t:.0} s"),
            None => ", time not estimated (no benchmark figure for this adapter yet)".into(),
        };
        format!(
            "gpusweep: estimate: {} instance{}, {:.2e} RK4 steps; about {} of memory and {} of \
                output{}{time}",
            self.instances,
            if self.instances == 1 { "" } else { "s" },
            self.instance_steps,
            human(self.memory),
            human(self.output),
            if self.checkpoint > 0 {
                format!(" (+{} of checkpoint while it runs)", human(self.checkpoint))
            } else {
                String::new()
            }
        )
    }

    /// Bytes still to be written into `out`: the files, and the checkpoint less what of it is
    /// on disk already (a resumed run's completed parts stay; counting them again refused a
    /// resume on a disk that had been freed enough).
    pub fn to_write(&self, out: &Path) -> u64 {
        let (parts, _) = on_disk(out);
        self.output + self.checkpoint.saturating_sub(parts)
    }

    /// Refuses a run whose memory exceeds what is available or whose output exceeds the free
    /// space under `out`, naming the figure and the option to change.
    pub fn check(&self, out: &Path) -> Result<()> {
        if let Some(avail) = available_memory()
            && self.memory > avail
        {
            return Err(Error::arg(
                "--record-revs",
                format!(
                    "the run needs about {} of memory, more than the {} available; record \
                            fewer revolutions or run fewer instances",
                    human(self.memory),
                    human(avail)
                ),
            ));
        }
        let needed = self.to_write(out);
        // The temporary files a killed run left are removed before anything is written.
        if let Some(free) = free_space(out).map(|f| f + on_disk(out).1)
            && needed > free
        {
            return Err(Error::arg(
                "--out",
                format!(
                    "the run would write about {} into {} (its files and checkpoint), which \
                            has {} free; choose another --out, or record fewer revolutions \
                            (--record-revs) or fewer instances",
                    human(needed),
                    out.display(),
                    human(free)
                ),
            ));
        }
        Ok(())
    }
}

/// Bytes on disk in `out` that a run counts: (the checkpoint's complete files, which a resumed
/// run keeps; the temporary files a killed run left in `out` and its checkpoint, which a run
/// removes before it writes). Links are not followed; a checkpoint that is a link counts 0.
fn on_disk(out: &Path) -> (u64, u64) {
    use crate::report::names;
    let cp = out.join(names::CHECKPOINT_DIR);
    let regular = |dir: &Path| -> Vec<(String, u64)> {
        std::fs::read_dir(dir)
            .map(|d| {
                d.filter_map(|e| {
                    let e = e.ok()?;
                    let m = e.metadata().ok()?;
                    m.is_file()
                        .then(|| (e.file_name().to_string_lossy().into_owned(), m.len()))
                })
                .collect()
            })
            .unwrap_or_default()
    };
    let mut parts = 0;
    let mut stale = 0;
    if std::fs::symlink_metadata(&cp).is_ok_and(|m| m.is_dir()) {
        for (n, len) in regular(&cp) {
            if names::is_partial_of(&n, names::is_checkpoint_file) {
                stale += len;
            } else if names::is_checkpoint_file(&n) {
                parts += len;
            }
        }
    }
    for (n, len) in regular(out) {
        if names::is_partial_of(&n, names::is_output_file) {
            stale += len;
        }
    }
    (parts, stale)
}

/// Free bytes on the file system that holds `dir` (or its nearest existing ancestor).
#[allow(
    unsafe_code,
    reason = "statvfs(3) through libc; std has no free-space call"
)]
fn free_space(dir: &Path) -> Option<u64> {
    let mut d = dir;
    while !d.exists() {
        d = d.parent()?;
        if d.as_os_str().is_empty() {
            d = Path::new(".");
        }
    }
    let c = std::ffi::CString::new(d.as_os_str().as_encoded_bytes()).ok()?;
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: `c` is a NUL-terminated path and `st` a properly sized, writable statvfs.
    if unsafe { libc::statvfs(c.as_ptr(), &mut st) } != 0 {
        return None;
    }
    Some(st.f_bavail as u64 * st.f_frsize as u64)
}
