//! The checkpoint of a run: every completed part (a range of whole instance groups) as files in
//! `<out>/.gpusweep-parts/`, beside the key of the run they belong to. A resumed run continues
//! from it, a shard's folder is one, and `merge` assembles a single run's files from several.
//!
//! A part is two files: `part-A-B.samples` (the stroboscopic samples of instances A..B, binary,
//! little-endian f64) and `part-A-B.mp` (its analysis, MessagePack, every f64 bit for bit). Both
//! are written under temporary names and renamed; the `.mp` is renamed last, so a part whose
//! `.mp` exists is complete, and a kill at any instant leaves only complete parts.
//!
//! Every part is verifiable on its own: its `.mp` records its instance range, the hash of the run
//! it belongs to (`run_hash` of key.json's kind, key and size), the length and BLAKE3 hash of its
//! `.samples`, and ends in the BLAKE3 hash of its own bytes. `Checkpoint::verify` checks every part
//! against these before anything is computed or assembled: a flipped bit, a truncated or swapped
//! file, a part of another run or one that overlaps another is found and named.

use super::atomic::{self, AtomicFile};
use super::names::MAX_KEY_BYTES;
use crate::error::{Error, Result};
use crate::model::equations::{DIM, State};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::io::{BufReader, Read, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};

/// The checkpoint folder inside a run's output folder.
pub const DIR: &str = super::names::CHECKPOINT_DIR;
const HEADER: &str = "key.json";

/// Largest `.mp` read (a part's per-instance results; a chunk of 10⁶ analysed instances holds
/// a few hundred MB).
const MAX_PART_BYTES: u64 = 8 << 30;

/// One shard of a run: `index` of `count`, from 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

impl Shard {
    /// The units (instance groups) of `units` this shard takes: consecutive, and balanced to
    /// within one unit.
    pub fn units(&self, units: u64) -> Range<u64> {
        let (i, n) = (self.index as u64, self.count as u64);
        (units * i / n)..(units * (i + 1) / n)
    }

    pub fn label(&self) -> String {
        format!("{}/{}", self.index, self.count)
    }
}

/// What a checkpoint's parts belong to: the run's key (every setting that changes a result, as
/// JSON), the ensemble's size and grouping, and the shard. Written as key.json.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Header {
    /// "sweep", "map" or "basin".
    pub kind: String,
    pub key: serde_json::Value,
    pub instances: u64,
    /// Instances per unit: a unit is never split between parts or shards.
    pub group: u64,
    pub shard: Option<Shard>,
    /// The command line of the run that created the checkpoint.
    pub command: Vec<String>,
}

/// The dotted paths (two levels deep) where two keys differ.
pub fn differences(a: &serde_json::Value, b: &serde_json::Value) -> Vec<String> {
    use serde_json::Value::Object;
    let mut out = Vec::new();
    if let (Object(x), Object(y)) = (a, b) {
        let mut names: Vec<&String> = x.keys().chain(y.keys()).collect();
        names.sort();
        names.dedup();
        for n in names {
            match (x.get(n), y.get(n)) {
                (Some(Object(p)), Some(Object(q))) => {
                    let mut inner: Vec<&String> = p.keys().chain(q.keys()).collect();
                    inner.sort();
                    inner.dedup();
                    out.extend(
                        inner
                            .into_iter()
                            .filter(|m| p.get(*m) != q.get(*m))
                            .map(|m| format!("{n}.{m}")),
                    );
                }
                (u, v) if u != v => out.push(n.clone()),
                _ => {}
            }
        }
    } else if a != b {
        out.push("key".into());
    }
    out
}

/// A completed part as read back: its instance range, the backend that computed it and its
/// analysis payload, with what proves it belongs where it lies (`PartSeal`).
#[derive(Serialize, Deserialize)]
pub struct Part<T> {
    pub start: u64,
    pub end: u64,
    pub backend: String,
    #[serde(flatten)]
    pub seal: PartSeal,
    pub data: T,
}

/// What a part's `.mp` records to be checked against: the run it belongs to and its samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PartSeal {
    /// `run_hash` of the run that wrote it (hex).
    pub run: String,
    /// Length of its `.samples` file, bytes.
    pub samples_len: u64,
    /// BLAKE3 of its `.samples` file (hex).
    pub samples_hash: String,
}

