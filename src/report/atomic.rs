//! Output files that appear only when complete (written under a temporary name in the output
//! folder, renamed into place on `commit`; dropped uncommitted, the temporary file is deleted),
//! and the output folder itself: claimed by one run at a time (an advisory lock), refused when
//! it holds another run's files, and cleared by `--force` of exactly those files, named by the
//! folder's manifest and by `report::names`, inside the folder, never through a link.

use super::names::{self, CHECKPOINT_DIR, MANIFEST};
use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use tempfile::NamedTempFile;

/// A file being written under a temporary name next to its final path.
pub struct AtomicFile {
    dest: PathBuf,
    writer: BufWriter<NamedTempFile>,
}

impl AtomicFile {
    /// Creates `dir/name` for writing (as a hidden `.name.…` file until committed).
    pub fn create(dir: &Path, name: &str) -> Result<AtomicFile> {
        let dest = dir.join(name);
        // 0666 less the umask, as any file the user's shell creates (tempfile's default is 0600,
        // which collaborators on a shared cluster cannot read).
        let tmp = tempfile::Builder::new()
            .prefix(&format!(".{name}."))
            .suffix(".partial")
            .permissions(std::fs::Permissions::from_mode(0o666))
            .tempfile_in(dir)
            .map_err(|e| Error::io(&dest, e))?;
        Ok(AtomicFile {
            dest,
            writer: BufWriter::with_capacity(1 << 20, tmp),
        })
    }

    pub fn writer(&mut self) -> &mut BufWriter<NamedTempFile> {
        &mut self.writer
    }

    pub fn path(&self) -> &Path {
        &self.dest
    }

    /// An I/O error on this file, named by its final path.
    pub fn error(&self, e: std::io::Error) -> Error {
        Error::io(&self.dest, e)
    }

    /// Writes `text` (buffered).
    pub fn write_str(&mut self, text: &str) -> Result<()> {
        self.writer
            .write_all(text.as_bytes())
            .map_err(|e| Error::io(&self.dest, e))
    }

    /// Flushes, syncs and renames into place, listing the file in its folder's manifest. Only
    /// the names in `report::names` are listed (so that `--force` may remove them later).
    pub fn commit(self) -> Result<PathBuf> {
        let name = self
            .dest
            .file_name()
            .map(|n| n.to_string_lossy().into_owned());
        if !name.as_deref().is_some_and(names::is_output_file) {
            return Err(Error::io(
                &self.dest,
                std::io::Error::other("not an output name of report::names (add it there)"),
            ));
        }
        let dest = self.commit_unlisted()?;
        record(&dest)?;
        Ok(dest)
    }

    /// Flushes, syncs and renames into place, unlisted: for files inside a folder that its
    /// parent's manifest lists as a whole (the checkpoint).
    pub fn commit_unlisted(self) -> Result<PathBuf> {
        let dest = self.dest;
        let tmp = self
            .writer
            .into_inner()
            .map_err(|e| Error::io(&dest, e.into_error()))?;
        tmp.as_file().sync_all().map_err(|e| Error::io(&dest, e))?;
        tmp.persist(&dest).map_err(|e| Error::io(&dest, e.error))?;
        Ok(dest)
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writer.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.writer.flush()
    }
}

thread_local! {
    /// Folders the run on this thread has claimed (canonical paths), each with the lock file it
    /// holds until the thread ends: the binary's main thread at exit; the Python module's run
    /// thread when its command returns, so that a later call in the same process claims the
    /// folder afresh (and is refused another run's files) and a concurrent call into the same
    /// folder meets the lock.
    static CLAIMED: std::cell::RefCell<Vec<(PathBuf, File)>> = const { std::cell::RefCell::new(Vec::new()) };
}

fn claimed(dir: &Path) -> bool {
    dir.canonicalize()
        .is_ok_and(|c| CLAIMED.with(|cl| cl.borrow().iter().any(|(d, _)| *d == c)))
}

/// Adds `name` (a file, or a folder with a trailing `/`) to `dir`'s manifest.
fn record_name(dir: &Path, name: &str) -> Result<()> {
    // A resumed run writes again what a killed one had listed: each name once.
    if manifest_entries(dir).iter().any(|n| n == name) {
        return Ok(());
    }
    let manifest = dir.join(MANIFEST);
    let mut f = crate::files::append_own(&manifest).map_err(|e| Error::io(&manifest, e))?;
    writeln!(f, "{name}").map_err(|e| Error::io(&manifest, e))
}

