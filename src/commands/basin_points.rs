//! How the points of one basin chunk are computed: every point at full length (the schedule,
//! then λ1 and the class), or in windows of revolutions that stop a point early once its returns
//! stay on an attractor already confirmed at full length (analysis::recurrence).
//!
//! With early stopping, the chunk's points are integrated together, a window at a time, each
//! window's instances continuing exactly where the last one ended (forcing phase 0 at a whole
//! revolution, the cage phase advanced by its revolutions, as commands::pass carries a chain).
//! After each window:
//! - a point whose last `settle_returns` returns lie in the neighbourhood of a confirmed attractor
//!   takes that attractor's label and leaves the ensemble (the next window's instances are only
//!   the unsettled ones, on either engine);
//! - among the points whose returns recur on themselves without lying on a confirmed attractor,
//!   the first of each group (grouped as the basin groups final sets) runs the full schedule and
//!   the full analysis, as every point does without early stopping; its final set then confirms
//!   that attractor, and the points waiting on it stop;
//! - a point still unsettled when it has integrated the transient, or one that failed, runs at
//!   full length from its initial state, so that its label is what a full-length run gives.
//!
//! What is known is the chunk's own (each chunk confirms its attractors afresh): the labels
//! depend on the points of the chunk and nothing else, so a resumed or sharded basin with the
//! same chunks gives the same files as one run.

use super::phases::{Phase, Phases};
use super::settling::{Batch, Rule, settle};
use crate::analysis::attractors::{GroupTol, Grouper, MARK_POINTS, Thinned, thinned};
use crate::analysis::classify::Motion;
use crate::analysis::coexistence::{COMPARED, grouper};
use crate::analysis::recurrence::{Neighbourhood, lies_on, recurrent, recurs};
use crate::analysis::settle::Settling;
use crate::analysis::summary::{
    AnalysisSettings, Summary, lyapunov_chunk, lyapunov_inputs, scaled, summarize_chunk,
};
use crate::engine::backend::Engine;
use crate::error::Result;
use crate::integrate::ensemble::{Instance, Schedule, Tracking};
use crate::model::equations::State;
use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};

/// Returns a point's window revolutions must all lie on a confirmed attractor before it stops.
pub const SETTLE_RETURNS: u32 = 32;
/// Revolutions integrated per window.
pub const WINDOW_REVS: u32 = 16;
/// Most points that run at full length, per window, to confirm attractors not yet known: one
/// per group of recurring points, so that a region of many new attractors (or of points that
/// recur without settling) cannot turn a window into a full-length run of the whole chunk.
pub const MAX_SCOUTS: usize = 8;
/// Fewest recurring points of one group that send its first to run at full length: at least
/// MIN_GROUP, and one in MIN_GROUP_SHARE of the points still integrating.
pub const MIN_GROUP: usize = 3;
pub const MIN_GROUP_SHARE: usize = 100;
/// Returns that sample a confirmed attractor's neighbourhood, besides its recorded ones
/// (analysis::recurrence: 1024 bring a return of the whirl at 2400 rad/s within 0.1 of a sample,
/// 256 within 0.2, beyond the radius of 0.18).
pub const DENSE_RETURNS: u32 = 1024;

/// The early-stopping settings of a basin (part of its checkpoint key: they change labels).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct EarlyStop {
    /// Revolutions per window.
    pub window_revs: u32,
    /// Consecutive returns in an attractor's neighbourhood that stop a point.
    pub settle_returns: u32,
}

/// The chunk an early-stopping basin takes by default: what the engine takes at once. Each
/// chunk confirms its attractors afresh (a few full-length runs and DENSE_RETURNS returns each,
/// on one SIMD block, while the other cores wait), so a chunk as large as a full-length basin's
/// on the CPU (a sixteenth of the grid, 256 points at least) would spend more on that than on
/// its windows.
pub fn default_chunk(engine: &dyn Engine) -> u64 {
    engine.chunk_size().max(256) as u64
}

