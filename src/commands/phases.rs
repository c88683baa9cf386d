//! Where a run's time goes: wall and CPU seconds of each phase (integration, Lyapunov rounds,
//! dense windows, host analysis, checkpoint, samples, plots, pages), summed over the run's
//! chunks for run.json, and the phase under way for the progress line.

use std::cell::Cell;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU8, Ordering};
use std::time::{Duration, Instant};

/// A phase of a pass, in the order a chunk goes through them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
#[repr(u8)]
pub enum Phase {
    /// The record: transient and recorded revolutions on the engine, samples read back.
    Integration = 1,
    /// The Benettin pairs' rounds (λ1).
    Lyapunov,
    /// The dense windows: spectra in Hz and the waterfall's.
    Dense,
    /// Classes, pieces, attractors, sections and diagram points on the host.
    Analysis,
    /// Parts of the checkpoint written (samples and analysis).
    Checkpoint,
    /// The final samples file (poincare.csv or .parquet) and summary tables.
    Samples,
    /// Figures (SVG and PNG).
    Plots,
    /// regimes.md, index.html and run.json.
    Pages,
    /// Instances that had not settled continued (commands::settling): their further records
    /// and Benettin rounds.
    Settling,
}

pub const PHASES: [Phase; 9] = [
    Phase::Integration,
    Phase::Lyapunov,
    Phase::Dense,
    Phase::Analysis,
    Phase::Checkpoint,
    Phase::Samples,
    Phase::Plots,
    Phase::Pages,
    Phase::Settling,
];

impl Phase {
    /// The name run.json gives it.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Integration => "integration",
            Phase::Lyapunov => "lyapunov",
            Phase::Dense => "dense_windows",
            Phase::Analysis => "analysis",
            Phase::Checkpoint => "checkpoint",
            Phase::Samples => "samples",
            Phase::Plots => "plots",
            Phase::Pages => "pages",
            Phase::Settling => "settling",
        }
    }

    /// What the progress line says while it runs (at most 11 characters, so that the line
    /// fits 80 columns).
    pub fn doing(self) -> &'static str {
        match self {
            Phase::Integration => "integrating",
            Phase::Lyapunov => "lambda1",
            Phase::Dense => "dense",
            Phase::Analysis => "analysing",
            Phase::Checkpoint => "checkpoint",
            Phase::Samples => "samples",
            Phase::Plots => "plotting",
            Phase::Pages => "pages",
            Phase::Settling => "settling",
        }
    }

    fn from_u8(v: u8) -> Option<Phase> {
        PHASES.iter().copied().find(|p| *p as u8 == v)
    }
}

/// One phase's totals, as run.json records them.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PhaseTime {
    pub phase: String,
    /// Wall seconds spent in it, summed over the chunks (with several devices the chunks run
    /// at once, so the sum may exceed the run's wall time).
    pub wall_s: f64,
    /// CPU seconds of the whole process (all threads) while it ran. With several devices
    /// other chunks' phases run meanwhile, and this counts theirs too.
    pub cpu_s: f64,
}

/// The phases' clocks of one run, shared by the threads that drive the engines.
#[derive(Default)]
pub struct Phases {
    totals: Mutex<[(Duration, Duration); PHASES.len()]>,
    current: AtomicU8,
}

/// The process's CPU time so far (zero where the platform cannot say).
fn cpu_now() -> Duration {
    cpu_time::ProcessTime::try_now()
        .map(|t| t.as_duration())
        .unwrap_or_default()
}

thread_local! {
    /// Time spent in phases nested inside the one this thread is in (taken off the outer one, so
    /// that the phases' times add up to the run's).
    static NESTED: Cell<(Duration, Duration)> = const { Cell::new((Duration::ZERO, Duration::ZERO)) };
    /// Phases this thread is inside: an inner phase's end gives the line back to the outer one.
    static DEPTH: Cell<u32> = const { Cell::new(0) };
}

/// A phase under way: its time is added when it is dropped. Guards nest as scopes do.
pub struct PhaseGuard<'a> {
    phases: &'a Phases,
    phase: Phase,
    before: u8,
    outer: (Duration, Duration),
    wall: Instant,
    cpu: Duration,
}

