//! How a kernel run is cut into dispatches: the steps each invocation takes per dispatch
//! (`window_steps`) and the steps and sampled revolutions of each window (`Window`).

use super::engine::GpuEngine;
use crate::integrate::ensemble::Schedule;

/// Most RK4 steps one invocation takes in one dispatch.
pub const MAX_STEPS_PER_INVOCATION: u64 = 1024;

/// Loop iterations one invocation may run in all on lavapipe: gallivm stops every loop of a
/// shader invocation, silently, once LP_MAX_TGSI_LOOP_ITERATIONS = 65535 iterations have run
/// (shared by all loops). Kept below it with room for the sample and state loops.
pub const CPU_DRIVER_LOOP_BUDGET: u64 = 60_000;

/// Most instance-steps of one dispatch on a CPU driver (about 0.4 s on lavapipe here), so that
/// a stop request is acted on within a second.
pub const CPU_DRIVER_DISPATCH: u64 = 1 << 22;

/// The global steps [g0, g1) one dispatch integrates and which revolutions it samples.
#[derive(Clone, Copy, Debug)]
pub(super) struct Window {
    pub(super) g0: u64,
    pub(super) g1: u64,
    /// First sampled revolution, and how many samples the window writes.
    pub(super) r0: u64,
    pub(super) sampled: u64,
}

impl Window {
    /// Revolutions sampled in [g0, g1): starts r·N past the transient, and the final state when
    /// the window ends the run.
    pub(super) fn new(g0: u64, g1: u64, n_steps: u64, total_revs: u64, sched: &Schedule) -> Window {
        let total_steps = total_revs * n_steps;
        let r0 = sched.transient_revs.max(g0.div_ceil(n_steps));
        let inner = if r0 * n_steps < g1 {
            (g1 - 1) / n_steps + 1 - r0
        } else {
            0
        };
        let sampled = if r0 > total_revs {
            0
        } else {
            inner + u64::from(g1 == total_steps)
        };
        Window {
            g0,
            g1,
            r0,
            sampled,
        }
    }
}

impl GpuEngine {
    /// Steps per invocation per dispatch for `n` instances on `n_balls` balls: --dispatch-steps,
    /// or the automatic choice. That keeps each submission short and the whole dispatch near
    /// `steps_per_dispatch` instance-steps. On a CPU driver it also keeps an invocation's loop
    /// iterations (N_b per contact evaluation, five evaluations a step with the loads) inside
    /// CPU_DRIVER_LOOP_BUDGET. Any choice gives the same numbers: the state stays on the device
    /// between dispatches and each step's phases come from its revolution and step index.
    pub fn window_steps(&self, n: usize, n_balls: u32) -> u64 {
        self.window_steps_for(n, n_balls, 0, self.sched.steps_per_rev)
    }

    /// `window_steps` for `k` tangent vectors (spectrum mode) at `steps_per_rev`: a step then
    /// also evaluates the stiffness four times (N_b each) and runs 5 iterations per vector,
    /// and a revolution's Gram-Schmidt K² + 8K more.
    pub fn window_steps_for(&self, n: usize, n_balls: u32, k: u32, steps_per_rev: u32) -> u64 {
        if let Some(w) = self.dispatch_steps {
            return w as u64;
        }
        let mut cap = MAX_STEPS_PER_INVOCATION;
        let mut per_dispatch = self.steps_per_dispatch;
        if self.gpu.info.device_type == wgpu::DeviceType::Cpu {
            let (nb, k) = (n_balls as u64, k as u64);
            let per_step = if k == 0 {
                5 * nb + 2
            } else {
                8 * nb + 5 * k + 2 + (k * k + 8 * k).div_ceil(steps_per_rev.max(1) as u64)
            };
            cap = cap.min(CPU_DRIVER_LOOP_BUDGET / per_step);
            // A CPU driver takes about 10⁷ instance-steps a second: dispatches of a few tenths
            // of a second let a stop request be seen within a second.
            per_dispatch = per_dispatch.min(CPU_DRIVER_DISPATCH);
        }
        (per_dispatch / n as u64).clamp(1, cap)
    }
}
