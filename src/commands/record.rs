//! What a pass records of how it ran: run.json's record, its failures, the shards of a merged
//! run and the backends that computed its parts, and the record a shard leaves for merge.

use super::phases::PhaseTime;
use super::spec::{ParamSweep, SpeedGrid, SweepSpec};
use crate::analysis::regimes::{Regime, Transition};
use crate::analysis::summary::AnalysisSettings;
use crate::engine::backend::{BackendInfo, Engine, Method};
use crate::error::{Error, Result};
use crate::integrate::dop853::StepStats;
use crate::integrate::ensemble::{Precision, Schedule, Status};
use crate::integrate::reference::Tolerances;
use crate::model::config::Config;
use crate::model::equations::State;
use crate::report::atomic;
use crate::report::columnar::Format;
use crate::report::parts::{Checkpoint, Part, Shard};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Instant;

/// A failed instance, for run.json.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Failure {
    pub omega_rad_s: f64,
    pub ic: u32,
    #[serde(flatten)]
    pub status: Status,
}

/// Provenance and counts of one sweep (written as run.json).
#[derive(Clone, Debug, Serialize)]
pub struct RunRecord {
    pub program: &'static str,
    pub version: &'static str,
    pub git_commit: Option<&'static str>,
    pub command: Vec<String>,
    pub config: Config,
    pub method: Method,
    pub precision: Precision,
    pub backend: BackendInfo,
    pub schedule: Schedule,
    pub tolerances: Option<Tolerances>,
    pub speeds: SpeedGrid,
    /// Format of the sample and summary tables (csv or parquet).
    pub format: Format,
    /// Model parameters varied per instance (their values are columns of the CSV files).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub parameters: Vec<ParamSweep>,
    pub initial_conditions: Vec<State<f64>>,
    pub instances: u64,
    pub instances_failed: u64,
    pub samples_written: u64,
    pub step_stats: StepStats,
    pub wall_time_s: f64,
    /// Wall and CPU seconds of each phase (commands::phases), summed over the chunks; a merge
    /// records its own assembly.
    pub phases: Vec<PhaseTime>,
    /// GPU with timestamp queries: the kernel's device time over the wall time.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device_busy_share: Option<f64>,
    pub failures: Vec<Failure>,
    pub analysis: Option<AnalysisSettings>,
    pub regimes: Vec<Regime>,
    pub bifurcations: Vec<Transition>,
    /// A merged run: the shards it was combined from.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub shards: Vec<ShardRecord>,
    /// A run whose parts were computed on more than one backend (resumed elsewhere, merged):
    /// how many instances each computed.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub computed_by: Vec<PartBackend>,
}

/// One shard of a merged run, for run.json.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ShardRecord {
    pub shard: Shard,
    pub folder: PathBuf,
    pub command: Vec<String>,
    pub backend: BackendInfo,
    pub wall_time_s: f64,
}

/// Instances computed on one backend, for run.json when more than one computed the run.
#[derive(Clone, Debug, Serialize)]
pub struct PartBackend {
    pub backend: String,
    pub instances: u64,
}

/// What each backend computed of a run, from its parts in turn.
#[derive(Default)]
pub struct BackendTally(Vec<PartBackend>);

impl BackendTally {
    pub fn add<T>(&mut self, part: &Part<T>) {
        let n = part.end - part.start;
        match self.0.iter_mut().find(|b| b.backend == part.backend) {
            Some(b) => b.instances += n,
            None => self.0.push(PartBackend {
                backend: part.backend.clone(),
                instances: n,
            }),
        }
    }

    /// run.json's `computed_by`: empty when one backend computed everything.
    pub fn computed_by(self) -> Vec<PartBackend> {
        if self.0.len() < 2 { Vec::new() } else { self.0 }
    }
}

/// What a shard leaves beside its parts for merge: how it ran.
const SHARD_RECORD: &str = "shard.json";

/// The field of shard.json that seals the rest (`parts::record_seal`).
const SEAL: &str = "seal";

/// What each engine's parts record as their backend (with several devices, which device).
pub fn part_backends(engines: &[&mut dyn Engine]) -> Vec<String> {
    let several = engines.len() > 1;
    engines
        .iter()
        .enumerate()
        .map(|(k, e)| {
            if several {
                format!("{} [device {k}]", e.info().describe())
            } else {
                e.info().describe()
            }
        })
        .collect()
}

/// Records a finished shard beside its parts (what merge reads) and says how to merge.
pub fn finish_shard(
    cp: &Checkpoint,
    s: Shard,
    spec: &SweepSpec,
    command: Vec<String>,
    backend: BackendInfo,
    started: Instant,
    instances: u64,
) -> Result<ShardRecord> {
    let record = ShardRecord {
        shard: s,
        folder: spec.out.clone(),
        command,
        backend,
        wall_time_s: started.elapsed().as_secs_f64(),
    };
    let mut value = serde_json::to_value(&record).expect("serialises");
    let seal = crate::report::parts::record_seal(&cp.header, &value);
    value[SEAL] = seal.into();
    let text = serde_json::to_string_pretty(&value).expect("serialises") + "\n";
    let mut f = atomic::AtomicFile::create(&cp.dir, SHARD_RECORD)?;
    f.write_str(&text)?;
    f.commit_unlisted()?;
    if !spec.quiet {
        crate::error::say!(
            "gpusweep: shard {} done ({instances} instances); combine the shards with: gpusweep \
                merge SHARD_FOLDERS… --out DIR",
            s.label()
        );
    }
    Ok(record)
}

/// Reads a shard's record (merge).
pub fn read_shard_record(cp: &Checkpoint) -> Result<ShardRecord> {
    let path = cp.dir.join(SHARD_RECORD);
    // A shard record is a few kB: a larger one is no record of ours.
    let text = crate::files::read_own(&path, 1 << 24).map_err(|_| {
        Error::arg(
            "merge",
            format!(
                "{} is not a finished shard (no {SHARD_RECORD}): finish it \
            with its command and --resume",
                cp.dir.parent().unwrap_or(&cp.dir).display()
            ),
        )
    })?;
    let unreadable = |why: String| Error::arg(path.display().to_string(), why);
    let mut value: serde_json::Value =
        serde_json::from_slice(&text).map_err(|e| unreadable(format!("unreadable: {e}")))?;
    let seal = value
        .as_object_mut()
        .and_then(|o| o.remove(SEAL))
        .and_then(|s| s.as_str().map(String::from));
    if seal.as_deref() != Some(crate::report::parts::record_seal(&cp.header, &value).as_str()) {
        return Err(unreadable(
            "has been changed since its shard wrote it, or belongs to another run (its seal does \
                not match): run the shard again"
                .into(),
        ));
    }
    let record: ShardRecord =
        serde_json::from_value(value).map_err(|e| unreadable(format!("unreadable: {e}")))?;
    if Some(record.shard) != cp.header.shard {
        return Err(unreadable(format!(
            "records shard {}, its checkpoint another",
            record.shard.label()
        )));
    }
    Ok(record)
}
