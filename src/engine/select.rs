//! Choosing the engine: `gpu` without a usable adapter is an error; `auto` takes a real GPU when
//! an API (Vulkan, Metal, DX12, GL; --gpu-backend narrows them) offers one and otherwise the CPU,
//! and says why; `--devices` opens one GPU engine per listed device.

use super::backend::{BackendChoice, Devices, Engine, EngineSpec, Method};
use super::cpu::CpuEngine;
use super::gpu::device::{Gpu, adapter_label, unfit};
use super::gpu::engine::GpuEngine;
use crate::error::{Error, Result};
use crate::integrate::ensemble::Precision;

/// Builds the engine `spec` asks for.
pub fn select_engine(spec: &EngineSpec) -> Result<Box<dyn Engine>> {
    let cpu = |reason: String| -> Box<dyn Engine> {
        let precision = spec.precision.unwrap_or(Precision::F64);
        Box::new(CpuEngine {
            method: spec.method,
            precision,
            sched: spec.sched,
            tol: spec.tol,
            reason,
        })
    };
    let gpu_engine = |g: Gpu, reason: String| -> Result<Box<dyn Engine>> {
        let precision = spec.precision.unwrap_or(Precision::F32);
        let mut e = GpuEngine::new(g, precision, spec.sched, reason)?;
        e.dispatch_steps = spec.dispatch_steps;
        Ok(Box::new(e))
    };
    let need_f64 = spec.precision == Some(Precision::F64);
    match spec.backend {
        BackendChoice::Cpu => Ok(cpu("--backend cpu".into())),
        BackendChoice::Gpu => {
            if spec.method == Method::Adaptive {
                return Err(Error::arg(
                    "--backend",
                    "gpu: the adaptive reference integrator runs on the CPU only (use --method \
                        rk4)",
                ));
            }
            let g = Gpu::open_on(spec.gpu_api, need_f64)
                .map_err(|r| Error::arg("--backend", format!("gpu: {r}")))?;
            let reason = format!("--backend gpu: {}", g.describe());
            gpu_engine(g, reason)
        }
        BackendChoice::Auto => {
            if spec.method == Method::Adaptive {
                return Ok(cpu(
                    "--backend auto: the adaptive integrator runs on the CPU".into(),
                ));
            }
            // A CPU driver (lavapipe, llvmpipe) runs the kernel several times slower than the
            // SIMD CPU path on the same cores (docs/PERFORMANCE.md), so auto skips it, unopened.
            match Gpu::best(spec.gpu_api, need_f64) {
                Ok(a) if a.get_info().device_type == wgpu::DeviceType::Cpu => Ok(cpu(format!(
                    "--backend auto: only a CPU driver ({}) found, and the SIMD CPU path is \
                        faster on the same cores; --backend gpu runs it anyway",
                    adapter_label(&a.get_info())
                ))),
                Ok(a) => match Gpu::open_adapter(a) {
                    Ok(g) => {
                        let reason = format!("--backend auto: found adapter {}", g.describe());
                        gpu_engine(g, reason)
                    }
                    Err(r) => Ok(cpu(format!("--backend auto: {r}"))),
                },
                Err(r) => Ok(cpu(format!("--backend auto: {r}"))),
            }
        }
    }
}

/// The engines `spec` asks for: the one of `select_engine`, or with --devices one GPU engine
/// per listed device (an adapter listed twice is opened as two devices).
pub fn select_engines(spec: &EngineSpec) -> Result<Vec<Box<dyn Engine>>> {
    let Some(devices) = spec.devices else {
        return Ok(vec![select_engine(spec)?]);
    };
    if spec.backend == BackendChoice::Cpu || spec.method == Method::Adaptive {
        return Err(Error::arg(
            "--devices",
            "splits a run across GPU adapters: it needs --backend gpu (or auto) and --method rk4",
        ));
    }
    let adapters = Gpu::adapters_on(spec.gpu_api);
    let names: Vec<String> = adapters
        .iter()
        .enumerate()
        .map(|(i, a)| format!("{i}: {}", adapter_label(&a.get_info())))
        .collect();
    let picks: Vec<usize> = match devices {
        Devices::All => {
            let usable: Vec<usize> = (0..adapters.len())
                .filter(|&i| unfit(&adapters[i]).is_none())
                .collect();
            let gpus: Vec<usize> = usable
                .iter()
                .copied()
                .filter(|&i| adapters[i].get_info().device_type != wgpu::DeviceType::Cpu)
                .collect();
            // One API: a GPU that Vulkan and GL both reach is one device, not two.
            let pool = if gpus.is_empty() { usable } else { gpus };
            let api = pool.first().map(|&i| adapters[i].get_info().backend);
            pool.into_iter()
                .filter(|&i| Some(adapters[i].get_info().backend) == api)
                .collect()
        }
        Devices::List { n, idx } => idx[..n as usize].iter().map(|&i| i as usize).collect(),
    };
    if adapters.is_empty() {
        return Err(Error::arg(
            "--devices",
            format!(
                "no GPU adapter found through {} (install a GPU driver, or mesa-vulkan-drivers \
                    for lavapipe)",
                spec.gpu_api.names()
            ),
        ));
    }
    if picks.is_empty() {
        return Err(Error::arg(
            "--devices",
            format!(
                "all: the kernel runs on none of the adapters ({})",
                names.join(", ")
            ),
        ));
    }
    if let Some(bad) = picks.iter().find(|&&i| i >= adapters.len()) {
        return Err(Error::arg(
            "--devices",
            format!(
                "adapter {bad} does not exist; the adapters are {}",
                names.join(", ")
            ),
        ));
    }
    let precision = spec.precision.unwrap_or(Precision::F32);
    let mut engines: Vec<Box<dyn Engine>> = Vec::new();
    for (k, &i) in picks.iter().enumerate() {
        let adapter = adapters[i].clone();
        if let Some(why) = unfit(&adapter) {
            return Err(Error::arg(
                "--devices",
                format!("adapter {}: {why}; the kernel cannot run on it", names[i]),
            ));
        }
        if precision == Precision::F64 && !adapter.features().contains(wgpu::Features::SHADER_F64) {
            return Err(Error::arg(
                "--devices",
                format!(
                    "adapter {} has no SHADER_F64 (use --precision f32)",
                    names[i]
                ),
            ));
        }
        let g = Gpu::open_adapter(adapter).map_err(|r| Error::arg("--devices", r.to_string()))?;
        let reason = format!(
            "--devices: adapter {i} as device {k} of {}: {}",
            picks.len(),
            g.describe()
        );
        let mut e = GpuEngine::new(g, precision, spec.sched, reason)?;
        e.dispatch_steps = spec.dispatch_steps;
        engines.push(Box::new(e));
    }
    Ok(engines)
}