/// A part's `.mp` read for its range and seal only (the analysis payload is skipped).
#[derive(Deserialize)]
struct PartHead {
    start: u64,
    end: u64,
    #[serde(flatten)]
    seal: PartSeal,
}

/// The seal of a record kept beside the parts (a shard's shard.json): BLAKE3 of the run's
/// `run_hash` and of the record's JSON, hex. A record edited by hand, or copied from another
/// run's shard, no longer matches it.
pub fn record_seal(h: &Header, record: &serde_json::Value) -> String {
    let mut hasher = blake3::Hasher::new();
    hasher.update(run_hash(h).as_bytes());
    hasher.update(record.to_string().as_bytes());
    hasher.finalize().to_hex().to_string()
}

/// The identity of a run's parts: BLAKE3 of its kind, key and size (what key.json says, less
/// the shard and command, which differ between the shards of one run), hex.
pub fn run_hash(h: &Header) -> String {
    let id = serde_json::json!({
        "kind": h.kind,
        "key": h.key,
        "instances": h.instances,
        "group": h.group,
    });
    blake3::hash(id.to_string().as_bytes()).to_hex().to_string()
}

/// What is wrong with a part of a checkpoint.
#[derive(Clone, Debug, PartialEq)]
pub enum Damage {
    /// Its bytes no longer match what it recorded: recomputed on resume, refused by merge.
    Corrupt(String),
    /// It belongs to another run, or covers instances another part covers, or lies outside the
    /// run: refused by resume and merge alike (it was put there, not broken).
    Foreign(String),
}

/// One part of a checkpoint that failed verification.
#[derive(Clone, Debug)]
pub struct Bad {
    /// The part's file name (`part-A-B.mp`, or its `.samples` with no `.mp`).
    pub file: String,
    pub range: Option<Range<u64>>,
    pub damage: Damage,
}

impl Bad {
    pub fn describe(&self) -> String {
        let (Damage::Corrupt(why) | Damage::Foreign(why)) = &self.damage;
        format!("{}: {why}", self.file)
    }
}

const HASH_LEN: usize = 32;

/// The file name of part `r` with extension `ext` (`mp` or `samples`).
pub fn name(r: &Range<u64>, ext: &str) -> String {
    format!("part-{:012}-{:012}.{ext}", r.start, r.end)
}

/// The range a part file name carries (`part-A-B.EXT`), with its extension.
fn parse_name(n: &str) -> Option<(Range<u64>, &str)> {
    let (mid, ext) = n.strip_prefix("part-")?.split_once('.')?;
    let (a, b) = mid.split_once('-')?;
    let digits = |s: &str| s.len() == 12 && s.bytes().all(|c| c.is_ascii_digit());
    (digits(a) && digits(b)).then(|| (a.parse().unwrap()..b.parse().unwrap(), ext))
}

/// A run's checkpoint folder, opened for writing parts or reading them.
pub struct Checkpoint {
    pub dir: PathBuf,
    pub header: Header,
    done: std::sync::Mutex<Vec<Range<u64>>>,
}

