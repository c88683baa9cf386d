//! `gpusweep merge DIR… --out DIR`: the folders of a run's shards combined into exactly the
//! files the run writes in one piece (run.json lists the shards), after checking that they are
//! the shards of one run, all of them, each complete.

use super::assemble::assemble;
use super::basin;
use super::key::RunKey;
use super::map::finish_map;
use super::pass::Pass;
use super::record::{ShardRecord, read_shard_record};
use crate::error::{Error, Result};
use crate::report::atomic;
use crate::report::columnar::Format;
use crate::report::parts::{self, Checkpoint, differences};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Reads shard folder `dir`'s checkpoint, naming the folder when it has none.
fn open(dir: &Path) -> Result<Checkpoint> {
    // A link in the checkpoint's place is not followed: the parts would be another folder's.
    if !std::fs::symlink_metadata(dir.join(parts::DIR)).is_ok_and(|m| m.is_dir()) {
        return Err(Error::arg(
            "merge",
            format!(
                "{} holds no shard (no {} folder, or a link in its place): run it with --shard \
                    I/N first",
                dir.display(),
                parts::DIR
            ),
        ));
    }
    let cp = Checkpoint::read(&dir.join(parts::DIR))?;
    cp.verify_intact()?;
    Ok(cp)
}

/// Checks that `cps` (read from `dirs`) are every shard of one run, each complete; returns them
/// and their records in shard order.
fn check(dirs: &[PathBuf], cps: Vec<Checkpoint>) -> Result<Vec<(Checkpoint, ShardRecord)>> {
    let first = cps[0].header.clone();
    let name = |d: &PathBuf| d.display().to_string();
    for (d, cp) in dirs.iter().zip(&cps) {
        let h = &cp.header;
        let Some(s) = h.shard else {
            return Err(Error::arg(
                "merge",
                format!("{} is a whole run's checkpoint, not a shard", name(d)),
            ));
        };
        if h.kind != first.kind {
            return Err(Error::arg(
                "merge",
                format!(
                    "{} is a {} shard and {} a {} shard",
                    name(&dirs[0]),
                    first.kind,
                    name(d),
                    h.kind
                ),
            ));
        }
        let diff = differences(&first.key, &h.key);
        if !diff.is_empty() {
            return Err(Error::arg(
                "merge",
                format!(
                    "{} and {} are shards of different runs: {} differ",
                    name(&dirs[0]),
                    name(d),
                    diff.join(", ")
                ),
            ));
        }
        if (h.instances, h.group) != (first.instances, first.group)
            || Some(s.count) != first.shard.map(|f| f.count)
        {
            return Err(Error::arg(
                "merge",
                format!(
                    "{} and {} split different runs: {} and {} instances in {} and {} shards",
                    name(&dirs[0]),
                    name(d),
                    first.instances,
                    h.instances,
                    first.shard.map_or(1, |f| f.count),
                    s.count
                ),
            ));
        }
    }
    let count = first.shard.expect("checked").count;
    let mut by_index: Vec<Option<(Checkpoint, ShardRecord, &PathBuf)>> =
        (0..count).map(|_| None).collect();
    for (d, cp) in dirs.iter().zip(cps) {
        let s = cp.header.shard.expect("checked");
        if let Some((_, _, other)) = &by_index[s.index as usize] {
            return Err(Error::arg(
                "merge",
                format!(
                    "shard {} is given twice: {} and {}",
                    s.label(),
                    name(other),
                    name(d)
                ),
            ));
        }
        let missing = cp.missing(cp.own_instances());
        if !missing.is_empty() {
            let shown: Vec<String> = missing
                .iter()
                .take(3)
                .map(|m| format!("{}..{}", m.start, m.end))
                .collect();
            return Err(Error::arg(
                "merge",
                format!(
                    "shard {} in {} is incomplete (instances {} missing): finish it with its \
                        command and --resume",
                    s.label(),
                    name(d),
                    shown.join(", ")
                ),
            ));
        }
        let record = read_shard_record(&cp)?;
        by_index[s.index as usize] = Some((cp, record, d));
    }
    let absent: Vec<String> = by_index
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(i, _)| format!("{i}/{count}"))
        .collect();
    if !absent.is_empty() {
        return Err(Error::arg(
            "merge",
            format!(
                "shard(s) {} missing: a merge needs every shard of the run",
                absent.join(", ")
            ),
        ));
    }
    Ok(by_index
        .into_iter()
        .map(|s| s.map(|(c, r, _)| (c, r)).expect("checked"))
        .collect())
}

/// Merges the shard folders `dirs` into `out`; returns the files written.
pub fn run_merge(
    dirs: &[PathBuf],
    out: &Path,
    force: bool,
    quiet: bool,
    format: Format,
    command: Vec<String>,
) -> Result<Vec<PathBuf>> {
    if dirs.is_empty() {
        return Err(Error::arg("merge", "needs the shard folders to combine"));
    }
    let started = Instant::now();
    // Merging into a shard's folder or its checkpoint would replace (with --force: delete) the
    // parts it reads.
    let target = atomic::resolved(out);
    if let Some(d) = dirs
        .iter()
        .find(|d| target.starts_with(atomic::resolved(d)))
    {
        return Err(Error::arg(
            "--out",
            format!(
                "{} is inside the shard folder {}: merge into a folder of its own",
                out.display(),
                d.display()
            ),
        ));
    }
    let cps = dirs.iter().map(|d| open(d)).collect::<Result<Vec<_>>>()?;
    let shards = check(dirs, cps)?;
    let kind = shards[0].0.header.kind.clone();
    let key = shards[0].0.header.key.clone();
    let created = !out.exists();
    atomic::prepare_dir(out, force, dirs)?;
    let merged = write_merged(
        shards, &kind, key, out, force, quiet, format, command, started,
    );
    if merged.is_err() && created {
        // A failed merge leaves no folder of its own behind.
        atomic::discard_new_dir(out);
    }
    merged
}

#[allow(
    clippy::too_many_arguments,
    reason = "the checked shards and everything the merged run.json records"
)]
fn write_merged(
    shards: Vec<(Checkpoint, ShardRecord)>,
    kind: &str,
    key: serde_json::Value,
    out: &Path,
    force: bool,
    quiet: bool,
    format: Format,
    command: Vec<String>,
    started: Instant,
) -> Result<Vec<PathBuf>> {
    let (cps, records): (Vec<Checkpoint>, Vec<ShardRecord>) = shards.into_iter().unzip();
    let refs: Vec<&Checkpoint> = cps.iter().collect();
    let info = records[0].backend.clone();
    let files = match kind {
        "basin" => basin::merge(&key, &refs, out, force, quiet, info, records, started)?,
        _ => {
            let key: RunKey = serde_json::from_value(key)
                .map_err(|e| Error::arg("merge", format!("unreadable run key: {e}")))?;
            let spec = key.spec(out.to_path_buf(), force, quiet);
            // auto: by the CSV the samples would make (about 3 bytes of text per byte of part).
            let format = format.resolve(3 * refs.iter().map(|c| c.bytes()).sum::<u64>());
            let pass = Pass::new(&key.config, &spec, None, key.precision, format)?;
            let outcome = assemble(&pass, &refs, info, command, records, started)?;
            if kind == "map" {
                finish_map(&spec, &outcome)?.files
            } else {
                outcome.files
            }
        }
    };
    Ok(files)
}
