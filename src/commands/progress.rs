//! Progress on stderr, fed from an atomic counter of instance-revolutions that the engines
//! advance from their worker threads: a bar with ETA on a terminal, and on anything else (a
//! Slurm log, a pipe) a plain line every few percent, so a batch log shows the run moving.

use std::io::IsTerminal;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Without a terminal: a line each time the run passes another STEP_PERCENT, and at least one
/// every LINE_INTERVAL while it moves.
const STEP_PERCENT: u64 = 5;
const LINE_INTERVAL: Duration = Duration::from_secs(60);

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

/// One progress line (at most 80 columns for any run shorter than 10^4 hours so far): percent done,
/// elapsed time and the time left at the mean rate so far.
pub fn progress_line(pos: u64, total: u64, elapsed_s: f64) -> String {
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
    format!(
        "gpusweep: {:3.0} % of {} instance-revs, {} elapsed, ETA {eta}",
        100.0 * frac,
        human(total),
        clock(elapsed_s)
    )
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
    pub fn start(total: u64, quiet: bool, counter: Arc<AtomicU64>) -> Progress {
        let done = Arc::new(AtomicBool::new(false));
        if quiet {
            return Progress { done, handle: None };
        }
        let d = done.clone();
        let terminal = std::io::stderr().is_terminal();
        let handle = std::thread::spawn(move || {
            if terminal {
                bar(total, &d, &counter);
            } else {
                lines(total, &d, &counter);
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
fn bar(total: u64, done: &AtomicBool, counter: &AtomicU64) {
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{wide_bar}] {percent:>3}% ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    while !done.load(Ordering::Relaxed) {
        bar.set_position(counter.load(Ordering::Relaxed).min(total));
        std::thread::sleep(Duration::from_millis(100));
    }
    bar.set_position(counter.load(Ordering::Relaxed).min(total));
    bar.finish_and_clear();
}

/// Plain lines for a log: one per STEP_PERCENT passed, or after LINE_INTERVAL without one, and
/// a last one at the end.
fn lines(total: u64, done: &AtomicBool, counter: &AtomicU64) {
    let start = Instant::now();
    let (mut shown, mut last) = (0u64, Instant::now());
    let percent = |pos: u64| (pos.min(total) * 100).checked_div(total).unwrap_or(100);
    loop {
        let finished = done.load(Ordering::Relaxed);
        let pos = counter.load(Ordering::Relaxed);
        let p = percent(pos);
        let due = p >= shown + STEP_PERCENT || (last.elapsed() >= LINE_INTERVAL && pos > 0);
        if (due && p < 100) || (finished && shown < 100 && pos > 0) {
            eprintln!(
                "{}",
                progress_line(pos, total, start.elapsed().as_secs_f64())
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
        let l = progress_line(250, 1000, 30.0);
        assert_eq!(
            l,
            "gpusweep:  25 % of 1.0k instance-revs, 0:00:30 elapsed, ETA 0:01:30"
        );
        let worst = progress_line(1, 999_999_999_999_999, 3.5e7);
        assert!(worst.chars().count() <= 80, "{worst}");
        assert!(worst.ends_with("ETA > 9999 h"), "{worst}");
        assert!(progress_line(0, 10, 1.0).ends_with("ETA ?"));
        assert!(progress_line(5, 0, 1.0).contains("100 %"));
        assert_eq!(human(1_500), "1.5k");
        assert_eq!(human(2_340_000), "2.34M");
    }
}
