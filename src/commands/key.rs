//! The key of a run: every setting that changes its results, which a checkpoint and a shard
//! belong to, so that resume and merge refuse another run's parts.

use super::spec::{ParamSweep, SpeedGrid, SweepSpec};
use crate::analysis::summary::AnalysisSettings;
use crate::engine::backend::Method;
use crate::integrate::ensemble::{Precision, Schedule};
use crate::integrate::reference::Tolerances;
use crate::model::config::Config;
use crate::model::equations::State;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Every setting that changes a pass's results: what a checkpoint and a shard belong to, so
/// that resume and merge refuse another run's parts, naming the field that differs. The
/// backend is not in it: parts computed on different backends may be combined (and are listed
/// in run.json's `computed_by`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunKey {
    pub config: Config,
    pub method: Method,
    pub precision: Precision,
    pub schedule: Schedule,
    pub tolerances: Option<Tolerances>,
    pub speeds: SpeedGrid,
    pub parameters: Vec<ParamSweep>,
    pub initial_conditions: Vec<State<f64>>,
    pub analysis: Option<AnalysisSettings>,
    pub diagram: usize,
    pub map: bool,
}

impl RunKey {
    pub fn of(
        cfg: &Config,
        spec: &SweepSpec,
        precision: Precision,
        analysis: Option<AnalysisSettings>,
    ) -> RunKey {
        RunKey {
            config: cfg.clone(),
            method: spec.engine.method,
            precision,
            schedule: spec.engine.sched,
            tolerances: (spec.engine.method == Method::Adaptive).then_some(spec.engine.tol),
            speeds: spec.speeds.clone(),
            parameters: spec.params.clone(),
            initial_conditions: spec.ics.clone(),
            analysis,
            diagram: spec.diagram,
            map: spec.map,
        }
    }

    /// The run as a spec (for merge): its engine settings are the key's, its output `out`.
    pub fn spec(&self, out: PathBuf, force: bool, quiet: bool) -> SweepSpec {
        let engine = crate::engine::backend::EngineSpec {
            backend: crate::engine::backend::BackendChoice::Cpu,
            method: self.method,
            precision: Some(self.precision),
            sched: self.schedule,
            tol: self.tolerances.unwrap_or(Tolerances::DEFAULT),
            dispatch_steps: None,
            devices: None,
            gpu_api: Default::default(),
        };
        let lyap = self
            .analysis
            .map_or((0, 0), |a| (a.lyapunov_revs, a.max_revs));
        let mut spec = SweepSpec::analysed(
            self.speeds.clone(),
            self.initial_conditions.clone(),
            self.parameters.clone(),
            engine,
            lyap,
            out,
            quiet,
        );
        spec.max_transient_revs = self
            .analysis
            .map_or(spec.max_transient_revs, |a| a.max_transient_revs);
        spec.lyapunov_revs = self.analysis.map(|a| a.lyapunov_revs);
        spec.diagram = self.diagram;
        spec.map = self.map;
        spec.force = force;
        spec
    }
}