/// Lists the subfolder `dir/name` in `dir`'s manifest (so that --force clears it).
pub fn record_subdir(dir: &Path, name: &str) -> Result<()> {
    if manifest_entries(dir)
        .iter()
        .any(|n| n.trim_end_matches('/') == name)
    {
        return Ok(());
    }
    record_name(dir, &format!("{name}/"))
}

fn record(path: &Path) -> Result<()> {
    match (path.parent(), path.file_name()) {
        (Some(dir), Some(name)) => record_name(dir, &name.to_string_lossy()),
        _ => Ok(()),
    }
}

/// The manifest's lines, as written (a hand-edited manifest may hold anything).
fn manifest_entries(dir: &Path) -> Vec<String> {
    // A manifest is a few hundred bytes; past its first MiB a huge one is not read. A link, a
    // FIFO or a device in its place is no manifest (and is neither read nor waited on).
    let text = crate::files::read_head(&dir.join(MANIFEST), crate::files::Links::Refuse, 1 << 20)
        .map(|b| String::from_utf8_lossy(&b).into_owned())
        .unwrap_or_default();
    let mut names: Vec<String> = Vec::new();
    for n in text.lines().filter(|n| !n.is_empty()) {
        if !names.iter().any(|m| m == n) {
            names.push(n.to_string());
        }
    }
    names
}

/// An entry of an output folder that gpusweep may remove.
#[derive(Debug, PartialEq)]
enum Ours {
    /// An output file, or the temporary file of one that a kill left behind.
    File(String),
    /// An output subfolder (`up`, `down`, `basin-W`): cleared by its own manifest.
    Folder(String),
    /// The checkpoint folder, verified to be one.
    Checkpoint,
    /// A checkpoint folder that a kill left without its key: nothing in it but temporary files
    /// of checkpoint names, or nothing (killed before the key was renamed into place, or at the
    /// final rmdir of a completed run). It holds no result, so any run may remove it.
    Remnant,
}

/// Whether `name` is one plain file or folder name, and what it names inside `dir`: the entry
/// when it is one gpusweep writes, else why it is left alone. Links are never followed.
fn confine(dir: &Path, entry: &str) -> std::result::Result<Option<Ours>, String> {
    let (name, is_dir) = match entry.strip_suffix('/') {
        Some(n) => (n, true),
        None => (entry, false),
    };
    if name.is_empty() || name == "." || name == ".." || name.contains(['/', '\\', '\0']) {
        return Err("not a plain name inside the folder".into());
    }
    let meta = match std::fs::symlink_metadata(dir.join(name)) {
        Ok(m) => m,
        Err(_) => return Ok(None), // gone already: nothing to remove
    };
    if meta.file_type().is_symlink() {
        return Err("a symbolic link, which gpusweep never follows or removes".into());
    }
    let file = !is_dir && meta.is_file();
    if file && (names::is_output_file(name) || names::is_partial_of(name, names::is_output_file)) {
        return Ok(Some(Ours::File(name.to_string())));
    }
    if is_dir && meta.is_dir() && name == CHECKPOINT_DIR {
        let cp = dir.join(name);
        return if is_checkpoint(&cp) {
            Ok(Some(Ours::Checkpoint))
        } else if is_remnant(&cp) {
            Ok(Some(Ours::Remnant))
        } else {
            Err("not a gpusweep checkpoint (no key.json of one)".into())
        };
    }
    if is_dir && meta.is_dir() && names::is_output_dir(name) {
        return Ok(Some(Ours::Folder(name.to_string())));
    }
    Err(if is_dir != meta.is_dir() {
        "of another kind than the manifest says".to_string()
    } else {
        "not a name gpusweep writes".to_string()
    })
}

/// Whether `dir` is a checkpoint folder of this program: its key.json has the fields of one.
pub fn is_checkpoint(dir: &Path) -> bool {
    // A link in the checkpoint's place (to another folder) is not followed: its files would be
    // cleaned or removed as if they were the run's.
    if !std::fs::symlink_metadata(dir).is_ok_and(|m| m.is_dir()) {
        return false;
    }
    let Ok(text) = crate::files::read_own(&dir.join("key.json"), names::MAX_KEY_BYTES) else {
        return false;
    };
    let Ok(v) = serde_json::from_slice::<serde_json::Value>(&text) else {
        return false;
    };
    matches!(v["kind"].as_str(), Some("sweep" | "map" | "basin"))
        && v["instances"].is_u64()
        && v["group"].is_u64()
        && v["key"].is_object()
}

