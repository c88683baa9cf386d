//! Support shared by the integration tests: comparisons of runs and the one rule for skipping a
//! GPU test.

#![allow(dead_code, reason = "each test crate uses its own part of this module")]

pub mod compare;

use gpusweep::engine::gpu::device::{Gpu, GpuApi};
use gpusweep::integrate::ensemble::Precision;

/// Whether this is a CI run: any non-empty `CI` (CI=true, CI=1, …). CI installs lavapipe, so
/// there a missing adapter is a broken set-up, not a reason to skip.
pub fn ci() -> bool {
    std::env::var_os("CI").is_some_and(|v| !v.is_empty())
}

/// Whether the GPU APIs under test (all, or those WGPU_BACKEND names: CI runs tests/gpu.rs a
/// second time with WGPU_BACKEND=gl) offer no f64 by design: GL and Metal have no SHADER_F64.
pub fn no_f64_by_design() -> bool {
    !GpuApi::Auto
        .backends()
        .intersects(wgpu::Backends::VULKAN | wgpu::Backends::DX12)
}

/// Opens the GPU for a test. `None` (the test skips, with a notice) only when no adapter (with
/// SHADER_F64 where `need_f64`) exists and CI is unset, or when f64 is asked of APIs that offer
/// none by design (`no_f64_by_design`); a missing adapter under CI, or any other failure to open
/// one, fails the test.
pub fn gpu(need_f64: bool) -> Option<Gpu> {
    if need_f64 && no_f64_by_design() {
        eprintln!(
            "NOTICE: f64 GPU test skipped: {} offers no SHADER_F64",
            GpuApi::Auto.names()
        );
        return None;
    }
    match Gpu::open(need_f64) {
        Ok(g) => {
            eprintln!("GPU test on {}", g.describe());
            Some(g)
        }
        Err(e) if e.is_missing_adapter() && !ci() => {
            eprintln!("NOTICE: GPU test skipped: {e}");
            None
        }
        Err(e) if e.is_missing_adapter() => panic!("CI is set but {e}"),
        Err(e) => panic!("a GPU adapter exists but could not be opened: {e}"),
    }
}

/// The precisions a GPU test that checks both runs: f64 and f32, or f32 alone on APIs that offer
/// no f64 by design; None where the test skips (see `gpu`).
pub fn gpu_precisions() -> Option<Vec<Precision>> {
    if no_f64_by_design() {
        return gpu(false).map(|_| vec![Precision::F32]);
    }
    gpu(true).map(|_| vec![Precision::F64, Precision::F32])
}

/// For a test that runs the binary with `--backend gpu`: whether to run it. False (with a
/// notice) only when no adapter exists and CI is unset; once it runs, every GPU failure fails.
pub fn have_adapter(what: &str) -> bool {
    if !Gpu::adapters().is_empty() {
        return true;
    }
    assert!(!ci(), "CI is set but no GPU adapter exists for {what}");
    eprintln!("NOTICE: {what} skipped: no GPU adapter");
    false
}
