//! Choosing the engine: `gpu` without a usable adapter is an error; `auto` takes a real GPU when
//! Vulkan offers one and otherwise the CPU, and says why.

use super::backend::{BackendChoice, Engine, EngineSpec, Method};
use super::cpu::CpuEngine;
use super::gpu::device::Gpu;
use super::gpu::engine::GpuEngine;
use crate::error::{Error, Result};
use crate::integrate::ensemble::Precision;

/// Builds the engine `spec` asks for.
pub fn select_engine(spec: &EngineSpec) -> Result<Box<dyn Engine>> {
    let cpu = |reason: String| -> Box<dyn Engine> {
        let precision = spec.precision.unwrap_or(Precision::F64);
        Box::new(CpuEngine { method: spec.method, precision, sched: spec.sched, tol: spec.tol, reason })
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
                return Err(Error::arg("--backend", "gpu: the adaptive reference integrator runs on the CPU only (use --method rk4)"));
            }
            let g = Gpu::open(need_f64).map_err(|r| Error::arg("--backend", format!("gpu: {r}")))?;
            let reason = format!("--backend gpu: {}", g.describe());
            gpu_engine(g, reason)
        }
        BackendChoice::Auto => {
            if spec.method == Method::Adaptive {
                return Ok(cpu("--backend auto: the adaptive integrator runs on the CPU".into()));
            }
            match Gpu::open(need_f64) {
                // A CPU Vulkan driver (lavapipe) runs the kernel several times slower than the
                // SIMD CPU path on the same cores (docs/PERFORMANCE.md), so auto skips it.
                Ok(g) if g.info.device_type == wgpu::DeviceType::Cpu => Ok(cpu(format!(
                    "--backend auto: only a CPU Vulkan driver ({}) found, and the SIMD CPU path is faster on the same cores; --backend gpu runs it anyway",
                    g.info.name
                ))),
                Ok(g) => {
                    let reason = format!("--backend auto: found adapter {}", g.describe());
                    gpu_engine(g, reason)
                }
                Err(r) => Ok(cpu(format!("--backend auto: {r}"))),
            }
        }
    }
}
