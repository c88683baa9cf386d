//! The CPU engine: the SIMD fixed-step RK4 ensemble in either precision, or the DOP853 reference.

use super::backend::{BackendInfo, Engine, Method, Pending, Ready};
use crate::error::Result;
use crate::integrate::ensemble::{Instance, InstanceResult, Precision, Schedule, Tracking};
use crate::integrate::reference::{self, Tolerances};
use crate::integrate::{cancel, fixed};
use crate::model::equations::State;
use std::sync::atomic::AtomicU64;

pub struct CpuEngine {
    pub method: Method,
    pub precision: Precision,
    pub sched: Schedule,
    pub tol: Tolerances,
    pub reason: String,
}

impl CpuEngine {
    /// The f64 RK4 engine the single-speed analyses (orbit) run on.
    pub fn rk4_f64(sched: Schedule, reason: &str) -> CpuEngine {
        CpuEngine {
            method: Method::Rk4,
            precision: Precision::F64,
            sched,
            tol: Tolerances::DEFAULT,
            reason: reason.into(),
        }
    }
}

impl Engine for CpuEngine {
    fn precision(&self) -> Precision {
        self.precision
    }
    fn info(&self) -> BackendInfo {
        BackendInfo::cpu(fixed::simd_level(), &self.reason)
    }
    fn chunk_size(&self) -> usize {
        4096
    }
    fn advance(&mut self, insts: &[Instance], states: &mut [State<f64>], rev: u64) -> Result<()> {
        let n = self.sched.steps_per_rev;
        match (self.method, self.precision) {
            (Method::Adaptive, _) => reference::advance(insts, states, rev, self.tol),
            (Method::Rk4, Precision::F64) => fixed::advance::<f64>(insts, states, rev, n),
            (Method::Rk4, Precision::F32) => fixed::advance::<f32>(insts, states, rev, n),
        }
        cancel::check()
    }
    fn run_chunk(
        &mut self,
        insts: &[Instance],
        progress: &AtomicU64,
    ) -> Result<Vec<InstanceResult>> {
        self.run(insts, Tracking::default(), progress)
    }
    fn follows_tail(&self) -> bool {
        self.method == Method::Rk4
    }
    fn integrate_tracking(
        &mut self,
        insts: &[Instance],
        track: &Tracking,
        progress: &AtomicU64,
    ) -> Result<Box<dyn Pending>> {
        Ok(Box::new(Ready(self.run(insts, *track, progress)?)))
    }
}

impl CpuEngine {
    /// The chunk `insts` on this engine's integrator, with the tail `track` on the RK4 ones.
    fn run(
        &self,
        insts: &[Instance],
        track: Tracking,
        progress: &AtomicU64,
    ) -> Result<Vec<InstanceResult>> {
        let (s, t) = (self.sched, track);
        let results = match (self.method, self.precision) {
            // DOP853's steps do not fall on a fixed grid: it follows no tail.
            (Method::Adaptive, _) => reference::run(insts, s, self.tol, progress),
            (Method::Rk4, Precision::F64) => fixed::run_tracking::<f64>(insts, s, t, progress),
            (Method::Rk4, Precision::F32) => fixed::run_tracking::<f32>(insts, s, t, progress),
        };
        // The integrators return early on a stop request; what they hold then is incomplete.
        cancel::check()?;
        Ok(results)
    }
}
