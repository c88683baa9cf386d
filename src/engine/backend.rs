//! The `Engine` trait every backend implements, the settings an engine is built from, and the
//! description of the machine that ran, for run.json.

use super::gpu::device::GpuApi;
use crate::error::Result;
use crate::integrate::ensemble::{
    DenseSpectrum, DenseWindow, Instance, InstanceResult, Precision, Schedule, Tracking,
};
use crate::integrate::pairs::{Pairs, Round};
use crate::integrate::reference::Tolerances;
use crate::model::equations::{DIM, State, XP};
use serde::Serialize;
use std::sync::atomic::AtomicU64;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Fixed-step classical RK4, integer steps per revolution.
    Rk4,
    /// DOP853 with error control (f64 only): the reference.
    Adaptive,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendChoice {
    /// A GPU adapter if one exists, else the CPU.
    Auto,
    Cpu,
    Gpu,
}

/// What to integrate with, as the user asked for it.
#[derive(Clone, Copy, Debug)]
pub struct EngineSpec {
    pub backend: BackendChoice,
    pub method: Method,
    /// None: f32 on a GPU, f64 on the CPU.
    pub precision: Option<Precision>,
    pub sched: Schedule,
    pub tol: Tolerances,
    /// RK4 steps each GPU invocation takes per dispatch; None: automatic (see GpuEngine).
    pub dispatch_steps: Option<u32>,
    /// GPU adapters to split a run's chunks across (--devices); None: one.
    pub devices: Option<Devices>,
    /// The graphics APIs GPU adapters are taken through (--gpu-backend).
    pub gpu_api: GpuApi,
}

/// Which GPU adapters a run uses (--devices all|N,M,…): indices into the adapter list in the
/// order `Gpu::adapters_on` gives (GPUs before CPU drivers, then by API). An index may repeat:
/// the adapter is then opened as that many devices.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Devices {
    /// Every GPU adapter through the first-ranked API that has one, so that no GPU is taken
    /// twice through two APIs (CPU drivers only when there is nothing else).
    All,
    /// The first `n` of `idx`.
    List { n: u8, idx: [u8; MAX_DEVICES] },
}

/// Most devices one run opens.
pub const MAX_DEVICES: usize = 16;

impl Devices {
    pub fn list(v: &[u8]) -> Devices {
        let mut idx = [0u8; MAX_DEVICES];
        idx[..v.len()].copy_from_slice(v);
        Devices::List {
            n: v.len() as u8,
            idx,
        }
    }
}

/// Which machine did the integration.
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct BackendInfo {
    /// "cpu" or "gpu".
    pub kind: String,
    /// GPU adapter name, driver and device type, when a GPU ran.
    pub adapter: Option<String>,
    /// The graphics API the GPU was reached through: vulkan, metal, dx12 or gl.
    pub api: Option<String>,
    pub driver: Option<String>,
    pub device_type: Option<String>,
    /// CPU: SIMD instruction set and worker threads.
    pub simd: Option<String>,
    pub threads: Option<usize>,
    /// GPU: RK4 steps per invocation per dispatch, when --dispatch-steps set it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dispatch_steps: Option<u32>,
    /// GPU: device time inside the kernel, s, from timestamp queries (where the adapter has them).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device_busy_s: Option<f64>,
    /// GPU: kernel runs (one per chunk, per `advance` and per Benettin round) and the dispatches
    /// they took: with analysis, the counts show that no revolution costs a host round trip.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kernel_runs: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dispatches: Option<u64>,
    /// GPU: device buffers allocated and buffers reused from the pool (engine::gpu::pool).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub buffers_created: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub buffers_reused: Option<u64>,
    /// Why this backend was chosen.
    pub reason: String,
}

impl BackendInfo {
    /// This machine's CPU: its SIMD level and worker threads.
    pub fn cpu(simd: &str, reason: &str) -> BackendInfo {
        let threads = Some(rayon::current_num_threads());
        BackendInfo {
            kind: "cpu".into(),
            adapter: None,
            api: None,
            driver: None,
            device_type: None,
            simd: Some(simd.into()),
            threads,
            dispatch_steps: None,
            device_busy_s: None,
            kernel_runs: None,
            dispatches: None,
            buffers_created: None,
            buffers_reused: None,
            reason: reason.into(),
        }
    }

    /// A GPU adapter.
    pub fn gpu(a: &wgpu::AdapterInfo, reason: &str) -> BackendInfo {
        let driver = Some(format!("{} {}", a.driver, a.driver_info));
        let device_type = Some(format!("{:?}", a.device_type));
        BackendInfo {
            kind: "gpu".into(),
            adapter: Some(a.name.clone()),
            api: Some(a.backend.to_str().into()),
            driver,
            device_type,
            simd: None,
            threads: None,
            dispatch_steps: None,
            device_busy_s: None,
            kernel_runs: None,
            dispatches: None,
            buffers_created: None,
            buffers_reused: None,
            reason: reason.into(),
        }
    }

    /// One line for stderr and the report: the adapter, or the CPU's threads and SIMD level.
    pub fn describe(&self) -> String {
        match &self.adapter {
            Some(a) => format!("gpu: {a}"),
            None => format!(
                "cpu: {} threads, {}",
                self.threads.unwrap_or(1),
                self.simd.as_deref().unwrap_or("")
            ),
        }
    }
}