impl Checkpoint {
    /// Opens `out`'s checkpoint for the run `header`. With `resume`, an existing checkpoint must
    /// belong to the same run (the error names every differing field) and its parts are kept;
    /// without, any old checkpoint is removed (prepare_dir has already refused another run's
    /// folder unless --force).
    pub fn open(out: &Path, header: Header, resume: bool) -> Result<Checkpoint> {
        let dir = out.join(DIR);
        if resume && dir.join(HEADER).exists() {
            let old = Checkpoint::read(&dir)?;
            let diff = differences(&old.header.key, &header.key);
            if !diff.is_empty() {
                return Err(Error::arg(
                    "--resume",
                    format!(
                        "the checkpoint in {} is of a different run: {} changed (a resumed run \
                            must repeat the command; only the backend may change)",
                        dir.display(),
                        diff.join(", ")
                    ),
                ));
            }
            if old.header.shard != header.shard
                || old.header.kind != header.kind
                || old.header.instances != header.instances
                || old.header.group != header.group
            {
                let shown = |h: &Header| {
                    format!(
                        "{} of {} instances in units of {}, shard {}",
                        h.kind,
                        h.instances,
                        h.group,
                        h.shard.map_or("none".into(), |s| s.label())
                    )
                };
                return Err(Error::arg(
                    "--resume",
                    format!(
                        "the checkpoint in {} is of {}, this run is {}",
                        dir.display(),
                        shown(&old.header),
                        shown(&header)
                    ),
                ));
            }
            let cp = Checkpoint { header, ..old };
            cp.verify_for_resume()?;
            return Ok(cp);
        }
        if dir.exists() {
            // prepare_dir has refused a folder that is no checkpoint of this program; an old
            // checkpoint of this program's is cleared of its own files only.
            let mut warnings = Vec::new();
            atomic::remove_checkpoint(&dir, &mut warnings)?;
            if dir.exists() {
                return Err(Error::arg(
                    "--out",
                    format!(
                        "{} holds files gpusweep did not write: move them",
                        dir.display()
                    ),
                ));
            }
        }
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        atomic::record_subdir(out, DIR)?;
        let text = serde_json::to_string_pretty(&header)
            .map_err(|e| Error::io(dir.join(HEADER), e.into()))?
            + "\n";
        let mut f = AtomicFile::create(&dir, HEADER)?;
        f.write_str(&text)?;
        f.commit_unlisted()?;
        Ok(Checkpoint {
            dir,
            header,
            done: Default::default(),
        })
    }