/// Whether the checkpoint folder `dir` is what a kill leaves around its key: no key.json, and
/// nothing but regular temporary files of checkpoint names (or nothing at all).
fn is_remnant(dir: &Path) -> bool {
    let Ok(listing) = std::fs::read_dir(dir) else {
        return false;
    };
    for e in listing {
        let Ok(e) = e else { return false };
        let name = e.file_name().to_string_lossy().into_owned();
        let plain = e.file_type().is_ok_and(|t| t.is_file());
        if !(plain && names::is_partial_of(&name, names::is_checkpoint_file)) {
            return false;
        }
    }
    true
}

/// The entries of `dir` a new run must replace: what its manifest lists (each confined to the
/// folder, the rest reported in `warnings`), and files and folders with output names that no
/// manifest lists (a folder written before manifests, or a user's own files with those names).
fn other_runs_entries(dir: &Path, warnings: &mut Vec<String>) -> Result<Vec<Ours>> {
    let mut ours = Vec::new();
    for entry in manifest_entries(dir) {
        match confine(dir, &entry) {
            Ok(Some(o)) if !ours.contains(&o) => ours.push(o),
            Ok(_) => {}
            Err(why) => warnings.push(format!(
                "{} lists `{}`: {why}; it is left alone",
                dir.join(MANIFEST).display(),
                entry.escape_debug()
            )),
        }
    }
    let listing = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    for e in listing {
        let e = e.map_err(|e| Error::io(dir, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        let output = names::is_output_file(&name)
            || names::is_output_dir(&name)
            || names::is_partial_of(&name, names::is_output_file);
        if !output {
            continue;
        }
        let is_dir = e.file_type().is_ok_and(|t| t.is_dir());
        let entry = if is_dir {
            format!("{name}/")
        } else {
            name.clone()
        };
        match confine(dir, &entry) {
            Ok(Some(o)) if !ours.contains(&o) => ours.push(o),
            Ok(_) => {}
            // An output name that is a link, or a checkpoint folder that is not one: the run
            // would write over it or into it, so it is refused outright.
            Err(why) => {
                return Err(Error::arg(
                    "--out",
                    format!(
                        "{} holds {name}, {why}: move it away or choose another folder",
                        dir.display()
                    ),
                ));
            }
        }
    }
    Ok(ours)
}

/// Removes the entries `ours` of `dir`: files, checkpoint files only (never a file gpusweep did
/// not write), and output subfolders by their own manifests; a folder is removed only once empty.
fn remove_entries(dir: &Path, ours: &[Ours], warnings: &mut Vec<String>) -> Result<()> {
    for o in ours {
        match o {
            Ours::File(n) => {
                let p = dir.join(n);
                std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
            }
            Ours::Checkpoint | Ours::Remnant => {
                remove_checkpoint(&dir.join(CHECKPOINT_DIR), warnings)?
            }
            Ours::Folder(n) => {
                let sub = dir.join(n);
                let inner = other_runs_entries(&sub, warnings)?;
                remove_entries(&sub, &inner, warnings)?;
                let _ = std::fs::remove_file(sub.join(MANIFEST));
                remove_if_empty(&sub, warnings);
            }
        }
    }
    Ok(())
}

fn remove_if_empty(dir: &Path, warnings: &mut Vec<String>) {
    if std::fs::remove_dir(dir).is_err() && dir.exists() {
        warnings.push(format!(
            "{} is left in place: it holds files gpusweep did not write",
            dir.display()
        ));
    }
}

/// Removes a checkpoint folder's own files, commit markers (`.mp`) first, so that a kill part
/// way leaves whole parts or none: then the samples, the records, and the folder once empty.
pub fn remove_checkpoint(dir: &Path, warnings: &mut Vec<String>) -> Result<()> {
    let Ok(listing) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    let mut files: Vec<String> = listing
        .filter_map(|e| e.ok())
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| {
            names::is_checkpoint_file(n) || names::is_partial_of(n, names::is_checkpoint_file)
        })
        .collect();
    // .mp first, then .samples and temporaries, key.json last: a resume after a kill here
    // still finds the run's key and only whole parts.
    let rank = |n: &str| match n {
        n if n.ends_with(".mp") => 0,
        "key.json" => 3,
        "shard.json" => 2,
        _ => 1,
    };
    files.sort_by_key(|n| (rank(n), n.clone()));
    for n in files {
        let p = dir.join(&n);
        std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
    }
    remove_if_empty(dir, warnings);
    Ok(())
}

/// Removes the temporary files a killed run left in `dir` (`.NAME.XXXXXX.partial` of output
/// names) and in its checkpoint: what `--resume` and `--force` clean up.
fn remove_stale_partials(dir: &Path) -> Result<()> {
    let checkpoint = dir.join(CHECKPOINT_DIR);
    for (d, is_final) in [
        (dir, names::is_output_file as fn(&str) -> bool),
        (&checkpoint, names::is_checkpoint_file),
    ] {
        let Ok(listing) = std::fs::read_dir(d) else {
            continue;
        };
        for e in listing.filter_map(|e| e.ok()) {
            let name = e.file_name().to_string_lossy().into_owned();
            if e.file_type().is_ok_and(|t| t.is_file()) && names::is_partial_of(&name, is_final) {
                let p = d.join(&name);
                std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
            }
        }
    }
    Ok(())
}

/// Takes the advisory lock of the output folder `dir` (flock on the folder itself, so that taking
/// it creates nothing) for the rest of the process: a second run on the same folder (a `--force`
/// or `--resume` beside a running job) is refused, naming who holds it.
fn lock(dir: &Path) -> Result<File> {
    let f = File::open(dir).map_err(|e| Error::io(dir, e))?;
    match f.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            return Err(Error::arg(
                "--out",
                format!(
                    "{} is in use by {}: wait for it to end, or choose another folder",
                    dir.display(),
                    lock_holder(dir).map_or_else(
                        || "another process (a gpusweep run, or any process that holds a flock \
                            on the folder)"
                            .to_string(),
                        |h| h.to_string()
                    )
                ),
            ));
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(Error::io(dir, e)),
    }
    Ok(f)
}

