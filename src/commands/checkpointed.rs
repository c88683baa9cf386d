//! The orchestration a sweep's pass and a basin share: the output folder claimed, the
//! checkpoint opened (and what a resume finds said), the progress line, each chunk computed on
//! an engine and committed as a part, stops and failures between and inside chunks turned into
//! the resume message, a shard's ending, and the checkpoint removed once the files are written.
//! What a chunk computes and how the files are assembled stay with each command.

use super::chunks::{chunks, run_chunks};
use super::phases::{Phase, Phases};
use super::progress::Progress;
use super::record::{ShardRecord, finish_shard, part_backends};
use super::resume::{checkpoint_boundary, claim_out, failed_mid_run, stopped};
use super::spec::SweepSpec;
use crate::engine::backend::{BackendInfo, Engine};
use crate::error::{Error, Result};
use crate::report::parts::{Checkpoint, Header, SamplesWriter};
use serde::Serialize;
use std::ops::Range;
use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::Instant;

/// What computes one chunk: (the engine, its index, the chunk's instances) to the part's data
/// and its samples.
pub type ChunkCompute<'a, T> =
    dyn Fn(&mut dyn Engine, usize, Range<u64>) -> Result<(T, SamplesWriter)> + Sync + 'a;

/// A run under way whose chunks are parts of a checkpoint in `spec.out`.
pub struct Checkpointed<'a> {
    spec: &'a SweepSpec,
    pub cp: Checkpoint,
    /// The instances this run (this shard) computes.
    pub mine: Range<u64>,
    pub command: Vec<String>,
    /// Instance-revolutions done, which the engines advance and the progress line shows.
    pub progress: Arc<AtomicU64>,
    bar: Progress,
    pub phases: Arc<Phases>,
    /// The first engine's description when the run began (a failed chunk's hint).
    info: BackendInfo,
    /// What each engine's parts record as their backend.
    backends: Vec<String>,
    pub started: Instant,
}

impl<'a> Checkpointed<'a> {
    /// Claims `spec.out` (the estimate has been checked), opens the checkpoint `header`
    /// describes (keeping its parts with `spec.resume`) and starts the progress line over
    /// `mine`, `per` instance-revolutions an instance; a resume names what it found, as `what`
    /// ("instances", "grid points").
    pub fn start(
        spec: &'a SweepSpec,
        header: Header,
        mine: Range<u64>,
        per: u64,
        what: &str,
        phases: Arc<Phases>,
        engines: &[&mut dyn Engine],
    ) -> Result<Checkpointed<'a>> {
        claim_out(spec)?;
        let started = Instant::now();
        let command = header.command.clone();
        let cp = Checkpoint::open(&spec.out, header, spec.resume)?;
        let already = cp.done_in(&mine);
        if already > 0 && !spec.quiet {
            crate::error::say!(
                "gpusweep: resuming: {already} of {} {what} are in the checkpoint",
                mine.end - mine.start
            );
        }
        let progress = Arc::new(AtomicU64::new(already * per));
        let bar = Progress::start(
            (mine.end - mine.start) * per,
            spec.quiet,
            progress.clone(),
            phases.clone(),
        );
        Ok(Checkpointed {
            spec,
            cp,
            mine,
            command,
            progress,
            bar,
            phases,
            info: engines[0].info(),
            backends: part_backends(engines),
            started,
        })
    }

    /// The missing instances of this run in chunks of `chunk`.
    pub fn todo(&self, chunk: u64) -> Vec<Range<u64>> {
        chunks(self.cp.missing(self.mine.clone()), chunk)
    }

    /// Computes `r` with `compute` (after a stop asked for between chunks has stopped the run)
    /// and commits it as a part computed by engine `k`.
    pub fn chunk<T: Serialize>(
        &self,
        k: usize,
        r: Range<u64>,
        compute: impl FnOnce() -> Result<(T, SamplesWriter)>,
    ) -> Result<()> {
        checkpoint_boundary(&self.cp, &self.mine, &self.command)?;
        let (data, samples) = compute().map_err(|e| self.failed(e))?;
        self.phases
            .time(Phase::Checkpoint, || {
                self.cp.commit(r, &self.backends[k], &data, samples)
            })
            .map_err(|e| self.stopped(e))
    }

    /// Every missing chunk of `chunk` instances, computed by `compute(engine, r)` and committed,
    /// shared out over `engines` (chunks::run_chunks).
    pub fn run<T: Serialize>(
        &self,
        engines: &mut [&mut dyn Engine],
        chunk: u64,
        compute: &ChunkCompute<T>,
    ) -> Result<()> {
        run_chunks(engines, self.todo(chunk), &|engine, k, r| {
            self.chunk(k, r.clone(), || compute(engine, k, r))
        })
    }

    /// A chunk that failed: the error with the checkpoint kept and the command that resumes.
    fn failed(&self, e: Error) -> Error {
        failed_mid_run(e, &self.info, &self.cp, &self.mine, &self.command)
    }

    /// An error after the chunks (writing the files, a full disk): every part is kept and the
    /// same command with --resume writes them again.
    pub fn stopped(&self, e: Error) -> Error {
        stopped(e.to_string(), &self.cp, &self.mine, &self.command)
    }

    /// Whether this is one shard of several, whose parts merge assembles.
    pub fn is_shard(&self) -> bool {
        self.spec.shard.is_some_and(|s| s.count > 1)
    }

    /// A shard's ending (`is_shard`): its record written beside its parts. `info` is the
    /// engine's description now (a GPU's busy time has accumulated by the end).
    pub fn finish_shard(self, info: BackendInfo) -> Result<ShardRecord> {
        let s = self.spec.shard.expect("a shard");
        self.bar.finish();
        finish_shard(
            &self.cp,
            s,
            self.spec,
            self.command,
            info,
            self.started,
            self.mine.end - self.mine.start,
        )
    }

    /// After the files are written: the progress line ended and the checkpoint removed.
    pub fn done(self) -> Result<()> {
        self.bar.finish();
        self.cp.remove()
    }
}