/// A chunk that `Engine::integrate` has integrated, its results taken in host batches so that
/// host memory follows the batch, not the chunk (the GPU keeps the chunk's samples on the device).
pub trait Pending {
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The results of instances `range` of the chunk; a range may be taken more than once.
    fn take(&mut self, range: std::ops::Range<usize>) -> Result<Vec<InstanceResult>>;
}

/// Results already on the host (the CPU engines).
pub struct Ready(pub Vec<InstanceResult>);

impl Pending for Ready {
    fn len(&self) -> usize {
        self.0.len()
    }
    fn take(&mut self, range: std::ops::Range<usize>) -> Result<Vec<InstanceResult>> {
        Ok(self.0[range].to_vec())
    }
}

/// Something that integrates chunks of an ensemble (Send: with --devices each engine runs its
/// chunks on a thread of its own).
pub trait Engine: Send {
    fn info(&self) -> BackendInfo;
    fn precision(&self) -> Precision;
    /// Instances integrated per chunk.
    fn chunk_size(&self) -> usize;
    /// Instances whose results are taken from a Pending at once (bounds host memory).
    fn batch_size(&self) -> usize {
        self.chunk_size()
    }
    fn run_chunk(
        &mut self,
        insts: &[Instance],
        progress: &AtomicU64,
    ) -> Result<Vec<InstanceResult>>;
    /// Integrates a chunk (at most `chunk_size` instances); its results are taken from the
    /// returned Pending, at most `batch_size` at a time.
    fn integrate(&mut self, insts: &[Instance], progress: &AtomicU64) -> Result<Box<dyn Pending>> {
        Ok(Box::new(Ready(self.run_chunk(insts, progress)?)))
    }
    /// Whether `integrate_tracking` follows the tail it is given.
    fn follows_tail(&self) -> bool {
        false
    }
    /// `integrate`, with the tail `track` in the same integration where this engine can (each
    /// result's `tail`). This default follows none: the results come back without a tail, and
    /// the caller integrates what it holds after the record.
    fn integrate_tracking(
        &mut self,
        insts: &[Instance],
        track: &Tracking,
        progress: &AtomicU64,
    ) -> Result<Box<dyn Pending>> {
        let _ = track;
        self.integrate(insts, progress)
    }
    /// Advances `states` (one per instance, at the start of revolution `rev`) by one revolution
    /// with this engine's integrator; a state that fails becomes NaN.
    fn advance(&mut self, insts: &[Instance], states: &mut [State<f64>], rev: u64) -> Result<()>;
    /// x_p (m) at the start of every step of `revs` revolutions from `starts` (the states at the
    /// start of revolution `rev0`), per instance: the dense window behind the spectra. This
    /// default integrates it on the CPU in f64 (whatever the engine's precision); the GPU engine
    /// captures it in its kernel.
    fn dense_xp(
        &mut self,
        insts: &[Instance],
        starts: &[State<f64>],
        rev0: u64,
        revs: u64,
        steps_per_rev: u32,
    ) -> Result<Vec<Vec<f64>>> {
        use rayon::prelude::*;
        Ok(insts
            .par_iter()
            .zip(starts.par_iter())
            .map(|(inst, s)| {
                let d = crate::integrate::fixed::dense(inst, *s, rev0, revs, steps_per_rev);
                d[..d.len() - 1].iter().map(|s| s[XP]).collect()
            })
            .collect())
    }
    /// Advances the Benettin `pairs` of `insts` through `round`; the run started at revolution
    /// `rev0`, so period k of the run is revolution rev0 + k. After every period each
    /// reference's x_p (m) is appended to `xp[i]` until it holds `xp_cap` values (the 0–1
    /// test's continuation). Where `dense` is given and the engine can keep it, the references'
    /// dense window of the round's first `dense.revs` revolutions comes back reduced, one per
    /// instance, from the same integration; None where it cannot (the caller integrates the
    /// window after). This default advances one period at a time through `advance` and
    /// renormalises on the host, and keeps no dense window; the GPU engine runs the whole round
    /// in its kernel, the dense window with it.
    #[allow(
        clippy::too_many_arguments,
        reason = "a round's inputs (instances, pairs, its place in the run) and the two things it keeps of the references beside the pairs (the continuation and the dense window)"
    )]
    fn benettin_round(
        &mut self,
        insts: &[Instance],
        pairs: &mut Pairs<DIM>,
        rev0: u64,
        round: Round,
        xp: &mut [Vec<f64>],
        xp_cap: usize,
        dense: Option<DenseWindow>,
    ) -> Result<Option<Vec<DenseSpectrum>>> {
        let _ = dense;
        let both: Vec<Instance> = insts.iter().chain(insts).cloned().collect();
        pairs.by_period(round, |batch, k| {
            self.advance(&both, batch, rev0 + k as u64)?;
            for (v, s) in xp.iter_mut().zip(batch.iter()) {
                if v.len() < xp_cap {
                    v.push(s[XP]);
                }
            }
            Ok(())
        })?;
        Ok(None)
    }
}