/// The process holding a folder's flock, as /proc tells it.
struct Holder {
    pid: u32,
    /// The holder's command name (`/proc/PID/comm`).
    comm: Option<String>,
    /// Whether the holder is gpusweep: the binary, or a process with the Python module's run
    /// thread (`gpusweep-run`).
    gpusweep: bool,
    /// The holder's real user id, and its name from /etc/passwd where it is there.
    user: Option<(u32, Option<String>)>,
}

impl std::fmt::Display for Holder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.gpusweep {
            write!(f, "another gpusweep run (pid {}", self.pid)?;
        } else {
            let comm = self.comm.as_deref().unwrap_or("?");
            write!(
                f,
                "pid {} (`{}`, not a gpusweep run, holds a lock on it",
                self.pid,
                comm.escape_debug()
            )?;
        }
        match &self.user {
            Some((_, Some(name))) => write!(f, ", user {name})"),
            Some((uid, None)) => write!(f, ", uid {uid})"),
            None => write!(f, ")"),
        }
    }
}

/// The process holding the flock on `dir`, from /proc/locks (Linux; None elsewhere or when the
/// holder runs on another host of a shared file system).
fn lock_holder(dir: &Path) -> Option<Holder> {
    use std::os::unix::fs::MetadataExt;
    let ino = std::fs::metadata(dir).ok()?.ino();
    let locks = read_bounded(Path::new("/proc/locks"), 1 << 22).ok()?;
    let pid: u32 = String::from_utf8_lossy(&locks).lines().find_map(|l| {
        let f: Vec<&str> = l.split_whitespace().collect();
        // "1: FLOCK  ADVISORY  WRITE 1234 fd:01:5678 0 EOF"
        let at = f.iter().position(|w| *w == "FLOCK")?;
        let (pid, dev) = (f.get(at + 3)?, f.get(at + 4)?);
        (dev.rsplit(':').next()? == ino.to_string()).then(|| pid.parse().ok())?
    })?;
    let proc = PathBuf::from(format!("/proc/{pid}"));
    let comm = std::fs::read_to_string(proc.join("comm"))
        .ok()
        .map(|c| c.trim_end().to_string());
    let threads = std::fs::read_dir(proc.join("task")).into_iter().flatten();
    let gpusweep = comm.as_deref() == Some("gpusweep")
        || threads.flatten().any(|t| {
            std::fs::read_to_string(t.path().join("comm"))
                .is_ok_and(|c| c.trim_end() == "gpusweep-run")
        });
    let uid = std::fs::read_to_string(proc.join("status"))
        .ok()
        .and_then(|st| {
            st.lines()
                .find_map(|l| l.strip_prefix("Uid:"))?
                .split_whitespace()
                .next()?
                .parse::<u32>()
                .ok()
        });
    let user = uid.map(|u| (u, user_name(u)));
    Some(Holder {
        pid,
        comm,
        gpusweep,
        user,
    })
}