impl Drop for PhaseGuard<'_> {
    fn drop(&mut self) {
        let spent = (self.wall.elapsed(), cpu_now().saturating_sub(self.cpu));
        let inner = NESTED.replace((self.outer.0 + spent.0, self.outer.1 + spent.1));
        // Inside another phase the line names the outer one again; between phases, the last.
        let depth = DEPTH.get().saturating_sub(1);
        DEPTH.set(depth);
        if depth > 0 {
            self.phases.current.store(self.before, Ordering::Relaxed);
        }
        let mut t = self.phases.totals.lock().unwrap_or_else(|e| e.into_inner());
        let slot = &mut t[self.phase as usize - 1];
        slot.0 += spent.0.saturating_sub(inner.0);
        slot.1 += spent.1.saturating_sub(inner.1);
    }
}

impl Phases {
    /// Enters phase `p` until the guard is dropped: its wall and CPU time, less that of phases
    /// entered inside it, are added to the phase's, and the progress line names it meanwhile.
    pub fn enter(&self, p: Phase) -> PhaseGuard<'_> {
        PhaseGuard {
            phases: self,
            phase: p,
            before: {
                DEPTH.set(DEPTH.get() + 1);
                self.current.swap(p as u8, Ordering::Relaxed)
            },
            outer: NESTED.replace((Duration::ZERO, Duration::ZERO)),
            wall: Instant::now(),
            cpu: cpu_now(),
        }
    }

    /// Runs `f` as phase `p` (see `enter`).
    pub fn time<T>(&self, p: Phase, f: impl FnOnce() -> T) -> T {
        let _in = self.enter(p);
        f()
    }

    /// The phase under way (or the last one, between phases); None before the first.
    pub fn current(&self) -> Option<Phase> {
        Phase::from_u8(self.current.load(Ordering::Relaxed))
    }

    /// Every phase's totals, in order, zeros included (a phase the run had none of).
    pub fn record(&self) -> Vec<PhaseTime> {
        let t = self.totals.lock().unwrap_or_else(|e| e.into_inner());
        PHASES
            .iter()
            .zip(t.iter())
            .map(|(p, (w, c))| PhaseTime {
                phase: p.name().into(),
                wall_s: w.as_secs_f64(),
                cpu_s: c.as_secs_f64(),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_phase_adds_its_wall_and_cpu_time_and_is_named_while_it_runs() {
        let ph = Phases::default();
        assert_eq!(ph.current(), None);
        // Spins for at least `d` of wall time and of this thread's CPU time: on a loaded
        // machine a wall-time spin alone may get a fraction of that CPU.
        let spin = |d: Duration| {
            let (t, c) = (Instant::now(), cpu_time::ThreadTime::now());
            let mut x = 0u64;
            while t.elapsed() < d || c.elapsed() < d {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
            }
            std::hint::black_box(x)
        };
        ph.time(Phase::Lyapunov, || {
            assert_eq!(ph.current(), Some(Phase::Lyapunov));
            ph.time(Phase::Dense, || {
                assert_eq!(ph.current(), Some(Phase::Dense));
                spin(Duration::from_millis(200));
            });
            assert_eq!(ph.current(), Some(Phase::Lyapunov), "the outer phase again");
            std::thread::sleep(Duration::from_millis(50));
        });
        assert_eq!(
            ph.current(),
            Some(Phase::Lyapunov),
            "the last one, between phases"
        );
        ph.time(Phase::Plots, || ());
        assert_eq!(
            ph.current(),
            Some(Phase::Plots),
            "the last, not the one before it"
        );
        let r = ph.record();
        assert_eq!(r.len(), PHASES.len());
        let get = |n: &str| r.iter().find(|p| p.phase == n).unwrap().clone();
        let (l, d) = (get("lyapunov"), get("dense_windows"));
        // The outer phase's time is its own: the inner one's 200 ms are taken off it.
        assert!(
            d.wall_s >= 0.2 && (0.05..0.2).contains(&l.wall_s),
            "{l:?} {d:?}"
        );
        // Spinning is CPU time (the process's, so other threads' count too: no upper bound).
        assert!(d.cpu_s >= 0.2, "{d:?}");
        assert_eq!(get("pages").wall_s, 0.0, "a phase never entered");
    }
}
