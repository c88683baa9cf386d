//! SIGINT and SIGTERM as a request to stop: the running chunk stops within a revolution (it is
//! dropped; the completed parts stay a consistent checkpoint) and the run ends with the resume
//! command; a second signal ends the process at once.

use crate::integrate::cancel;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, OnceLock};

static FLAGS: OnceLock<[(Arc<AtomicBool>, &'static str); 2]> = OnceLock::new();
/// A stop asked for by a library caller, not a signal of ours: the Python module's
/// KeyboardInterrupt, which Python's own SIGINT handler catches before any handler here could.
static ASKED: Mutex<Option<&'static str>> = Mutex::new(None);

/// Installs the handlers (the binary does, once; a library caller may not want them).
pub fn install() -> std::io::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let flags = FLAGS.get_or_init(|| {
        [
            (Arc::new(AtomicBool::new(false)), "SIGINT"),
            (Arc::new(AtomicBool::new(false)), "SIGTERM"),
        ]
    });
    // A second signal while the first is being acted on exits at once (130 after SIGINT, 143
    // after SIGTERM, as a shell reports them).
    signal_hook::flag::register_conditional_shutdown(SIGINT, 130, flags[0].0.clone())?;
    signal_hook::flag::register_conditional_shutdown(SIGTERM, 143, flags[1].0.clone())?;
    for (signal, (flag, _)) in [SIGINT, SIGTERM].into_iter().zip(flags) {
        signal_hook::flag::register(signal, flag.clone())?;
        // The integrators read this one once a revolution: the running chunk stops too.
        signal_hook::flag::register(signal, cancel::flag())?;
    }
    Ok(())
}

/// Asks the runs in progress to stop as a signal does (at the next chunk boundary, the running
/// chunk within a revolution, every completed part kept); `by` names the request in the error.
pub fn request(by: &'static str) {
    *ASKED.lock().unwrap_or_else(|e| e.into_inner()) = Some(by);
    cancel::request();
}

/// Forgets every stop asked for, so that a later run in the same process (a library caller's
/// next call) starts unstopped.
pub fn reset() {
    *ASKED.lock().unwrap_or_else(|e| e.into_inner()) = None;
    for (f, _) in FLAGS.get().into_iter().flatten() {
        f.store(false, Ordering::Relaxed);
    }
    cancel::reset();
}

/// The signal (or library request) that asked the run to stop, if one has.
pub fn requested() -> Option<&'static str> {
    let signal = FLAGS
        .get()
        .and_then(|flags| flags.iter().find(|(f, _)| f.load(Ordering::Relaxed)))
        .map(|(_, n)| *n);
    signal.or(*ASKED.lock().unwrap_or_else(|e| e.into_inner()))
}