/// The name /etc/passwd gives user id `uid`.
fn user_name(uid: u32) -> Option<String> {
    let passwd = read_bounded(Path::new("/etc/passwd"), 1 << 24).ok()?;
    String::from_utf8_lossy(&passwd).lines().find_map(|l| {
        let f: Vec<&str> = l.split(':').collect();
        (f.get(2)?.parse::<u32>().ok()? == uid).then(|| f[0].to_string())
    })
}

/// Reads at most `limit` bytes of `path`.
fn read_bounded(path: &Path, limit: u64) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let mut v = Vec::new();
    File::open(path)?.take(limit).read_to_end(&mut v)?;
    Ok(v)
}

/// Locks every output subfolder among `ours` (and theirs, down the tree) that `--force` would
/// clear: a run writing into one of them is met at its lock before anything is removed.
fn lock_subfolders(dir: &Path, ours: &[Ours], held: &mut Vec<File>) -> Result<()> {
    for o in ours {
        if let Ours::Folder(n) = o {
            let sub = dir.join(n);
            held.push(lock(&sub)?);
            let mut ignored = Vec::new();
            let inner = other_runs_entries(&sub, &mut ignored)?;
            lock_subfolders(&sub, &inner, held)?;
        }
    }
    Ok(())
}

/// `p` made absolute with every link resolved, also where its last components do not exist
/// yet (so that a folder to be created can be compared with existing ones).
pub fn resolved(p: &Path) -> PathBuf {
    let abs = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let mut rest = Vec::new();
    let mut base = abs.as_path();
    loop {
        if let Ok(c) = base.canonicalize() {
            return rest.iter().rev().fold(c, |acc: PathBuf, n| acc.join(n));
        }
        match (base.parent(), base.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                base = parent;
            }
            _ => return abs,
        }
    }
}

/// Refuses, force or not, a folder whose entries a new run would remove when one of them is or
/// holds a file or folder that this command reads (`reads`: a merge's shard folders, a --config,
/// an --ics file): a command never deletes its own input.
fn refuse_removing_reads(dir: &Path, ours: &[Ours], reads: &[PathBuf]) -> Result<()> {
    let reads: Vec<PathBuf> = reads.iter().map(|r| resolved(r)).collect();
    for o in ours {
        let name = match o {
            Ours::File(n) | Ours::Folder(n) => n.as_str(),
            Ours::Checkpoint | Ours::Remnant => CHECKPOINT_DIR,
        };
        let entry = resolved(&dir.join(name));
        if let Some(r) = reads.iter().find(|r| r.starts_with(&entry)) {
            return Err(Error::arg(
                "--out",
                format!(
                    "{} holds {name}, which this command reads ({}): a run in this folder would \
                        replace it; choose another folder",
                    dir.display(),
                    r.display()
                ),
            ));
        }
    }
    Ok(())
}

/// Claims `dir` (locked by `lock`) for this run.
fn claim(dir: &Path, lock: File) -> Result<()> {
    let canon = dir.canonicalize().map_err(|e| Error::io(dir, e))?;
    CLAIMED.with(|cl| cl.borrow_mut().push((canon, lock)));
    Ok(())
}

fn print_warnings(warnings: &[String]) {
    for w in warnings {
        crate::error::say!("gpusweep: warning: {w}");
    }
}

/// Writes `bytes` to `dir/name` atomically.
pub fn write_bytes(dir: &Path, name: &str, bytes: &[u8]) -> Result<PathBuf> {
    let mut f = AtomicFile::create(dir, name)?;
    f.writer().write_all(bytes).map_err(|e| f.error(e))?;
    f.commit()
}

