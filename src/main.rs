//! The `gpusweep` binary: parses the command line (`gpusweep::cli`), runs it, and turns an error
//! into `gpusweep: <what went wrong>` and a non-zero exit.

use gpusweep::cli::args::{Cli, run};
use std::io::Write as _;
use std::process::ExitCode;

#[allow(unsafe_code, reason = "set_var before any thread exists")]
fn main() -> ExitCode {
    // Mesa's Vulkan drivers print "XDG_RUNTIME_DIR is invalid" on every probe when it is unset
    // (a headless server, CI); nothing here uses it, so point it at the temp folder.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        // SAFETY: first statement of main, before any other thread exists.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir()) };
    }
    let cli = match Cli::try_parse_with_defaults() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                let _ = write!(std::io::stdout(), "{e}");
                return ExitCode::SUCCESS;
            }
            let msg = e.to_string();
            let msg = msg.strip_prefix("error: ").unwrap_or(&msg).trim_end();
            // clap's message spans lines (the usage): they are kept, its argument is cut.
            let _ = writeln!(
                std::io::stderr(),
                "gpusweep: {}",
                gpusweep::error::printable(msg, true)
            );
            return ExitCode::from(2);
        }
    };
    // SIGINT/SIGTERM stop a run at its next chunk boundary with its checkpoint kept.
    if let Err(e) = gpusweep::commands::stop::install() {
        gpusweep::error::say_line(&format!(
            "gpusweep: warning: no SIGINT/SIGTERM handler ({e}): a signal ends the run at once \
                (completed chunks are still kept)"
        ));
    }
    match run(cli, std::env::args().collect()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            gpusweep::error::say_line(&format!("gpusweep: {e}"));
            ExitCode::FAILURE
        }
    }
}
