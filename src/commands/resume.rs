//! Claiming the output folder, and what a stopped, failed or resumable run says: the command
//! that resumes it and the command that reproduces it.

use super::record::ShardRecord;
use super::spec::SweepSpec;
use crate::engine::backend::BackendInfo;
use crate::error::{Error, Result};
use crate::report::atomic;
use crate::report::parts::Checkpoint;
use std::ops::Range;

/// Claims `spec.out` for this run: a resumed run's folder as it is, any other as prepare_dir
/// does (refusing another run's files unless --force).
pub fn claim_out(spec: &SweepSpec) -> Result<()> {
    if spec.resume {
        atomic::prepare_dir_resume(&spec.out)
    } else {
        atomic::prepare_dir(&spec.out, spec.force, &spec.reads)
    }
}

/// The command line as a shell would read it back, with --resume added.
pub(super) fn resume_command(command: &[String]) -> String {
    let mut words = command.to_vec();
    if !command.iter().any(|a| a == "--resume") {
        words.push("--resume".into());
    }
    shell_words(&words)
}

/// Options that say only where or how a run ran, not what it computes: the pages' command
/// leaves them out, so that a resumed, re-chunked, sharded or Parquet run writes the pages of the
/// plain run. The first group takes a value.
const HOW_IT_RAN: [&[&str]; 2] = [
    &[
        "--out",
        "--shard",
        "--chunk",
        "--format",
        "--devices",
        "--dispatch-steps",
    ],
    &["--resume", "--force", "--quiet"],
];

/// The command that reproduces the run's results, for the pages: the user's command (a shard's,
/// for merged shards) as `gpusweep …` without the options of HOW_IT_RAN.
pub fn reproduce_command(command: &[String], shards: &[ShardRecord]) -> String {
    let command = shards.first().map_or(command, |s| &s.command[..]);
    let mut words = vec!["gpusweep".to_string()];
    let mut args = command.iter().skip(1);
    while let Some(a) = args.next() {
        let name = a.split('=').next().unwrap_or(a);
        if HOW_IT_RAN[0].contains(&name) {
            if !a.contains('=') {
                args.next();
            }
        } else if !HOW_IT_RAN[1].contains(&a.as_str()) {
            words.push(a.clone());
        }
    }
    shell_words(&words)
}

/// The command line as a shell would read it back.
pub fn shell_words(command: &[String]) -> String {
    let quote = |a: &String| {
        if a.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_=:.,/+@".contains(c))
        {
            a.clone()
        } else {
            format!("'{}'", a.replace('\'', "'\\''"))
        }
    };
    command.iter().map(quote).collect::<Vec<_>>().join(" ")
}

/// The error of a run that stops with `cp` kept: why, how much is kept, how to resume.
pub(super) fn stopped(
    why: String,
    cp: &Checkpoint,
    mine: &Range<u64>,
    command: &[String],
) -> Error {
    let done = cp.done_in(mine);
    Error::Stopped(format!(
        "{why}\n  {done} of {} instances are kept in the checkpoint {}; finish the run with:\n  {}",
        mine.end - mine.start,
        cp.dir.display(),
        resume_command(command)
    ))
}

/// Between chunks: a SIGINT or SIGTERM stops the run here, with every completed part kept.
pub fn checkpoint_boundary(cp: &Checkpoint, mine: &Range<u64>, command: &[String]) -> Result<()> {
    match super::stop::requested() {
        Some(signal) => Err(stopped(
            format!("stopped by {signal} at a chunk boundary"),
            cp,
            mine,
            command,
        )),
        None => Ok(()),
    }
}

/// A chunk that failed (a device lost, a map error): the error, with the checkpoint kept.
pub fn failed_mid_run(
    e: Error,
    info: &BackendInfo,
    cp: &Checkpoint,
    mine: &Range<u64>,
    command: &[String],
) -> Error {
    if let Some(signal) = super::stop::requested() {
        return stopped(
            format!(
                "stopped by {signal} inside a chunk (its instances are computed again on resume)"
            ),
            cp,
            mine,
            command,
        );
    }
    let hint = if info.kind == "gpu" {
        " (add --backend cpu to finish on the CPU)"
    } else {
        ""
    };
    stopped(format!("{e}{hint}"), cp, mine, command)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::parts::Shard;

    #[test]
    fn the_pages_command_leaves_out_how_the_run_ran() {
        let argv = |s: &str| s.split(' ').map(String::from).collect::<Vec<_>>();
        let whole = argv("./target/release/gpusweep --speeds 1:2:1 --out o --quiet --chunk 4");
        let cut = argv("gpusweep --resume --speeds 1:2:1 --out=p --format parquet --force");
        let want = "gpusweep --speeds 1:2:1";
        assert_eq!(reproduce_command(&whole, &[]), want);
        assert_eq!(reproduce_command(&cut, &[]), want);
        // Merged shards: a shard's command, without its --shard.
        let shard = ShardRecord {
            shard: Shard { index: 1, count: 3 },
            folder: "s1".into(),
            command: argv(
                "gpusweep --speeds 1:2:1 --shard 1/3 --out s1 --ic 0,0,1e-6,0,0,0,0,0,0,0,0,0",
            ),
            backend: BackendInfo::cpu("avx2", "test"),
            wall_time_s: 1.0,
        };
        assert_eq!(
            reproduce_command(&argv("gpusweep merge s0 s1 s2 --out m"), &[shard]),
            "gpusweep --speeds 1:2:1 --ic 0,0,1e-6,0,0,0,0,0,0,0,0,0"
        );
        // A value with spaces is quoted as a shell reads it back.
        assert_eq!(
            reproduce_command(&["g".into(), "--config".into(), "my cfg.toml".into()], &[]),
            "gpusweep --config 'my cfg.toml'"
        );
    }
}