impl EarlyStop {
    /// The settings for `sched`: SETTLE_RETURNS, but no more returns than a full-length run
    /// records (the grouping compares no more), and windows of WINDOW_REVS or fewer; None where
    /// the transient leaves no room to stop early (it must hold a window past the returns).
    pub fn for_schedule(sched: &Schedule) -> Option<EarlyStop> {
        let settle_returns = SETTLE_RETURNS.min(sched.record_revs).max(2);
        let window_revs = WINDOW_REVS.min(settle_returns);
        (sched.transient_revs >= (settle_returns + window_revs) as u64).then_some(EarlyStop {
            window_revs,
            settle_returns,
        })
    }

    /// The schedule of one window: its `window_revs` returns, the first one revolution in.
    pub fn window_schedule(&self, sched: &Schedule) -> Schedule {
        Schedule {
            steps_per_rev: sched.steps_per_rev,
            transient_revs: 1,
            record_revs: self.window_revs,
        }
    }
}

/// A point that stopped early: it takes the label of point `like` (a point of the same part
/// that ran at full length), at the end of revolution `rev`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Settled {
    pub point: u64,
    pub like: u64,
    pub rev: u64,
}

/// What one completed part of a basin keeps: for each point that ran at full length (in grid
/// order), its summary row, what the grouping uses of its final set, and its last MARK_POINTS
/// returns in the basin's two coordinates (SI), from which the map marks each attractor where its
/// first point ends; and the points that stopped early.
#[derive(Default, serde::Serialize, serde::Deserialize)]
pub struct BasinPart {
    pub rows: Vec<Summary>,
    pub sets: Vec<(Motion, Thinned)>,
    /// Empty in a checkpoint written before the marks were kept: its map has none.
    #[serde(default)]
    pub ends: Vec<Vec<[f64; 2]>>,
    /// The points that stopped early, in grid order; every other point of the part ran at full
    /// length (empty in a checkpoint written before early stopping: all did).
    #[serde(default)]
    pub settled: Vec<Settled>,
    /// Of the full-length points, those run to confirm an attractor not yet known.
    #[serde(default)]
    pub scouts: u64,
    /// Revolutions integrated in windows (point × revolution), beside the full-length runs.
    #[serde(default)]
    pub window_revs: u64,
}

/// What the chunk's computation needs besides its points and engines.
pub struct Job<'a> {
    pub sched: Schedule,
    pub set: &'a AnalysisSettings,
    /// The basin's two state coordinates (the marks are kept in them).
    pub coords: (usize, usize),
    pub progress: &'a AtomicU64,
    pub phases: &'a Phases,
}

impl Job<'_> {
    /// Progress units of one point at full length: the schedule and the Benettin pair.
    fn per_point(&self) -> u64 {
        self.sched.total_revs().max(1) + 2 * self.set.lyapunov_revs as u64
    }
}

/// Points `insts` at full length on `engine` (device-sized chunks, results on the host one batch
/// at a time, as in commands::pass), into a part with no settled points.
pub fn full_length(engine: &mut dyn Engine, insts: &[Instance], job: &Job) -> Result<BasinPart> {
    Ok(full_length_kept(engine, insts, job, false)?.0)
}

/// A point's recorded returns and the revolution of the last one, from the point's start.
type Record = (u64, Vec<State<f64>>);