/// Writes `value` as pretty JSON to `dir/name`, atomically.
pub fn write_json(dir: &Path, name: &str, value: &impl serde::Serialize) -> Result<PathBuf> {
    let mut text =
        serde_json::to_string_pretty(value).map_err(|e| Error::io(dir.join(name), e.into()))?;
    text.push('\n');
    write_bytes(dir, name, text.as_bytes())
}

/// Claims the output folder `dir` of a resumed run: it must hold a checkpoint of this program;
/// the temporary files a kill left are removed, nothing else (the final files are rewritten
/// when the run completes).
pub fn prepare_dir_resume(dir: &Path) -> Result<()> {
    let cp = dir.join(CHECKPOINT_DIR);
    if !is_checkpoint(&cp) {
        let remnant = std::fs::symlink_metadata(&cp).is_ok_and(|m| m.is_dir()) && is_remnant(&cp);
        return Err(Error::arg(
            "--resume",
            format!(
                "{} holds no checkpoint to resume (it is made as a run goes and removed when it \
                    completes){}",
                dir.display(),
                if remnant {
                    format!(
                        ": its {CHECKPOINT_DIR} is empty, left by a run killed before it computed \
                            anything or after it completed; run the command without --resume"
                    )
                } else {
                    String::new()
                }
            ),
        ));
    }
    writable(dir)?;
    if claimed(dir) {
        return Ok(());
    }
    let held = lock(dir)?;
    remove_stale_partials(dir)?;
    claim(dir, held)
}

/// Whether a file can be made in `dir`. The probe is a file without a name where the system
/// offers one (Linux's O_TMPFILE, through tempfile), else one unlinked as soon as it is made:
/// a named probe, created and then removed, stayed in the folder when a kill fell between the
/// two (tests/safety.rs item6 found one).
fn writable(dir: &Path) -> Result<()> {
    if let Some(uid) = crate::files::foreign_link(dir) {
        return Err(Error::arg(
            "--out",
            format!(
                "{} is a symbolic link owned by another user (uid {uid}): gpusweep writes only \
                    through links of your own; name the folder it points to, if you trust it",
                dir.display()
            ),
        ));
    }
    tempfile::tempfile_in(dir).map(drop).map_err(|e| {
        Error::arg(
            "--out",
            format!("output folder {} is not writable: {e}", dir.display()),
        )
    })
}

/// Creates the output folder `dir` if needed, checks that it is writable, locks it and claims
/// it for this run. A folder that holds another run's files (what its manifest lists, or files
/// with gpusweep's output names and no manifest) is refused, naming them, unless `force`: then
/// exactly those are removed first, inside the folder and never through a link; the user's own
/// files stay, and a manifest entry that names anything else is left alone with a warning. A
/// subfolder of a folder this run claimed is listed in the parent's manifest. Nothing that
/// `reads` (the command's inputs) lies in is removed, force or not; a subfolder that another run
/// holds is not cleared; a checkpoint remnant a kill left is cleared without asking.
pub fn prepare_dir(dir: &Path, force: bool, reads: &[PathBuf]) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| {
        Error::arg(
            "--out",
            format!("cannot create output folder {}: {e}", dir.display()),
        )
    })?;
    writable(dir)?;
    if claimed(dir) {
        return Ok(());
    }
    let held = lock(dir)?;
    let mut warnings = Vec::new();
    let old = other_runs_entries(dir, &mut warnings)?;
    refuse_removing_reads(dir, &old, reads)?;
    // A remnant holds no result: it is cleared without asking.
    let results: Vec<&Ours> = old.iter().filter(|o| **o != Ours::Remnant).collect();
    if !results.is_empty() && !force {
        print_warnings(&warnings);
        let shown: Vec<String> = results
            .iter()
            .take(4)
            .map(|o| match o {
                Ours::File(n) => n.clone(),
                Ours::Folder(n) => format!("{n}/"),
                Ours::Checkpoint | Ours::Remnant => format!("{CHECKPOINT_DIR}/"),
            })
            .collect();
        let more = if results.len() > 4 {
            format!(" and {} more", results.len() - 4)
        } else {
            String::new()
        };
        let resume = if old.contains(&Ours::Checkpoint) {
            ", or add --resume to continue the run whose checkpoint it holds"
        } else {
            ""
        };
        return Err(Error::arg(
            "--out",
            format!(
                "{} holds another run's files ({}{more}); choose another folder, or add --force to \
                    replace them{resume}",
                dir.display(),
                shown.join(", ")
            ),
        ));
    }
    let mut sub_locks = Vec::new();
    lock_subfolders(dir, &old, &mut sub_locks)?;
    remove_entries(dir, &old, &mut warnings)?;
    drop(sub_locks);
    print_warnings(&warnings);
    let manifest = dir.join(MANIFEST);
    if manifest.exists() {
        std::fs::remove_file(&manifest).map_err(|e| Error::io(&manifest, e))?;
    }
    if let (Some(parent), Some(name)) = (dir.parent(), dir.file_name())
        && claimed(parent)
    {
        record_name(parent, &format!("{}/", name.to_string_lossy()))?;
    }
    claim(dir, held)
}

