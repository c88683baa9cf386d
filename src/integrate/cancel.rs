//! A process-wide request to stop integrating, set from a signal handler (commands::stop) and
//! read by every integrator once a revolution (the GPU engine once a dispatch), so that a run
//! stops inside a chunk instead of at its end.

use crate::error::{Error, Result};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// The flag itself, for a signal handler to set (signal_hook's `flag::register`).
pub fn flag() -> Arc<AtomicBool> {
    FLAG.get_or_init(Default::default).clone()
}

/// Asks every integration in progress to stop.
pub fn request() {
    flag().store(true, Ordering::Relaxed);
}

/// Withdraws the request (commands::stop::reset, before a library caller's next run).
pub fn reset() {
    flag().store(false, Ordering::Relaxed);
}

/// Whether a stop has been asked for.
#[inline]
pub fn requested() -> bool {
    FLAG.get().is_some_and(|f| f.load(Ordering::Relaxed))
}

/// Err(Stopped) once a stop has been asked for: what an engine returns for the chunk it was
/// integrating (its results are incomplete; the caller drops the chunk).
pub fn check() -> Result<()> {
    if requested() {
        Err(Error::Stopped("stopped by a signal".into()))
    } else {
        Ok(())
    }
}