/// `full_length`, and with `keep` each point's recorded returns (empty for a failed one) with
/// the revolution of its last one (later than the schedule's where the point continued to
/// settle).
fn full_length_kept(
    engine: &mut dyn Engine,
    insts: &[Instance],
    job: &Job,
    keep: bool,
) -> Result<(BasinPart, Vec<Record>)> {
    let (ph, set, progress) = (job.phases, job.set, job.progress);
    let next = job.sched.total_revs();
    let batch = engine.batch_size().max(1);
    let mut pending = ph.time(Phase::Integration, || engine.integrate(insts, progress))?;
    let batches: Vec<Range<usize>> = (0..insts.len())
        .step_by(batch)
        .map(|a| a..(a + batch).min(insts.len()))
        .collect();
    let mut inputs = Vec::with_capacity(insts.len());
    for r in &batches {
        let results = ph.time(Phase::Integration, || pending.take(r.clone()))?;
        ph.time(Phase::Lyapunov, || {
            inputs.extend(lyapunov_inputs(&insts[r.clone()], &results, set))
        });
    }
    let mut l = ph.time(Phase::Lyapunov, || {
        lyapunov_chunk(engine, insts, &inputs, next, set, None, progress)
    })?;
    let mut part = BasinPart::default();
    let mut records = Vec::new();
    let (cx, cy) = job.coords;
    let track = Tracking::default();
    let rule = Rule {
        sched: job.sched,
        set,
        track: &track,
    };
    for r in batches {
        let mut results = ph.time(Phase::Integration, || pending.take(r.clone()))?;
        // A point settles as a sweep's instance does: those that have not continue.
        let mut settled_insts = insts[r.clone()].to_vec();
        let (settling, _) = ph.time(Phase::Settling, || {
            settle(
                engine,
                &rule,
                Batch::of(&mut settled_insts, &mut results, &mut l, r.clone()),
                progress,
            )
        })?;
        let _analysis = ph.enter(Phase::Analysis);
        let mut batch_rows = summarize_chunk(
            &settled_insts,
            &results,
            &l.est[r.clone()],
            &l.xp[r.clone()],
            set,
        );
        for (row, s) in batch_rows.iter_mut().zip(&settling) {
            row.settling = Some(*s);
        }
        for ((inst, res), row) in settled_insts.iter().zip(&results).zip(&batch_rows) {
            part.sets
                .push((row.motion, thinned(&scaled(inst, &res.samples), COMPARED)));
            let last = &res.samples[res.samples.len().saturating_sub(MARK_POINTS)..];
            part.ends
                .push(last.iter().map(|s| [s[cx], s[cy]]).collect());
        }
        if keep {
            // The revolution of each record's last sample, from the point's start.
            let last_rev =
                |s: &Settling| s.transient_revs + job.sched.record_revs.max(1) as u64 - 1;
            records.extend(
                results
                    .into_iter()
                    .zip(&settling)
                    .map(|(r, s)| (last_rev(s), r.samples)),
            );
        }
        part.rows.extend(batch_rows);
    }
    Ok((part, records))
}

/// One point still in the ensemble.
struct Walker {
    /// Index into the chunk.
    i: usize,
    state: State<f64>,
    /// Revolutions integrated.
    rev: u64,
    /// Its last returns, scaled, oldest first (at most `settle_returns`).
    recent: Vec<State<f64>>,
    /// Its window failed (or returned too few samples): it runs at full length.
    failed: bool,
}

/// A newly confirmed attractor while its neighbourhood is sampled: the chunk index of its
/// point, its returns so far (scaled, reduced), and its state at the start of revolution `.3`.
type Onward = (usize, Vec<Vec<f64>>, State<f64>, u64);

/// A point that ran at full length: its row, set and marks.
type FullPoint = (Summary, (Motion, Thinned), Vec<[f64; 2]>);

/// Scaled returns reduced to the compared components.
fn reduced_recent(recent: &[State<f64>]) -> Vec<Vec<f64>> {
    recent.iter().map(|s| s[..COMPARED].to_vec()).collect()
}

/// The first confirmed attractor whose neighbourhood holds all of `recent`: the chunk index of
/// the full-length point that confirmed it.
fn settles(known: &[(usize, Neighbourhood)], recent: &[State<f64>]) -> Option<usize> {
    known
        .iter()
        .find(|(_, n)| n.holds(recent))
        .map(|(like, _)| *like)
}

