//! Records the git commit the binary was built from, for run.json provenance.
use std::path::Path;
use std::process::Command;

/// What `git args` prints, trimmed; empty where git or the repository is missing.
fn git(args: &[&str]) -> String {
    Command::new("git")
        .args(args)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let commit = git(&["rev-parse", "--short=12", "HEAD"]);
    println!("cargo:rustc-env=GPUSWEEP_GIT_COMMIT={commit}");
    if commit.is_empty() {
        return;
    }
    // Rerun only when the commit can have changed: HEAD (a checkout, or a commit on a detached
    // HEAD) and the branch HEAD names (a commit), loose or packed. Watching all of .git/refs
    // reran this script, and so compiled the library again, on every fetch, tag or stash.
    let git_dir = git(&["rev-parse", "--git-dir"]);
    let common = git(&["rev-parse", "--git-common-dir"]);
    let (git_dir, common) = (Path::new(&git_dir), Path::new(&common));
    println!("cargo:rerun-if-changed={}", git_dir.join("HEAD").display());
    let packed = common.join("packed-refs");
    if packed.exists() {
        println!("cargo:rerun-if-changed={}", packed.display());
    }
    let branch = git(&["symbolic-ref", "-q", "HEAD"]);
    if !branch.is_empty() {
        let loose = common.join(&branch);
        // A packed branch gets its loose file back at its next commit: its folder changes then.
        let watched = if loose.exists() {
            loose
        } else {
            loose.parent().unwrap_or(common).to_path_buf()
        };
        println!("cargo:rerun-if-changed={}", watched.display());
    }
}