    /// Reads the checkpoint folder `dir` (a shard's, for merge): its header and complete parts.
    pub fn read(dir: &Path) -> Result<Checkpoint> {
        let path = dir.join(HEADER);
        let bytes =
            crate::files::read_own(&path, MAX_KEY_BYTES).map_err(|e| Error::io(&path, e))?;
        let header: Header = serde_json::from_slice(&bytes).map_err(|e| {
            Error::arg(
                path.display().to_string(),
                format!("not a gpusweep checkpoint: {e}"),
            )
        })?;
        let mut done = Vec::new();
        for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
            let n = entry
                .map_err(|e| Error::io(dir, e))?
                .file_name()
                .to_string_lossy()
                .into_owned();
            if let Some((r, "mp")) = parse_name(&n) {
                done.push(r);
            }
        }
        done.sort_by_key(|r| (r.start, r.end));
        Ok(Checkpoint {
            dir: dir.to_path_buf(),
            header,
            done: std::sync::Mutex::new(done),
        })
    }

    /// The complete parts, in instance order.
    pub fn done(&self) -> Vec<Range<u64>> {
        let mut d = self.done.lock().unwrap().clone();
        d.sort_by_key(|r| r.start);
        d
    }

    /// Instances completed within `within`.
    pub fn done_in(&self, within: &Range<u64>) -> u64 {
        self.done()
            .iter()
            .map(|r| {
                r.end
                    .min(within.end)
                    .saturating_sub(r.start.max(within.start))
            })
            .sum()
    }

    /// The ranges of `within` that no complete part covers, in order.
    pub fn missing(&self, within: Range<u64>) -> Vec<Range<u64>> {
        let mut out = Vec::new();
        let mut at = within.start;
        for r in self.done() {
            if r.end <= at || r.start >= within.end {
                continue;
            }
            if r.start > at {
                out.push(at..r.start);
            }
            at = at.max(r.end);
        }
        if at < within.end {
            out.push(at..within.end);
        }
        out
    }

    /// A writer of part `r`'s samples, to be passed back to `commit`.
    pub fn samples_writer(&self, r: &Range<u64>) -> Result<SamplesWriter> {
        Ok(SamplesWriter {
            file: AtomicFile::create(&self.dir, &name(r, "samples"))?,
            bytes: 0,
            hash: blake3::Hasher::new(),
        })
    }

    /// Records part `r` as complete: its samples first, then its analysis, sealed (PartSeal and
    /// the hash of the `.mp` itself at its end).
    pub fn commit<T: Serialize>(
        &self,
        r: Range<u64>,
        backend: &str,
        data: &T,
        samples: SamplesWriter,
    ) -> Result<()> {
        let seal = PartSeal {
            run: run_hash(&self.header),
            samples_len: samples.bytes,
            samples_hash: samples.hash.finalize().to_hex().to_string(),
        };
        samples.file.commit_unlisted()?;
        let part = Part {
            start: r.start,
            end: r.end,
            backend: backend.to_string(),
            seal,
            data,
        };
        let path = self.dir.join(name(&r, "mp"));
        let mut bytes = rmp_serde::to_vec_named(&part)
            .map_err(|e| Error::io(&path, std::io::Error::other(e)))?;
        let own = blake3::hash(&bytes);
        bytes.extend_from_slice(own.as_bytes());
        let mut f = AtomicFile::create(&self.dir, &name(&r, "mp"))?;
        f.writer().write_all(&bytes).map_err(|e| f.error(e))?;
        f.commit_unlisted()?;
        self.done.lock().unwrap().push(r);
        Ok(())
    }

    /// The `.mp` bytes of part `r` without their trailing hash, once that hash matches.
    fn sealed_bytes(&self, file: &str) -> std::result::Result<Vec<u8>, Damage> {
        let path = self.dir.join(file);
        let mut bytes = crate::files::read_own(&path, MAX_PART_BYTES)
            .map_err(|e| Damage::Corrupt(format!("cannot be read: {e}")))?;
        if bytes.len() < HASH_LEN {
            return Err(Damage::Corrupt("truncated".into()));
        }
        let tail = bytes.split_off(bytes.len() - HASH_LEN);
        if blake3::hash(&bytes).as_bytes()[..] != tail[..] {
            return Err(Damage::Corrupt(
                "its checksum does not match its contents".into(),
            ));
        }
        Ok(bytes)
    }

    /// Reads part `r`'s analysis (verify has checked its seal).
    pub fn part<T: DeserializeOwned>(&self, r: &Range<u64>) -> Result<Part<T>> {
        let file = name(r, "mp");
        let path = self.dir.join(&file);
        let bytes = self.sealed_bytes(&file).map_err(|d| {
            Error::io(
                &path,
                std::io::Error::new(std::io::ErrorKind::InvalidData, format!("{d:?}")),
            )
        })?;
        rmp_serde::from_slice(&bytes).map_err(|e| {
            Error::io(
                &path,
                std::io::Error::new(std::io::ErrorKind::InvalidData, e),
            )
        })
    }

    /// Checks every part: its own hash, that its name, recorded range and this run agree, that
    /// its range is whole units inside the run, that no other part covers the same instances,
    /// and that its `.samples` has the recorded length and hash. Returns what failed; the
    /// caller decides (resume recomputes `Corrupt` parts and refuses `Foreign` ones; merge
    /// refuses both). A `.samples` without its `.mp` is a part a kill cut short: harmless,
    /// reported as `Corrupt` so that resume removes it.
    pub fn verify(&self) -> Result<Vec<Bad>> {
        let run = run_hash(&self.header);
        let (n, group) = (self.header.instances, self.header.group.max(1));
        let own = self.own_instances();
        let mut bad = Vec::new();
        let mut good: Vec<Range<u64>> = Vec::new();
        let mut mp = std::collections::BTreeSet::new();
        let mut samples = std::collections::BTreeSet::new();
        for entry in std::fs::read_dir(&self.dir).map_err(|e| Error::io(&self.dir, e))? {
            let n = entry
                .map_err(|e| Error::io(&self.dir, e))?
                .file_name()
                .to_string_lossy()
                .into_owned();
            match parse_name(&n) {
                Some((r, "mp")) => {
                    mp.insert((r.start, r.end));
                }
                Some((r, "samples")) => {
                    samples.insert((r.start, r.end));
                }
                _ => {}
            }
        }
        for &(a, b) in samples.difference(&mp) {
            bad.push(Bad {
                file: name(&(a..b), "samples"),
                range: Some(a..b),
                damage: Damage::Corrupt("a part cut short (no .mp)".into()),
            });
        }
        for &(a, b) in &mp {
            let r = a..b;
            let file = name(&r, "mp");
            let damage = match self.check_part(&file, &r, &run) {
                Ok(()) if a >= b || b > n || a % group != 0 || (b % group != 0 && b != n) => {
                    Some(Damage::Foreign(format!(
                        "instances {a}..{b} are not whole units of this run ({n} instances in \
                            units of {group})"
                    )))
                }
                Ok(()) if a < own.start || b > own.end => Some(Damage::Foreign(format!(
                    "instances {a}..{b} are not this shard's ({}..{})",
                    own.start, own.end
                ))),
                Ok(()) => good.iter().find(|g| g.start < b && a < g.end).map(|g| {
                    Damage::Foreign(format!(
                        "it overlaps part {}..{} (instances {}..{} twice)",
                        g.start,
                        g.end,
                        a.max(g.start),
                        b.min(g.end)
                    ))
                }),
                Err(d) => Some(d),
            };
            match damage {
                Some(damage) => bad.push(Bad {
                    file,
                    range: Some(r),
                    damage,
                }),
                None => good.push(r),
            }
        }
        Ok(bad)
    }

    fn check_part(&self, file: &str, r: &Range<u64>, run: &str) -> std::result::Result<(), Damage> {
        let bytes = self.sealed_bytes(file)?;
        let head: PartHead = rmp_serde::from_slice(&bytes)
            .map_err(|e| Damage::Corrupt(format!("unreadable: {e}")))?;
        if head.seal.run != run {
            return Err(Damage::Foreign(
                "it belongs to another run (its run hash differs from key.json's)".into(),
            ));
        }
        if (head.start, head.end) != (r.start, r.end) {
            return Err(Damage::Foreign(format!(
                "its file name says instances {}..{}, its contents {}..{}",
                r.start, r.end, head.start, head.end
            )));
        }
        let path = self.dir.join(name(r, "samples"));
        let f = crate::files::open_regular(&path, crate::files::Links::Refuse)
            .map_err(|e| Damage::Corrupt(format!("its .samples cannot be read: {e}")))?;
        let len = f.metadata().map(|m| m.len()).unwrap_or(0);
        if len != head.seal.samples_len {
            return Err(Damage::Corrupt(format!(
                "its .samples holds {len} bytes, {} were written",
                head.seal.samples_len
            )));
        }
        let mut hasher = blake3::Hasher::new();
        hasher
            .update_reader(BufReader::with_capacity(1 << 20, f))
            .map_err(|e| Damage::Corrupt(format!("its .samples cannot be read: {e}")))?;
        if hasher.finalize().to_hex().as_str() != head.seal.samples_hash {
            return Err(Damage::Corrupt(
                "its .samples does not match the checksum its .mp recorded".into(),
            ));
        }
        Ok(())
    }

    /// Verifies every part before a resumed run computes anything: a damaged part is removed
    /// (and so computed again), saying so; a foreign or overlapping part refuses the resume.
    /// The instances this checkpoint computes: its shard's whole units, or the whole run.
    pub fn own_instances(&self) -> Range<u64> {
        let (n, group) = (self.header.instances, self.header.group.max(1));
        match self.header.shard {
            Some(s) => {
                let units = n / group;
                let r = s.units(units);
                let end = if r.end == units { n } else { r.end * group };
                r.start * group..end
            }
            None => 0..n,
        }
    }

    fn verify_for_resume(&self) -> Result<()> {
        let bad = self.verify()?;
        let foreign: Vec<String> = bad
            .iter()
            .filter(|b| matches!(b.damage, Damage::Foreign(_)))
            .map(Bad::describe)
            .collect();
        if !foreign.is_empty() {
            return Err(Error::arg(
                "--resume",
                format!(
                    "the checkpoint in {} holds parts that are not this run's: {} (remove them, \
                        or start over with --force)",
                    self.dir.display(),
                    foreign.join("; ")
                ),
            ));
        }
        for b in &bad {
            if b.file.ends_with(".mp") {
                crate::error::say!(
                    "gpusweep: part {} is damaged ({}): computing its instances again",
                    b.file,
                    b.describe().split_once(": ").map_or("", |x| x.1)
                );
            }
            self.drop_part(b)?;
        }
        Ok(())
    }

    /// Refuses a checkpoint with any part that fails verification, naming each (what merge
    /// requires of a shard).
    pub fn verify_intact(&self) -> Result<()> {
        let bad = self.verify()?;
        if bad.is_empty() {
            return Ok(());
        }
        let shown: Vec<String> = bad.iter().take(5).map(Bad::describe).collect();
        Err(Error::arg(
            "merge",
            format!(
                "the checkpoint in {} has {} damaged or foreign part(s): {}{}; finish the shard \
                    again with its command and --resume",
                self.dir.display(),
                bad.len(),
                shown.join("; "),
                if bad.len() > 5 { "; …" } else { "" }
            ),
        ))
    }

    /// Removes a damaged part's files (a resumed run then computes its instances again).
    pub fn drop_part(&self, bad: &Bad) -> Result<()> {
        if let Some(r) = &bad.range {
            for ext in ["mp", "samples"] {
                let p = self.dir.join(name(r, ext));
                if p.exists() {
                    std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
                }
            }
            self.done.lock().unwrap().retain(|d| d != r);
        }
        Ok(())
    }

    /// Reads part `r`'s samples, instance by instance.
    pub fn samples(&self, r: &Range<u64>) -> Result<SamplesReader> {
        let path = self.dir.join(name(r, "samples"));
        let f = crate::files::open_regular(&path, crate::files::Links::Refuse)
            .map_err(|e| Error::io(&path, e))?;
        Ok(SamplesReader {
            path,
            reader: BufReader::with_capacity(1 << 20, f),
        })
    }

    /// Bytes of every part file (what a merge or the final assembly reads).
    pub fn bytes(&self) -> u64 {
        std::fs::read_dir(&self.dir)
            .map(|d| {
                d.filter_map(|e| e.ok()?.metadata().ok())
                    .map(|m| m.len())
                    .sum()
            })
            .unwrap_or(0)
    }

    /// Deletes the checkpoint (after the final files are in place). The manifest keeps listing
    /// it: a name gpusweep wrote there, which --force finds gone. Rewriting the list was one
    /// more step after the last file, and a kill before it left a finished folder that differed
    /// from an uninterrupted run's.
    pub fn remove(self) -> Result<()> {
        let mut warnings = Vec::new();
        atomic::remove_checkpoint(&self.dir, &mut warnings)?;
        for w in warnings {
            crate::error::say!("gpusweep: warning: {w}");
        }
        Ok(())
    }
}