/// Points `insts` (grid points `first`, `first` + 1, …) in windows on `window` (an engine of the
/// basin's engine spec with `es.window_schedule`), stopping each early where it settles, the
/// others at full length on `engine` (see the module's text).
pub fn windowed(
    engine: &mut dyn Engine,
    window: &mut dyn Engine,
    insts: &[Instance],
    first: u64,
    es: EarlyStop,
    job: &Job,
) -> Result<BasinPart> {
    let (ph, progress) = (job.phases, job.progress);
    let tol = GroupTol::default();
    let returns = es.settle_returns as usize;
    let per = job.per_point();
    let cap = job.sched.transient_revs;
    let mut walkers: Vec<Walker> = insts
        .iter()
        .enumerate()
        .map(|(i, inst)| Walker {
            i,
            state: inst.state0,
            rev: 0,
            recent: Vec::with_capacity(returns + es.window_revs as usize),
            failed: false,
        })
        .collect();
    let mut known: Vec<(usize, Neighbourhood)> = Vec::new();
    let mut full: Vec<Option<FullPoint>> = (0..insts.len()).map(|_| None).collect();
    let mut settled: Vec<Settled> = Vec::new();
    let (mut scouts, mut window_revs) = (0u64, 0u64);
    // Rounds of points run to confirm an attractor that confirmed none.
    let mut fruitless = 0u32;
    // The windows count their own revolutions into `progress`: the engine's count would add a
    // point's windows again when it then runs at full length.
    let uncounted = AtomicU64::new(0);
    let settle = |settled: &mut Vec<Settled>, w: &Walker, like: usize| {
        settled.push(Settled {
            point: first + w.i as u64,
            like: first + like as u64,
            rev: w.rev,
        });
        progress.fetch_add(per.saturating_sub(w.rev), Ordering::Relaxed);
    };
    while !walkers.is_empty() {
        let ws: Vec<Instance> = walkers
            .iter()
            .map(|w| insts[w.i].continued(w.state, w.rev))
            .collect();
        let mut pending = ph.time(Phase::Integration, || window.integrate(&ws, &uncounted))?;
        let batch = window.batch_size().max(1);
        for a in (0..ws.len()).step_by(batch) {
            let r = a..(a + batch).min(ws.len());
            let results = ph.time(Phase::Integration, || pending.take(r.clone()))?;
            let _analysis = ph.enter(Phase::Analysis);
            for (w, res) in walkers[r].iter_mut().zip(&results) {
                let whole = res.samples.len() == es.window_revs as usize;
                match res.samples.last() {
                    Some(last) if res.status.is_ok() && whole => {
                        w.state = *last;
                        w.rev += es.window_revs as u64;
                        w.recent.extend(scaled(&insts[w.i], &res.samples));
                        let extra = w.recent.len().saturating_sub(returns);
                        w.recent.drain(..extra);
                    }
                    _ => w.failed = true,
                }
            }
        }
        drop(pending);
        let done = es.window_revs as u64 * walkers.len() as u64;
        window_revs += done;
        progress.fetch_add(done, Ordering::Relaxed);
        let analysis = ph.enter(Phase::Analysis);
        let mut next: Vec<Walker> = Vec::with_capacity(walkers.len());
        let mut to_full: Vec<(usize, u64)> = Vec::new();
        let mut waiting: Vec<usize> = Vec::new();
        for w in walkers {
            if w.failed {
                to_full.push((w.i, w.rev));
                continue;
            }
            let full_window = w.recent.len() >= returns;
            if let Some(like) = full_window.then(|| settles(&known, &w.recent)).flatten() {
                settle(&mut settled, &w, like);
            } else if w.rev >= cap {
                to_full.push((w.i, w.rev));
            } else {
                // A point that recurs on a set no confirmed attractor is close to may be on a new
                // attractor; one that recurs close to a confirmed one (within the grouping's
                // radius, not yet the tight one) is still converging on it, and waits.
                if full_window
                    && recurrent(&w.recent, COMPARED, tol)
                    && !known
                        .iter()
                        .any(|(_, n)| n.near(&reduced_recent(&w.recent)))
                {
                    waiting.push(next.len());
                }
                next.push(w);
            }
        }
        // The first point of each group of recurring points confirms its attractor, where the
        // group is large enough to be worth a full-length run now: a few points recurring apart
        // (near a basin boundary they ride a saddle for a hundred returns) wait, and run at full
        // length together at the transient's end if they have not settled by then.
        let mut g: Grouper = grouper();
        for &k in &waiting {
            g.add(&next[k].recent, Motion::Undetermined);
        }
        // A round that confirmed nothing new (its points were still converging on a known
        // attractor, from farther than the grouping's radius) doubles the group it takes.
        let enough = (next.len() / MIN_GROUP_SHARE).max(MIN_GROUP) << fruitless.min(16);
        let mut firsts: Vec<usize> = g
            .finish()
            .1
            .iter()
            .filter(|a| a.members.len() >= enough)
            .map(|a| waiting[a.members[0]])
            .collect();
        firsts.sort_unstable();
        firsts.truncate(MAX_SCOUTS);
        for &k in firsts.iter().rev() {
            let w = next.remove(k);
            to_full.push((w.i, w.rev));
        }
        scouts += firsts.len() as u64;
        drop(analysis);
        if to_full.is_empty() {
            walkers = next;
            continue;
        }
        to_full.sort_unstable();
        for &(_, rev) in &to_full {
            progress.fetch_sub(rev, Ordering::Relaxed);
        }
        let sub: Vec<Instance> = to_full.iter().map(|&(i, _)| insts[i].clone()).collect();
        let (part, records) = full_length_kept(engine, &sub, job, true)?;
        let analysis = ph.enter(Phase::Analysis);
        let points = part.rows.into_iter().zip(part.sets).zip(part.ends);
        let reduced = |i: usize, record: &[State<f64>]| -> Vec<Vec<f64>> {
            scaled(&insts[i], record)
                .iter()
                .map(|s| s[..COMPARED].to_vec())
                .collect()
        };
        // Each newly confirmed attractor: its point, its set so far, and where its trajectory
        // goes on from (the last recorded state, at the record's last revolution).
        let mut onward: Vec<Onward> = Vec::new();
        for ((&(i, _), ((row, set), end)), (last_rev, record)) in
            to_full.iter().zip(points).zip(&records)
        {
            // A full-length set that recurs is an attractor's: later points may stop on it,
            // unless a confirmed neighbourhood already holds it (or one confirmed with it).
            // At most MAX_SCOUTS at once: a later window confirms the rest.
            let pts = set.1.rep.as_ref().unwrap_or(&set.1.pts);
            let own = reduced(i, record);
            if let Some(last) = record.last()
                && set.0 != Motion::Failed
                && onward.len() < MAX_SCOUTS
                && recurs(pts, tol)
                && !known.iter().any(|(_, n)| n.near(&own))
                && !onward.iter().any(|(_, c, _, _)| lies_on(&own, c, tol))
            {
                onward.push((i, own, *last, *last_rev));
            }
            full[i] = Some((row, set, end));
        }
        drop(analysis);
        // Each neighbourhood is sampled densely: its trajectory continued for DENSE_RETURNS
        // returns, a window at a time, so that a return on the attractor finds a sample within
        // the tight radius (a torus of the record's 64 returns leaves gaps wider than it).
        let windows = DENSE_RETURNS.div_ceil(es.window_revs) as usize;
        for _ in 0..if onward.is_empty() { 0 } else { windows } {
            let ws: Vec<Instance> = onward
                .iter()
                .map(|&(i, _, s, rev)| insts[i].continued(s, rev))
                .collect();
            let mut pending = ph.time(Phase::Integration, || window.integrate(&ws, &uncounted))?;
            let results = ph.time(Phase::Integration, || pending.take(0..ws.len()))?;
            window_revs += es.window_revs as u64 * ws.len() as u64;
            for ((i, pts, s, rev), res) in onward.iter_mut().zip(&results) {
                if let Some(last) = res.samples.last().filter(|_| res.status.is_ok()) {
                    pts.extend(reduced(*i, &res.samples));
                    (*s, *rev) = (*last, *rev + es.window_revs as u64);
                }
            }
        }
        if onward.is_empty() && !firsts.is_empty() {
            fruitless += 1;
        }
        for (i, pts, _, _) in onward {
            if let Some(n) = Neighbourhood::of(pts, tol) {
                known.push((i, n));
            }
        }
        // The points waiting on what was just confirmed stop now, not a window later.
        walkers = Vec::with_capacity(next.len());
        for w in next {
            match (w.recent.len() >= returns)
                .then(|| settles(&known, &w.recent))
                .flatten()
            {
                Some(like) => settle(&mut settled, &w, like),
                None => walkers.push(w),
            }
        }
    }
    settled.sort_unstable_by_key(|s| s.point);
    let mut part = BasinPart {
        settled,
        scouts,
        window_revs,
        ..BasinPart::default()
    };
    for (row, set, end) in full.into_iter().flatten() {
        part.rows.push(row);
        part.sets.push(set);
        part.ends.push(end);
    }
    Ok(part)
}
