//! SIGINT and SIGTERM as a request to stop at the next chunk boundary, so that a stopped run
//! leaves a consistent checkpoint; a second SIGINT ends the process at once.

use std::sync::Arc;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

static FLAGS: OnceLock<[(Arc<AtomicBool>, &'static str); 2]> = OnceLock::new();

/// Installs the handlers (the binary does, once; a library caller may not want them).
pub fn install() -> std::io::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let flags = FLAGS.get_or_init(|| {
        [
            (Arc::new(AtomicBool::new(false)), "SIGINT"),
            (Arc::new(AtomicBool::new(false)), "SIGTERM"),
        ]
    });
    // A second Ctrl-C while the first waits for the chunk to end exits with 130 straight away.
    signal_hook::flag::register_conditional_shutdown(SIGINT, 130, flags[0].0.clone())?;
    signal_hook::flag::register(SIGINT, flags[0].0.clone())?;
    signal_hook::flag::register(SIGTERM, flags[1].0.clone())?;
    Ok(())
}

/// The signal that asked the run to stop, if one has.
pub fn requested() -> Option<&'static str> {
    FLAGS
        .get()?
        .iter()
        .find(|(f, _)| f.load(Ordering::Relaxed))
        .map(|(_, n)| *n)
}