/// One instance's samples in a part: its speed (rad/s), IC, parameter cell and states (SI).
pub struct InstanceSamples {
    pub omega: f64,
    pub ic: u32,
    pub cell: u32,
    pub samples: Vec<State<f64>>,
}

/// Appends instances' samples to a part's samples file, hashing them as they go.
pub struct SamplesWriter {
    file: AtomicFile,
    pub bytes: u64,
    hash: blake3::Hasher,
}

impl SamplesWriter {
    pub fn write(&mut self, omega: f64, ic: u32, cell: u32, samples: &[State<f64>]) -> Result<()> {
        let mut buf = Vec::with_capacity(20 + samples.len() * DIM * 8);
        buf.extend(omega.to_le_bytes());
        buf.extend(ic.to_le_bytes());
        buf.extend(cell.to_le_bytes());
        buf.extend((samples.len() as u32).to_le_bytes());
        for s in samples {
            for v in s {
                buf.extend(v.to_le_bytes());
            }
        }
        self.bytes += buf.len() as u64;
        self.hash.update(&buf);
        self.file
            .writer()
            .write_all(&buf)
            .map_err(|e| self.file.error(e))
    }
}

/// Reads a part's samples file back, one instance at a time.
pub struct SamplesReader {
    path: PathBuf,
    reader: BufReader<std::fs::File>,
}

