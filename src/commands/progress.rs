//! Progress on stderr, fed from an atomic counter of instance-revolutions that the engines
//! advance from their worker threads: a bar with ETA on a terminal, and on anything else (a
//! Slurm log, a pipe) a plain line every few percent, so a batch log shows the run moving; both
//! name the phase under way (commands::phases).

use super::phases::Phases;
use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Without a terminal: a line each time the run passes another STEP_PERCENT, and at least one
/// every LINE_INTERVAL while it moves.
const STEP_PERCENT: u64 = 5;
const LINE_INTERVAL: Duration = Duration::from_secs(60);
/// At the end, a last line unless one was printed this recently.
const FINAL_AFTER: Duration = Duration::from_secs(1);

/// The progress of the runs a thread starts, for a library caller that shows it itself (the
/// Python module's tqdm bar): the caller puts a `Watch` on the thread that runs the command
/// (`watch_this_thread`), and every pass started there publishes its counter to it.
#[derive(Default)]
pub struct Watch {
    now: Mutex<Option<Watched>>,
}

/// The pass a `Watch` sees: its total, its counter, its phases.
type Watched = (u64, Arc<AtomicU64>, Arc<Phases>);

/// Where a watched run is: instance-revolutions done and in all (of the pass under way), and
/// the phase under way.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Seen {
    pub done: u64,
    pub total: u64,
    pub phase: Option<&'static str>,
}

impl Watch {
    /// Where the run is; None before its first pass has started.
    pub fn seen(&self) -> Option<Seen> {
        let now = self.now.lock().unwrap_or_else(|e| e.into_inner());
        now.as_ref().map(|(total, counter, phases)| Seen {
            done: counter.load(Ordering::Relaxed).min(*total),
            total: *total,
            phase: phases.current().map(|p| p.doing()),
        })
    }
}

thread_local! {
    static WATCH: std::cell::RefCell<Option<Arc<Watch>>> = const { std::cell::RefCell::new(None) };
}

/// Makes `watch` see the passes this thread starts from now on.
pub fn watch_this_thread(watch: Arc<Watch>) {
    WATCH.with(|w| *w.borrow_mut() = Some(watch));
}

/// Progress on stderr, fed from an atomic counter of instance-revolutions.
pub struct Progress {
    done: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

/// "h:mm:ss" for a duration in seconds.
fn clock(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}

/// Columns a progress line stays within.
const COLUMNS: usize = 80;

/// One progress line (at most 80 columns): percent done, elapsed time, the time left at the mean
/// rate so far, and the phase under way when it fits.
pub fn progress_line(pos: u64, total: u64, elapsed_s: f64, phase: Option<&str>) -> String {
    let frac = if total == 0 {
        1.0
    } else {
        pos.min(total) as f64 / total as f64
    };
    let left = elapsed_s * (1.0 - frac) / frac;
    let eta = if frac <= 0.0 {
        "?".into()
    } else if left >= 1e4 * 3600.0 {
        "> 9999 h".into()
    } else {
        clock(left)
    };
    let line = format!(
        "gpusweep: {:3.0} % of {} inst-revs, {} elapsed, ETA {eta}",
        100.0 * frac,
        human(total),
        clock(elapsed_s)
    );
    match phase {
        Some(p) if line.chars().count() + 2 + p.chars().count() <= COLUMNS => {
            format!("{line}, {p}")
        }
        _ => line,
    }
}

/// A count with an SI prefix: 950, 12.3k, 4.56M, 7.89G.
fn human(n: u64) -> String {
    let x = n as f64;
    match n {
        0..1_000 => n.to_string(),
        1_000..1_000_000 => format!("{:.1}k", x / 1e3),
        1_000_000..1_000_000_000 => format!("{:.2}M", x / 1e6),
        1_000_000_000..1_000_000_000_000 => format!("{:.2}G", x / 1e9),
        _ => format!("{:.2}T", x / 1e12),
    }
}

impl Progress {
    pub fn start(
        total: u64,
        quiet: bool,
        counter: Arc<AtomicU64>,
        phases: Arc<Phases>,
    ) -> Progress {
        WATCH.with(|w| {
            if let Some(w) = &*w.borrow() {
                *w.now.lock().unwrap_or_else(|e| e.into_inner()) =
                    Some((total, counter.clone(), phases.clone()));
            }
        });
        let done = Arc::new(AtomicBool::new(false));
        if quiet {
            return Progress { done, handle: None };
        }
        let d = done.clone();
        let terminal = std::io::stderr().is_terminal();
        let handle = std::thread::spawn(move || {
            if terminal {
                bar(total, &d, &counter, &phases);
            } else {
                lines(total, &d, &counter, &phases);
            }
        });
        Progress {
            done,
            handle: Some(handle),
        }
    }

