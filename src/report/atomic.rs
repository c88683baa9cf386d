//! Output files that appear only when complete: written under a temporary name in the output
//! folder and renamed into place (tempfile's `persist`) on `commit`; dropped uncommitted, the
//! temporary file is deleted.

use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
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
        let tmp = tempfile::Builder::new()
            .prefix(&format!(".{name}."))
            .suffix(".partial")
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

    /// Flushes, syncs and renames into place, listing the file in its folder's manifest.
    pub fn commit(self) -> Result<PathBuf> {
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

/// The checkpoint folder inside a run's output folder (report::parts writes it).
pub const CHECKPOINT_DIR: &str = ".gpusweep-parts";

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writer.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.writer.flush()
    }
}

/// The hidden list of what gpusweep has written into a folder, one name a line (a subfolder's
/// name ends in `/`): how a later run tells another run's files from the user's own.
pub const MANIFEST: &str = ".gpusweep-files";

/// Folders this process has claimed for its run (prepare_dir), canonical paths.
static CLAIMED: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

fn claimed(dir: &Path) -> bool {
    dir.canonicalize()
        .is_ok_and(|c| CLAIMED.lock().unwrap().contains(&c))
}

/// Adds `path` (a file, or a folder with a trailing `/`) to its folder's manifest.
fn record_name(dir: &Path, name: &str) -> Result<()> {
    let manifest = dir.join(MANIFEST);
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&manifest)
        .map_err(|e| Error::io(&manifest, e))?;
    writeln!(f, "{name}").map_err(|e| Error::io(&manifest, e))
}

/// Lists the subfolder `dir/name` in `dir`'s manifest (so that --force clears it).
pub fn record_subdir(dir: &Path, name: &str) -> Result<()> {
    if listed(dir).iter().any(|n| n.trim_end_matches('/') == name) {
        return Ok(());
    }
    record_name(dir, &format!("{name}/"))
}

/// Drops the subfolder `dir/name` from `dir`'s manifest (it has been removed).
pub fn unrecord_subdir(dir: &Path, name: &str) -> Result<()> {
    let manifest = dir.join(MANIFEST);
    let Ok(text) = std::fs::read_to_string(&manifest) else {
        return Ok(());
    };
    let kept: String = text
        .lines()
        .filter(|n| n.trim_end_matches('/') != name)
        .map(|n| format!("{n}\n"))
        .collect();
    std::fs::write(&manifest, kept).map_err(|e| Error::io(&manifest, e))
}

fn record(path: &Path) -> Result<()> {
    match (path.parent(), path.file_name()) {
        (Some(dir), Some(name)) => record_name(dir, &name.to_string_lossy()),
        _ => Ok(()),
    }
}

/// The manifest's entries of `dir` that still exist.
fn listed(dir: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(dir.join(MANIFEST)) else {
        return Vec::new();
    };
    let mut names: Vec<String> = Vec::new();
    for n in text.lines().filter(|n| !n.is_empty()) {
        if dir.join(n.trim_end_matches('/')).exists() && !names.iter().any(|m| m == n) {
            names.push(n.to_string());
        }
    }
    names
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

/// Claims the output folder `dir` of a resumed run: it must hold a checkpoint; nothing is
/// removed (the final files are rewritten when the run completes).
pub fn prepare_dir_resume(dir: &Path) -> Result<()> {
    if !dir.join(CHECKPOINT_DIR).join("key.json").exists() {
        return Err(Error::arg(
            "--resume",
            format!(
                "{} holds no checkpoint to resume (it is made as a run goes and removed when it \
                    completes)",
                dir.display()
            ),
        ));
    }
    writable(dir)?;
    if !claimed(dir) {
        CLAIMED
            .lock()
            .unwrap()
            .push(dir.canonicalize().map_err(|e| Error::io(dir, e))?);
    }
    Ok(())
}

fn writable(dir: &Path) -> Result<()> {
    let probe = dir.join(format!(".gpusweep-write-test-{}", std::process::id()));
    if let Err(e) = File::create(&probe) {
        return Err(Error::arg(
            "--out",
            format!("output folder {} is not writable: {e}", dir.display()),
        ));
    }
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Creates the output folder `dir` if needed, checks that it is writable, and claims it for
/// this run. A folder that holds another run's files (its manifest lists files that are still
/// there) is refused, naming it, unless `force`: then those files (and subfolders) are removed
/// first, and the user's own files are left alone. A subfolder of a folder this run claimed is
/// listed in the parent's manifest.
pub fn prepare_dir(dir: &Path, force: bool) -> Result<()> {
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
    let old = listed(dir);
    if !old.is_empty() && !force {
        let shown: Vec<&str> = old.iter().take(4).map(|s| s.as_str()).collect();
        let more = if old.len() > 4 {
            format!(" and {} more", old.len() - 4)
        } else {
            String::new()
        };
        let resume = if dir.join(CHECKPOINT_DIR).is_dir() {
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
    for name in &old {
        let path = dir.join(name.trim_end_matches('/'));
        let removed = if name.ends_with('/') {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        removed.map_err(|e| Error::io(&path, e))?;
    }
    let manifest = dir.join(MANIFEST);
    if manifest.exists() {
        std::fs::remove_file(&manifest).map_err(|e| Error::io(&manifest, e))?;
    }
    let canon = dir.canonicalize().map_err(|e| Error::io(dir, e))?;
    if let (Some(parent), Some(name)) = (dir.parent(), dir.file_name()) {
        if claimed(parent) {
            record_name(parent, &format!("{}/", name.to_string_lossy()))?;
        }
    }
    CLAIMED.lock().unwrap().push(canon);
    Ok(())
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
        let mut f = AtomicFile::create(dir.path(), "a.csv").unwrap();
        f.write_str("x,y\n").unwrap();
        let listed = names(dir.path());
        assert_eq!(listed.len(), 1);
        assert!(
            listed[0].starts_with(".a.csv.") && listed[0].ends_with(".partial"),
            "{listed:?}"
        );
        assert_eq!(f.commit().unwrap(), dir.path().join("a.csv"));
        assert_eq!(names(dir.path()), [MANIFEST, "a.csv"]);
        assert_eq!(
            std::fs::read_to_string(dir.path().join("a.csv")).unwrap(),
            "x,y\n"
        );
        // Abandoned: nothing is left behind, and the manifest lists only what was committed.
        let mut g = AtomicFile::create(dir.path(), "b.csv").unwrap();
        g.write_str("half").unwrap();
        drop(g);
        assert_eq!(names(dir.path()), [MANIFEST, "a.csv"]);
        assert_eq!(
            std::fs::read_to_string(dir.path().join(MANIFEST)).unwrap(),
            "a.csv\n"
        );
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
        let e = prepare_dir(&dir, false).unwrap_err().to_string();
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
        prepare_dir(&dir, true).unwrap();
        assert_eq!(
            names(&dir),
            ["notes.txt"],
            "--force removes the other run's files only"
        );
        // The folder is this run's now: preparing it again, or a subfolder, is no refusal, and
        // the subfolder is listed for the next run.
        write_bytes(&dir, "run.json", b"{}").unwrap();
        prepare_dir(&dir, false).unwrap();
        prepare_dir(&dir.join("up"), false).unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.join(MANIFEST)).unwrap(),
            "run.json\nup/\n"
        );
    }
}