/// Removes `dir`, which this process created, when it holds nothing but its manifest and
/// temporary files (a failed command leaves no empty folder behind); otherwise leaves it.
pub fn discard_new_dir(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let n = e.file_name().to_string_lossy().into_owned();
        if n == MANIFEST || names::is_partial_of(&n, names::is_output_file) {
            let _ = std::fs::remove_file(e.path());
        }
    }
    let _ = std::fs::remove_dir(dir);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_file_takes_its_name_only_when_committed() {
        let dir = tempfile::tempdir().unwrap();
        let mut f = AtomicFile::create(dir.path(), "summary.csv").unwrap();
        f.write_str("x,y\n").unwrap();
        let listed = names(dir.path());
        assert_eq!(listed.len(), 1);
        assert!(
            listed[0].starts_with(".summary.csv.") && listed[0].ends_with(".partial"),
            "{listed:?}"
        );
        assert_eq!(f.commit().unwrap(), dir.path().join("summary.csv"));
        assert_eq!(names(dir.path()), [MANIFEST, "summary.csv"]);
        assert_eq!(
            std::fs::read_to_string(dir.path().join("summary.csv")).unwrap(),
            "x,y\n"
        );
        // Abandoned: nothing is left behind, and the manifest lists only what was committed.
        let mut g = AtomicFile::create(dir.path(), "regimes.csv").unwrap();
        g.write_str("half").unwrap();
        drop(g);
        assert_eq!(names(dir.path()), [MANIFEST, "summary.csv"]);
        assert_eq!(
            std::fs::read_to_string(dir.path().join(MANIFEST)).unwrap(),
            "summary.csv\n"
        );
        // A name that is not an output name is never committed (nor listed for --force).
        let h = AtomicFile::create(dir.path(), "thesis.tex").unwrap();
        assert!(h.commit().is_err());
        assert_eq!(names(dir.path()), [MANIFEST, "summary.csv"]);
    }

    #[test]
    fn a_folder_with_another_runs_files_is_refused_unless_forced() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("out");
        // An earlier run (here: files written before this process claimed the folder), and a
        // file of the user's own.
        std::fs::create_dir_all(dir.join("basin-2400")).unwrap();
        for name in ["summary.csv", "index.html"] {
            write_bytes(&dir, name, b"old").unwrap();
        }
        record_name(&dir, "basin-2400/").unwrap();
        std::fs::write(dir.join("notes.txt"), "mine").unwrap();
        let e = prepare_dir(&dir, false, &[]).unwrap_err().to_string();
        assert!(
            e.contains("--out")
                && e.contains(&dir.display().to_string())
                && e.contains("summary.csv")
                && e.contains("--force"),
            "{e}"
        );
        assert_eq!(
            names(&dir),
            [
                MANIFEST,
                "basin-2400",
                "index.html",
                "notes.txt",
                "summary.csv"
            ],
            "a refusal touches nothing"
        );
        prepare_dir(&dir, true, &[]).unwrap();
        assert_eq!(
            names(&dir),
            ["notes.txt"],
            "--force removes the other run's files only"
        );
        // The folder is this run's now: preparing it again, or a subfolder, is no refusal, and
        // the subfolder is listed for the next run.
        write_bytes(&dir, "run.json", b"{}").unwrap();
        prepare_dir(&dir, false, &[]).unwrap();
        prepare_dir(&dir.join("up"), false, &[]).unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.join(MANIFEST)).unwrap(),
            "run.json\nup/\n"
        );
    }
}
