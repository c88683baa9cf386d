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
const SVG_POINT: u64 = 85;
const SVG_MOST: u64 = 7_500_000;
const WATERFALL_SPEED: u64 = 9_500;
/// Double sections: SVG and PNG bytes per drawn point (paper-like at 10 rad/s: 12 panels of
/// 400 points in 470 kB), and MessagePack bytes per kept point in the checkpoint (a kept speed
/// at most every speed, where the class changes at each).
const SECTION_POINT: u64 = 100;
const SECTION_KEPT_POINT: u64 = 10;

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
const GL_PROBE_MEMORY: u64 = 12_000_000;
/// The analysis: fixed costs (plots, report), and on a GPU its pairs and dense pipelines
/// (121 MB peak for the same lavapipe sweep analysed).
const ANALYSIS_MEMORY: u64 = 4_000_000;
const GPU_ANALYSIS_MEMORY: u64 = 45_000_000;
/// Per analysed sweep instance, and per recorded revolution of it (its summary, attractor
/// sets, diagram points), fitted to the main sweep (1601 speeds, 200 recorded revolutions:
/// 119 MB peak with `--backend auto`, estimated 142 MB). What an instance keeps depends on its
/// motion: the same speeds after a 10-revolution transient, far from settled, peaked at 138 MB
/// with `--backend cpu` against 72 MB estimated.
const ANALYSED_INSTANCE: u64 = 4_000;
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

/// The estimate for `spec` on `engine`.
pub fn estimate(spec: &SweepSpec, engine: &dyn Engine) -> Estimate {
    estimate_for(spec, engine, spec.instance_count(), !spec.map)
}

/// A basin point's kept returns for the attractor marks (analysis::attractors::MARK_POINTS pairs of
/// f64, 9 bytes each in MessagePack, as 16 in memory, with a little besides).
const BASIN_MARK_BYTES: u64 = crate::analysis::attractors::MARK_POINTS as u64 * 2 * 9 + 64;

/// The estimate for a basin of `points` initial conditions (no samples written: one basin.csv
/// row and one summary each).
pub fn estimate_basin(spec: &SweepSpec, engine: &dyn Engine, points: u64) -> Estimate {
    estimate_for(spec, engine, points, false)
}

/// `n` instances of `spec`'s schedule on `engine`; a sweep (`sweep_outputs`) also writes
/// poincare.csv, draws the diagram and integrates the dense windows, a map or basin does not.
fn estimate_for(spec: &SweepSpec, engine: &dyn Engine, n: u64, sweep_outputs: bool) -> Estimate {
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
    let per_result = record * HOST_RECORD + 300;
    let on_cpu_driver = engine.info().device_type.as_deref() == Some("Cpu");
    let gpu = engine.info().kind != "cpu";
    let driver = if on_cpu_driver {
        CPU_DRIVER_MEMORY
    } else if crate::engine::gpu::device::probed() && !gpu {
        // `--backend auto` listed the adapters before it chose the CPU.
        DRIVER_PROBE_MEMORY
    } else {
        0
    } + if crate::engine::gpu::device::probed_gl() {
        GL_PROBE_MEMORY
    } else {
        0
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
        memory += ANALYSIS_MEMORY + if gpu { GPU_ANALYSIS_MEMORY } else { 0 };
        if sweep_outputs {
            // Each analysed instance's summary, sets and diagram points, and the dense windows
            // of a group.
            memory += n * (ANALYSED_INSTANCE + record * ANALYSED_RECORD);
            let window = DENSE_REVS * s.steps_per_rev as u64 * 8;
            let lyap = spec.lyapunov_revs.unwrap_or(0);
            let in_tail = engine.follows_tail() && tail_plan(lyap, n <= DENSE_LIMIT).1;
            if in_tail {
                // Each result of a chunk holds its tail (x_p once a revolution, a reduced
                // spectrum of about 4·DENSE_REVS lines); each worker one block of windows.
                memory += chunk * (lyap as u64 * 8 + (4 * DENSE_REVS + 1) * 16 + 300);
                memory += rayon::current_num_threads() as u64 * 8 * window;
            } else if n <= DENSE_LIMIT {
                memory += n.min(DENSE_GROUP as u64) * window;
            }
        } else {
            memory += n * (size_of::<Summary>() as u64 + 4000 + BASIN_MARK_BYTES);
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
        output += n * ANALYSED_ROWS;
        if sweep_outputs {
            output += PAGE_FILES
                + (n * record * SVG_POINT).min(SVG_MOST)
                + n.min(WATERFALL_SPEEDS as u64) * WATERFALL_SPEED
                + (MAX_SECTION_PANELS as u64).min(n) * section_points * SECTION_POINT;
        }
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
        + if analysed {
            n * if sweep_outputs || spec.map {
                1000
            } else {
                4000 + BASIN_MARK_BYTES
            }
        } else {
            0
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
            "gpusweep: estimate: {} instances, {:.2e} RK4 steps; about {} of memory and {} of \
                output (+{} of checkpoint while it runs){time}",
            self.instances,
            self.instance_steps,
            human(self.memory),
            human(self.output),
            human(self.checkpoint)
        )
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
        if let Some(free) = free_space(out)
            && self.output + self.checkpoint > free
        {
            return Err(Error::arg(
                "--out",
                format!(
                    "the run would write about {} into {} (its files and checkpoint), which \
                            has {} free; choose another --out, or record fewer revolutions \
                            (--record-revs) or fewer instances",
                    human(self.output + self.checkpoint),
                    out.display(),
                    human(free)
                ),
            ));
        }
        Ok(())
    }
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