    pub fn finish(mut self) {
        self.stop();
    }

    fn stop(&mut self) {
        self.done.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// The terminal's bar: as wide as the terminal allows ({wide_bar}), so it never wraps.
fn bar(total: u64, done: &AtomicBool, counter: &AtomicU64, phases: &Phases) {
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{wide_bar}] {percent:>3}% ETA {eta} {msg:11}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    while !done.load(Ordering::Relaxed) {
        bar.set_message(phases.current().map_or("", |p| p.doing()));
        bar.set_position(counter.load(Ordering::Relaxed).min(total));
        std::thread::sleep(Duration::from_millis(100));
    }
    bar.set_position(counter.load(Ordering::Relaxed).min(total));
    bar.finish_and_clear();
}

/// Plain lines for a log: one per STEP_PERCENT passed, or after LINE_INTERVAL without one (also
/// at 100 %, while the files are written), and a last one at the end.
fn lines(total: u64, done: &AtomicBool, counter: &AtomicU64, phases: &Phases) {
    let start = Instant::now();
    let (mut shown, mut last) = (0u64, Instant::now());
    let percent = |pos: u64| (pos.min(total) * 100).checked_div(total).unwrap_or(100);
    loop {
        let finished = done.load(Ordering::Relaxed);
        let pos = counter.load(Ordering::Relaxed);
        let p = percent(pos);
        let due = p >= shown + STEP_PERCENT || (last.elapsed() >= LINE_INTERVAL && pos > 0);
        // The last line says the run's whole time, unless one was just printed.
        let last_due = shown < 100 || last.elapsed() >= FINAL_AFTER;
        if (due && !finished) || (finished && last_due && pos > 0) {
            let phase = phases.current().map(|p| p.doing());
            crate::error::say!(
                "{}",
                progress_line(pos, total, start.elapsed().as_secs_f64(), phase)
            );
            (shown, last) = (p - p % STEP_PERCENT, Instant::now());
            if finished {
                shown = 100;
            }
        }
        if finished {
            break;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_progress_line_fits_80_columns_and_says_how_long_is_left() {
        let l = progress_line(250, 1000, 30.0, Some("lambda1"));
        assert_eq!(
            l,
            "gpusweep:  25 % of 1.0k inst-revs, 0:00:30 elapsed, ETA 0:01:30, lambda1"
        );
        // The longest phase name fits any run shorter than 10 hours of 10^12 instance-revs.
        let long = progress_line(
            500_000_000_000,
            999_999_999_999,
            35_000.0,
            Some("integrating"),
        );
        assert!(
            long.chars().count() <= 80 && long.ends_with("integrating"),
            "{long}"
        );
        let worst = progress_line(1, 999_999_999_999_999, 3.5e7, Some("integrating"));
        assert!(worst.chars().count() <= 80, "{worst}");
        assert!(
            worst.ends_with("ETA > 9999 h"),
            "the phase left out: {worst}"
        );
        assert!(progress_line(0, 10, 1.0, None).ends_with("ETA ?"));
        assert!(progress_line(5, 0, 1.0, None).contains("100 %"));
        assert_eq!(human(1_500), "1.5k");
        assert_eq!(human(2_340_000), "2.34M");
    }
}