impl Iterator for SamplesReader {
    type Item = Result<InstanceSamples>;

    fn next(&mut self) -> Option<Result<InstanceSamples>> {
        let mut head = [0u8; 20];
        match self.reader.read_exact(&mut head[..1]) {
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return None,
            Err(e) => return Some(Err(Error::io(&self.path, e))),
            Ok(()) => {}
        }
        let mut read = || -> std::io::Result<InstanceSamples> {
            self.reader.read_exact(&mut head[1..])?;
            let omega = f64::from_le_bytes(head[0..8].try_into().unwrap());
            let ic = u32::from_le_bytes(head[8..12].try_into().unwrap());
            let cell = u32::from_le_bytes(head[12..16].try_into().unwrap());
            let n = u32::from_le_bytes(head[16..20].try_into().unwrap()) as usize;
            let mut body = vec![0u8; n * DIM * 8];
            self.reader.read_exact(&mut body)?;
            let samples = body
                .chunks_exact(DIM * 8)
                .map(|s| {
                    std::array::from_fn(|c| {
                        f64::from_le_bytes(s[c * 8..c * 8 + 8].try_into().unwrap())
                    })
                })
                .collect();
            Ok(InstanceSamples {
                omega,
                ic,
                cell,
                samples,
            })
        };
        Some(read().map_err(|e| Error::io(&self.path, e)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_cover_every_unit_once_and_balance() {
        for units in [1u64, 2, 7, 100, 1601] {
            for count in 1..=9u32 {
                let ranges: Vec<_> = (0..count)
                    .map(|index| Shard { index, count }.units(units))
                    .collect();
                assert_eq!(ranges[0].start, 0);
                assert_eq!(ranges.last().unwrap().end, units);
                for w in ranges.windows(2) {
                    assert_eq!(w[0].end, w[1].start);
                }
                let sizes: Vec<u64> = ranges.iter().map(|r| r.end - r.start).collect();
                assert!(
                    sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= 1,
                    "{units} units in {count}: {sizes:?}"
                );
            }
        }
    }

    #[test]
    fn key_differences_name_the_field() {
        let a = serde_json::json!({
            "schedule": {"record_revs": 200, "steps_per_rev": 256},
            "method": "rk4",
        });
        let b = serde_json::json!({
            "schedule": {"record_revs": 100, "steps_per_rev": 256},
            "method": "adaptive",
        });
        assert_eq!(
            differences(&a, &b),
            vec!["method".to_string(), "schedule.record_revs".to_string()]
        );
        assert!(differences(&a, &a).is_empty());
    }

    #[test]
    fn parts_round_trip_and_missing_ranges() {
        let out = tempfile::tempdir().unwrap();
        let header = Header {
            kind: "sweep".into(),
            key: serde_json::json!({"a": 1}),
            instances: 10,
            group: 1,
            shard: None,
            command: vec![],
        };
        let cp = Checkpoint::open(out.path(), header.clone(), false).unwrap();
        let mut w = cp.samples_writer(&(2..5)).unwrap();
        let s: State<f64> = std::array::from_fn(|c| c as f64 * 1e-7 - 3e-7);
        w.write(2000.5, 3, 1, &[s, s]).unwrap();
        w.write(2001.0, 4, 0, &[]).unwrap();
        cp.commit(2..5, "cpu", &vec![f64::NAN, 1.5e-300], w)
            .unwrap();
        assert_eq!(cp.missing(0..10), vec![0..2, 5..10]);
        assert_eq!(cp.done_in(&(0..4)), 2);
        // Reopened for resume: the same part, read back bit for bit.
        let again = Checkpoint::open(out.path(), header.clone(), true).unwrap();
        assert_eq!(again.done(), vec![2..5]);
        let p: Part<Vec<f64>> = again.part(&(2..5)).unwrap();
        assert!(p.data[0].is_nan() && p.data[1] == 1.5e-300 && p.backend == "cpu");
        let back: Vec<InstanceSamples> = again
            .samples(&(2..5))
            .unwrap()
            .collect::<Result<_>>()
            .unwrap();
        assert_eq!(
            (
                back[0].omega,
                back[0].ic,
                back[0].cell,
                back[0].samples.clone()
            ),
            (2000.5, 3, 1, vec![s, s])
        );
        assert!(back[1].samples.is_empty());
        // A different run is refused on resume, naming the field.
        let other = Header {
            key: serde_json::json!({"a": 2}),
            ..header
        };
        let e = Checkpoint::open(out.path(), other, true)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("a changed"), "{e}");
    }

    /// A checkpoint of 10 instances with parts 0..4 and 4..10, and its header.
    fn two_parts(out: &Path, key: i64) -> (Checkpoint, Header) {
        let header = Header {
            kind: "sweep".into(),
            key: serde_json::json!({ "a": key }),
            instances: 10,
            group: 2,
            shard: None,
            command: vec![],
        };
        let cp = Checkpoint::open(out, header.clone(), false).unwrap();
        for r in [0..4, 4..10] {
            let mut w = cp.samples_writer(&r).unwrap();
            for i in r.clone() {
                let s: State<f64> = std::array::from_fn(|c| (i * 12 + c as u64) as f64);
                w.write(2000.0 + i as f64, 0, 0, &[s, s]).unwrap();
            }
            cp.commit(r, "cpu", &vec![1.0, 2.0], w).unwrap();
        }
        (cp, header)
    }

    fn damage_of(cp: &Checkpoint) -> Vec<(String, bool)> {
        cp.verify()
            .unwrap()
            .into_iter()
            .map(|b| (b.file.clone(), matches!(b.damage, Damage::Foreign(_))))
            .collect()
    }

    fn flip(path: &Path, at: usize) {
        let mut b = std::fs::read(path).unwrap();
        b[at] ^= 0x10;
        std::fs::write(path, b).unwrap();
    }

    #[test]
    fn every_kind_of_damage_is_found_and_named() {
        let first = "part-000000000000-000000000004";
        let second = "part-000000000004-000000000010";
        let fresh = || {
            let out = tempfile::tempdir().unwrap();
            let (cp, h) = two_parts(out.path(), 1);
            assert!(damage_of(&cp).is_empty(), "a sound checkpoint");
            (out, cp, h)
        };
        let corrupt = |f: &str| vec![(format!("{f}.mp"), false)];
        // A flipped bit in the .mp, in the .samples; a .samples truncated at an instance
        // boundary; another part's .samples copied over this one's.
        let (_o, cp, _) = fresh();
        flip(&cp.dir.join(format!("{first}.mp")), 9);
        assert_eq!(damage_of(&cp), corrupt(first));
        let (_o, cp, _) = fresh();
        flip(&cp.dir.join(format!("{second}.samples")), 100);
        assert_eq!(damage_of(&cp), corrupt(second));
        let (_o, cp, _) = fresh();
        let p = cp.dir.join(format!("{second}.samples"));
        let b = std::fs::read(&p).unwrap();
        std::fs::write(&p, &b[..b.len() / 6 * 5]).unwrap();
        assert_eq!(damage_of(&cp), corrupt(second));
        let (_o, cp, _) = fresh();
        std::fs::copy(
            cp.dir.join(format!("{first}.samples")),
            cp.dir.join(format!("{second}.samples")),
        )
        .unwrap();
        assert_eq!(damage_of(&cp), corrupt(second));
        // An extra part overlapping another (a copy renamed), a part of another run copied in,
        // a part moved to another name: foreign.
        let (_o, cp, _) = fresh();
        for ext in ["mp", "samples"] {
            std::fs::copy(
                cp.dir.join(format!("{second}.{ext}")),
                cp.dir.join(format!("part-000000000002-000000000006.{ext}")),
            )
            .unwrap();
        }
        let d = damage_of(&cp);
        assert!(
            d.iter().all(|(_, foreign)| *foreign) && !d.is_empty(),
            "{d:?}"
        );
        let (_o, cp, _) = fresh();
        let other = tempfile::tempdir().unwrap();
        let (theirs, _) = two_parts(other.path(), 2);
        for ext in ["mp", "samples"] {
            std::fs::copy(
                theirs.dir.join(format!("{first}.{ext}")),
                cp.dir.join(format!("{first}.{ext}")),
            )
            .unwrap();
        }
        assert_eq!(damage_of(&cp), vec![(format!("{first}.mp"), true)]);
        // Resume: a corrupt part is removed and so recomputed; a foreign one refuses it.
        let (o, cp, h) = fresh();
        flip(&cp.dir.join(format!("{first}.samples")), 3);
        let again = Checkpoint::open(o.path(), h.clone(), true).unwrap();
        assert_eq!(again.done(), vec![4..10]);
        assert!(damage_of(&again).is_empty());
        let (o, cp, h) = fresh();
        for ext in ["mp", "samples"] {
            std::fs::copy(
                theirs.dir.join(format!("{second}.{ext}")),
                cp.dir.join(format!("{second}.{ext}")),
            )
            .unwrap();
        }
        let e = Checkpoint::open(o.path(), h, true)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains(second) && e.contains("another run"), "{e}");
        // An edited key.json (another run's key) makes every part foreign.
        let (o, cp, h) = fresh();
        let edited = Header {
            key: serde_json::json!({ "a": 3 }),
            ..h.clone()
        };
        std::fs::write(
            cp.dir.join("key.json"),
            serde_json::to_string(&edited).unwrap(),
        )
        .unwrap();
        assert!(Checkpoint::open(o.path(), edited, true).is_err());
    }
}
