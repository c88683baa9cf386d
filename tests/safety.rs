//! Safety with the user's files and honesty with damaged data, through the binary: one test per
//! finding of the hostile review, named after its item (`--force` confined to gpusweep's own
//! files, a user's folder refused, verified parts, checked sizes and a measured estimate, a
//! signal inside a chunk, crash-consistent removal, a full disk, modes from the umask, one run
//! per folder, messages, the validity flag), and the two campaigns: SIGKILLs at random moments
//! with resume, and random damage to checkpoint parts.
//!
//! `GPUSWEEP_BIN=path/to/gpusweep` runs them against another build (an older release: each test
//! fails there on the finding it is named after).

use crate::common;

use std::fs;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A tiny sweep: one speed, a few revolutions, no analysis.
const TINY: &[&str] = &[
    "--speeds",
    "2000:2000:1",
    "--transient-revs",
    "4",
    "--record-revs",
    "3",
    "--no-analysis",
    "--backend",
    "cpu",
    "--quiet",
];

fn exe() -> String {
    std::env::var("GPUSWEEP_BIN").unwrap_or_else(|_| env!("CARGO_BIN_EXE_gpusweep").to_string())
}

fn bin() -> Command {
    let mut c = Command::new(exe());
    c.env_remove("SLURM_ARRAY_TASK_ID");
    c
}

fn tiny(out: &Path, extra: &[&str]) -> Output {
    bin()
        .args(TINY)
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Every path under `dir` (relative, sorted), with each file's bytes: what must not change.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Option<Vec<u8>>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let rel = p.strip_prefix(dir).unwrap().to_path_buf();
            let meta = fs::symlink_metadata(&p).unwrap();
            if meta.is_dir() {
                stack.push(p);
                out.push((rel, None));
            } else {
                out.push((rel, Some(fs::read(&p).unwrap_or_default())));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn item1_force_never_removes_anything_outside_out_or_of_the_users() {
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    // Beside --out: a file, a folder with a results file and a thesis, a sibling results folder.
    fs::write(r.join("victim.txt"), "keep me").unwrap();
    fs::create_dir_all(r.join("victimdir/sub")).unwrap();
    fs::write(r.join("victimdir/sub/thesis.tex"), "years of work").unwrap();
    fs::create_dir_all(r.join("results-2025")).unwrap();
    fs::write(r.join("results-2025/summary.csv"), "old results").unwrap();
    fs::write(r.join("absolute.txt"), "keep me too").unwrap();
    let out = r.join("out");
    assert!(tiny(&out, &[]).status.success());
    // The user's own notes in --out, and a link named like an output to a file outside.
    fs::write(out.join("notes.txt"), "mine").unwrap();
    std::os::unix::fs::symlink(r.join("victim.txt"), out.join("summary.csv")).unwrap();
    let abs = r.join("absolute.txt");
    let hostile = format!(
        "poincare.csv\n../victim.txt\n../victimdir/\n{}\n../\n./\n.\n..\nnotes.txt\n\
         summary.csv\n../results-2025/summary.csv\nvictimdir/sub/\n\n",
        abs.display()
    );
    fs::write(out.join(".gpusweep-files"), hostile).unwrap();
    let before = snapshot(r);
    let o = tiny(&out, &["--force"]);
    let err = stderr(&o);
    // The link named summary.csv is refused outright: the run would write over it.
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("summary.csv") && err.contains("link"), "{err}");
    assert_eq!(snapshot(r), before, "a refused --force touched something");
    fs::remove_file(out.join("summary.csv")).unwrap();
    let o = tiny(&out, &["--force"]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    for entry in ["../victim.txt", "../victimdir/", "../", "./", "notes.txt"] {
        assert!(
            err.contains(&format!("lists `{entry}`")) && err.contains("left alone"),
            "no warning for {entry}: {err}"
        );
    }
    assert_eq!(fs::read_to_string(r.join("victim.txt")).unwrap(), "keep me");
    assert_eq!(fs::read_to_string(&abs).unwrap(), "keep me too");
    assert_eq!(
        fs::read_to_string(r.join("victimdir/sub/thesis.tex")).unwrap(),
        "years of work"
    );
    assert_eq!(
        fs::read_to_string(r.join("results-2025/summary.csv")).unwrap(),
        "old results"
    );
    assert_eq!(fs::read_to_string(out.join("notes.txt")).unwrap(), "mine");
    assert!(out.join("poincare.csv").is_file() && out.join("run.json").is_file());
}

#[test]
fn item2_a_folder_of_the_users_own_with_output_names_is_refused() {
    let root = tempfile::tempdir().unwrap();
    let mine = root.path().join("mine");
    fs::create_dir_all(&mine).unwrap();
    for n in ["poincare.csv", "summary.csv", "index.html"] {
        fs::write(mine.join(n), format!("my own {n}")).unwrap();
    }
    let before = snapshot(&mine);
    let o = tiny(&mine, &[]);
    let err = stderr(&o);
    assert!(!o.status.success());
    for n in ["poincare.csv", "summary.csv", "index.html", "--force"] {
        assert!(err.contains(n), "{n}: {err}");
    }
    assert_eq!(
        snapshot(&mine),
        before,
        "a refusal touched the user's files"
    );
    // --force replaces them: that is what it says.
    assert!(tiny(&mine, &["--force"]).status.success());
    assert_ne!(
        fs::read_to_string(mine.join("poincare.csv")).unwrap(),
        "my own poincare.csv"
    );
    // A folder of the user's own named like the checkpoint is never removed, even with --force.
    let other = root.path().join("other");
    fs::create_dir_all(other.join(".gpusweep-parts")).unwrap();
    fs::write(other.join(".gpusweep-parts/data.bin"), "user data").unwrap();
    let before = snapshot(&other);
    for force in [&[][..], &["--force"][..]] {
        let o = tiny(&other, force);
        let err = stderr(&o);
        assert!(!o.status.success(), "{force:?}");
        assert!(
            err.contains(".gpusweep-parts") && err.contains("not a gpusweep checkpoint"),
            "{err}"
        );
        assert_eq!(snapshot(&other), before);
    }
}

#[test]
fn item8_files_take_the_umasks_mode() {
    let root = tempfile::tempdir().unwrap();
    for (umask, want) in [("022", 0o644), ("027", 0o640), ("002", 0o664)] {
        let out = root.path().join(format!("u{umask}"));
        let o = Command::new("sh")
            .arg("-c")
            .arg(format!(
                "umask {umask}; exec \"$0\" \"$@\" --out '{}'",
                out.display()
            ))
            .arg(exe())
            .args(TINY)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        for f in ["poincare.csv", "run.json"] {
            let mode = fs::metadata(out.join(f)).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, want, "umask {umask}: {f} is {mode:o}");
        }
    }
}

#[test]
fn item9_a_second_run_on_a_folder_in_use_is_refused_and_deletes_nothing() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("busy");
    // A run long enough to be caught in the middle: many speeds, one chunk at a time.
    let mut first = bin()
        .args([
            "--speeds",
            "1700:2500:2",
            "--transient-revs",
            "200",
            "--record-revs",
            "20",
        ])
        .args([
            "--no-analysis",
            "--backend",
            "cpu",
            "--chunk",
            "10",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .spawn()
        .unwrap();
    let parts = out.join(".gpusweep-parts");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while !fs::read_dir(&parts).is_ok_and(|d| {
        d.filter_map(|e| e.ok())
            .any(|e| e.file_name().to_string_lossy().ends_with(".mp"))
    }) {
        assert!(std::time::Instant::now() < deadline, "no part after 120 s");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    for extra in [&["--force"][..], &["--resume"][..]] {
        let o = bin()
            .args([
                "--speeds",
                "1700:2500:2",
                "--transient-revs",
                "200",
                "--record-revs",
                "20",
            ])
            .args([
                "--no-analysis",
                "--backend",
                "cpu",
                "--chunk",
                "10",
                "--quiet",
                "--out",
            ])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        let err = stderr(&o);
        assert!(!o.status.success(), "{extra:?} ran beside the first run");
        assert!(
            err.contains("in use by another gpusweep run") && err.contains("pid"),
            "{err}"
        );
    }
    let status = first.wait().unwrap();
    assert!(
        status.success(),
        "the first run died: its parts were deleted under it?"
    );
    assert!(out.join("poincare.csv").is_file());
}

/// Ten speeds (in chunks of two unless told: each shard of two leaves three parts).
const PARTS: &[&str] = &[
    "--speeds",
    "2000:2009:1",
    "--transient-revs",
    "4",
    "--record-revs",
    "3",
    "--no-analysis",
    "--backend",
    "cpu",
    "--quiet",
];

fn shard(out: &Path, i: u32, extra: &[&str]) -> Output {
    let chunk = if extra.contains(&"--chunk") {
        &[][..]
    } else {
        &["--chunk", "2"][..]
    };
    bin()
        .args(PARTS)
        .args(chunk)
        .args(["--shard", &format!("{i}/2")])
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn merge(shards: &[PathBuf], out: &Path) -> Output {
    bin()
        .arg("merge")
        .args(shards)
        .args(["--quiet", "--out"])
        .arg(out)
        .output()
        .unwrap()
}

fn copy_tree(from: &Path, to: &Path) {
    fs::create_dir_all(to).unwrap();
    for e in fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let q = to.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_tree(&p, &q);
        } else {
            fs::copy(&p, &q).unwrap();
        }
    }
}

/// A folder's files but run.json (which carries timings), by name, with a digest and the
/// length of each (what the runs compared must agree on, byte for byte).
fn results(dir: &Path) -> Vec<(PathBuf, Option<(u64, usize)>)> {
    use std::hash::{Hash, Hasher};
    snapshot(dir)
        .into_iter()
        .filter(|(p, _)| p != Path::new("run.json"))
        .map(|(p, b)| {
            let digest = b.map(|b| {
                let mut h = std::collections::hash_map::DefaultHasher::new();
                b.hash(&mut h);
                (h.finish(), b.len())
            });
            (p, digest)
        })
        .collect()
}

fn flip_bit(path: &Path, at: usize) {
    let mut b = fs::read(path).unwrap();
    let i = at.min(b.len() - 1);
    b[i] ^= 0x10;
    fs::write(path, b).unwrap();
}

const P0: &str = "part-000000000000-000000000002";
const P1: &str = "part-000000000002-000000000004";

/// Item 3: every kind of damage the review made is found before anything is computed; merge
/// refuses it naming the part, resume recomputes a damaged part (saying so) and refuses a
/// foreign one, and what a resume then merges is the undamaged run's files.
#[test]
fn item3_damaged_parts_are_refused_by_merge_and_recomputed_on_resume() {
    let root = tempfile::tempdir().unwrap();
    let base: Vec<PathBuf> = (0..2)
        .map(|i| root.path().join(format!("base{i}")))
        .collect();
    for (i, d) in base.iter().enumerate() {
        let o = shard(d, i as u32, &[]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let want_dir = root.path().join("want");
    let o = merge(&base, &want_dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let want = results(&want_dir);
    // An overlapping part: instances 0..3 from the same run chunked by three.
    let by3 = root.path().join("by3");
    let o = shard(&by3, 0, &["--chunk", "3"]);
    assert!(o.status.success(), "{}", stderr(&o));

    type Damage = fn(&Path, &Path);
    let cases: &[(&str, Damage, &str, bool)] = &[
        (
            "a .samples truncated at an instance boundary",
            |p, _| {
                let f = p.join(format!("{P0}.samples"));
                let n = fs::metadata(&f).unwrap().len();
                fs::OpenOptions::new()
                    .write(true)
                    .open(&f)
                    .unwrap()
                    .set_len(n / 2)
                    .unwrap();
            },
            P0,
            false,
        ),
        (
            "another part's .samples copied in",
            |p, _| {
                fs::copy(
                    p.join(format!("{P1}.samples")),
                    p.join(format!("{P0}.samples")),
                )
                .unwrap();
            },
            P0,
            false,
        ),
        (
            "a flipped bit in a .mp",
            |p, _| flip_bit(&p.join(format!("{P1}.mp")), 40),
            P1,
            false,
        ),
        (
            "a flipped bit in a .samples",
            |p, _| flip_bit(&p.join(format!("{P1}.samples")), 100),
            P1,
            false,
        ),
        (
            "an extra overlapping part",
            |p, by3| {
                for ext in ["mp", "samples"] {
                    let n = format!("part-000000000000-000000000003.{ext}");
                    fs::copy(by3.join(".gpusweep-parts").join(&n), p.join(&n)).unwrap();
                }
            },
            "overlaps",
            true,
        ),
        (
            "a key.json edited to another run",
            |p, _| {
                let k = p.join("key.json");
                let text = fs::read_to_string(&k).unwrap();
                assert!(text.contains("\"steps_per_rev\": 256"));
                fs::write(
                    &k,
                    text.replace("\"steps_per_rev\": 256", "\"steps_per_rev\": 512"),
                )
                .unwrap();
            },
            "another run",
            true,
        ),
    ];
    for (k, (what, damage, named, foreign)) in cases.iter().enumerate() {
        let case: Vec<PathBuf> = (0..2)
            .map(|i| root.path().join(format!("case{k}-{i}")))
            .collect();
        for (b, c) in base.iter().zip(&case) {
            copy_tree(b, c);
        }
        damage(&case[0].join(".gpusweep-parts"), &by3);
        let out = root.path().join(format!("merged{k}"));
        let o = merge(&case, &out);
        let e = stderr(&o);
        assert!(!o.status.success(), "{what}: merge accepted it");
        assert!(
            e.contains(named),
            "{what}: merge does not name {named}: {e}"
        );
        assert!(
            !out.join("poincare.csv").exists(),
            "{what}: a refused merge wrote output"
        );
        // The same command with --resume; the edited key.json is resumed with the option that
        // matches it (what mixed two runs' parts).
        let extra: &[&str] = if what.contains("key.json") {
            &["--resume", "--steps-per-rev", "512"]
        } else {
            &["--resume"]
        };
        let o = shard(&case[0], 0, extra);
        let e = stderr(&o);
        if *foreign {
            assert!(!o.status.success(), "{what}: resume accepted it");
            assert!(
                e.contains(named),
                "{what}: resume does not name {named}: {e}"
            );
            continue;
        }
        assert!(o.status.success(), "{what}: {e}");
        assert!(
            e.contains(named) && e.contains("computing its instances again"),
            "{what}: resume did not say it recomputes {named}: {e}"
        );
        let out = root.path().join(format!("resumed{k}"));
        let o = merge(&case, &out);
        assert!(o.status.success(), "{what}: {}", stderr(&o));
        assert_eq!(
            results(&out),
            want,
            "{what}: the resumed run's files differ"
        );
    }
}

/// Runs `args` under `/usr/bin/time -f %M` (GNU time, which tests/run.sh installs): returns
/// (success, stderr, peak resident bytes of the gpusweep process). Measured by a process of its
/// own, since a child's rusage also counts the test process it was forked from.
fn run_measured(args: &[&str], out: &Path) -> (bool, String, u64) {
    let o = Command::new("/usr/bin/time")
        .args(["-f", "peak-rss-kib %M", "--"])
        .arg(exe())
        .args(args)
        .arg("--out")
        .arg(out)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .unwrap();
    let e = stderr(&o);
    let kib: u64 = e
        .lines()
        .find_map(|l| l.strip_prefix("peak-rss-kib "))
        .expect(&e)
        .trim()
        .parse()
        .unwrap();
    (o.status.success(), e, kib * 1024)
}

/// Whether GNU time is there to measure a peak (CI installs it: there its absence fails).
fn have_time() -> bool {
    if Path::new("/usr/bin/time").exists() {
        return true;
    }
    assert!(
        std::env::var_os("CI").is_none_or(|v| v.is_empty()),
        "CI is set but /usr/bin/time is missing (tests/run.sh installs it)"
    );
    eprintln!("NOTICE: peak memory not measured: no /usr/bin/time");
    false
}

/// The figure after `what` in the estimate line ("… about 9.02 MB of memory and 0.90 kB of
/// output …"), in bytes.
fn estimated(stderr: &str, what: &str) -> u64 {
    let line = stderr
        .lines()
        .find(|l| l.contains("estimate:"))
        .expect(stderr);
    let words: Vec<&str> = line.split_whitespace().collect();
    let at = (3..words.len())
        .find(|&i| words[i].trim_end_matches(',') == what && words[i - 1] == "of")
        .expect(line)
        - 3;
    let v: f64 = words[at].trim_start_matches("(+").parse().unwrap();
    let unit = match words[at + 1] {
        "kB" => 1e3,
        "MB" => 1e6,
        "GB" => 1e9,
        u => panic!("unit {u} in {line}"),
    };
    (v * unit) as u64
}

/// Bytes of every file under `dir`.
fn written(dir: &Path) -> u64 {
    snapshot(dir)
        .iter()
        .filter_map(|(_, b)| b.as_ref().map(|b| b.len() as u64))
        .sum()
}

/// Item 4: sizes beyond the stated limits are refused before anything is written, naming the
/// option; `--ics file:` of an endless device is refused within its bound; and the memory
/// estimate bounds the measured peak within 25 % on shapes that stress each of its terms (a
/// lavapipe run among them).
#[test]
fn item4_sizes_are_checked_and_the_estimate_bounds_the_peak() {
    let root = tempfile::tempdir().unwrap();
    for (args, named) in [
        (
            &["--transient-revs", "18446744073709551615", "--no-analysis"][..],
            "--transient-revs",
        ),
        (
            &["--transient-revs", "18446744073709551615"][..],
            "--transient-revs",
        ),
        (
            &["--transient-revs", "9223372036854775807"][..],
            "--transient-revs",
        ),
        (&["--steps-per-rev", "4294967295"][..], "--steps-per-rev"),
        (&["--steps-per-rev", "1000000000"][..], "--steps-per-rev"),
        (&["--record-revs", "4000000000"][..], "--record-revs"),
        (&["--lyapunov-revs", "4000000000"][..], "--lyapunov-revs"),
        (&["--ics", "file:/dev/zero"][..], "--ics"),
    ] {
        let out = root.path().join("refused");
        let o = bin()
            .args(["--speeds", "2000:2000:1", "--backend", "cpu", "--quiet"])
            .args(args)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(
            e.starts_with("gpusweep: ") && e.contains(named),
            "{args:?}: {e}"
        );
        assert!(!out.exists(), "{args:?} left {}", out.display());
    }
    let tiny = |more: &[&'static str]| -> Vec<&'static str> {
        [
            &[
                "--speeds",
                "2000:2000:1",
                "--transient-revs",
                "4",
                "--record-revs",
                "3",
            ][..],
            more,
        ]
        .concat()
    };
    let shapes: Vec<(&str, Vec<&str>)> = vec![
        ("one instance", tiny(&["--no-analysis", "--backend", "cpu"])),
        (
            "201 instances",
            vec![
                "--speeds",
                "2000:2020:0.1",
                "--transient-revs",
                "50",
                "--record-revs",
                "50",
                "--no-analysis",
                "--backend",
                "cpu",
            ],
        ),
        (
            "201 instances analysed",
            vec![
                "--speeds",
                "2000:2020:0.1",
                "--transient-revs",
                "50",
                "--record-revs",
                "50",
                "--lyapunov-revs",
                "20",
                "--backend",
                "cpu",
            ],
        ),
        (
            "2^18 steps a revolution",
            vec![
                "--speeds",
                "2000:2000:1",
                "--transient-revs",
                "1",
                "--record-revs",
                "2",
                "--steps-per-rev",
                "262144",
                "--no-analysis",
                "--backend",
                "cpu",
            ],
        ),
        (
            "2 x 10^4 recorded revolutions",
            vec![
                "--speeds",
                "2000:2003:1",
                "--transient-revs",
                "1",
                "--record-revs",
                "20000",
                "--steps-per-rev",
                "16",
                "--no-analysis",
                "--backend",
                "cpu",
            ],
        ),
    ];
    if !have_time() {
        return;
    }
    let mut shapes = shapes;
    if common::have_adapter("item4's lavapipe shapes") {
        shapes.push((
            "--backend auto choosing the CPU, one instance",
            tiny(&["--no-analysis"]),
        ));
        shapes.push((
            "lavapipe, 21 instances",
            vec![
                "--speeds",
                "2000:2020:1",
                "--transient-revs",
                "20",
                "--record-revs",
                "20",
                "--no-analysis",
                "--backend",
                "gpu",
            ],
        ));
        shapes.push((
            "lavapipe, 2 x 10^4 recorded revolutions",
            vec![
                "--speeds",
                "2000:2003:1",
                "--transient-revs",
                "1",
                "--record-revs",
                "20000",
                "--steps-per-rev",
                "16",
                "--no-analysis",
                "--backend",
                "gpu",
            ],
        ));
    }
    for (k, (what, args)) in shapes.iter().enumerate() {
        let out = root.path().join(format!("shape{k}"));
        let (ok, e, peak) = run_measured(args, &out);
        assert!(ok, "{what}: {e}");
        let est = estimated(&e, "memory");
        let ratio = est as f64 / peak as f64;
        println!("{what}: estimate {est} B, peak {peak} B, ratio {ratio:.3}");
        assert!(
            (1.0..=1.25).contains(&ratio),
            "{what}: estimate {est} B against a peak of {peak} B"
        );
    }
}

/// A tmpfs of `size` mounted at a fresh folder, unmounted when dropped (None, with a notice,
/// where mounting is not permitted: not root, or a container without the capability).
struct SmallDisk(PathBuf);

impl SmallDisk {
    fn mount(at: &Path, size: &str) -> Option<SmallDisk> {
        fs::create_dir_all(at).unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(at)
            .output()
            .is_ok_and(|o| o.status.success());
        if !ok {
            eprintln!("NOTICE: the full-disk part of item7 skipped: cannot mount a tmpfs here");
        }
        ok.then(|| SmallDisk(at.to_path_buf()))
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// Item 7: the output estimate is within 25 % of what is written, and a disk that fills while
/// the run goes stops it with the resume command; that command, once there is room, writes the
/// uninterrupted run's files.
#[test]
fn item7_the_output_estimate_holds_and_a_full_disk_says_how_to_resume() {
    let root = tempfile::tempdir().unwrap();
    let shapes: [&[&str]; 4] = [
        &[
            "--speeds",
            "2000:2000:1",
            "--transient-revs",
            "4",
            "--record-revs",
            "3",
        ],
        &[
            "--speeds",
            "2000:2020:0.1",
            "--transient-revs",
            "50",
            "--record-revs",
            "50",
        ],
        &[
            "--speeds",
            "2000:2020:0.1",
            "--transient-revs",
            "50",
            "--record-revs",
            "50",
            "--lyapunov-revs",
            "20",
        ],
        &[
            "--speeds",
            "2000:2003:1",
            "--transient-revs",
            "1",
            "--record-revs",
            "20000",
            "--steps-per-rev",
            "16",
        ],
    ];
    for (k, args) in shapes.iter().enumerate() {
        let out = root.path().join(format!("shape{k}"));
        let analysis: &[&str] = if args.contains(&"--lyapunov-revs") {
            &[]
        } else {
            &["--no-analysis"]
        };
        let o = bin()
            .args(*args)
            .args(analysis)
            .args(["--backend", "cpu", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let e = stderr(&o);
        assert!(o.status.success(), "{e}");
        let (est, got) = (estimated(&e, "output"), written(&out));
        let ratio = est as f64 / got as f64;
        println!("{args:?}: output estimate {est} B, written {got} B, ratio {ratio:.3}");
        assert!(
            (0.8..=1.25).contains(&ratio),
            "{args:?}: {est} B estimated, {got} B written"
        );
    }

    // The full disk: a 16 MB tmpfs, filled by another writer once the first part is in.
    let sweep = [
        "--speeds",
        "2000:2020:0.1",
        "--transient-revs",
        "200",
        "--record-revs",
        "50",
        "--chunk",
        "10",
        "--no-analysis",
        "--backend",
        "cpu",
        "--quiet",
    ];
    let want_dir = root.path().join("whole");
    let o = bin()
        .args(sweep)
        .arg("--out")
        .arg(&want_dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let Some(disk) = SmallDisk::mount(&root.path().join("disk"), "16m") else {
        return;
    };
    let out = disk.0.join("run");
    let child = bin()
        .args(sweep)
        .arg("--out")
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let parts = out.join(".gpusweep-parts");
    let first = std::time::Instant::now();
    while !fs::read_dir(&parts).is_ok_and(|d| {
        d.flatten()
            .any(|e| e.file_name().to_string_lossy().ends_with(".mp"))
    }) {
        assert!(first.elapsed().as_secs() < 60, "no part appeared");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let filler = disk.0.join("filler");
    {
        use std::io::Write;
        let mut f = fs::File::create(&filler).unwrap();
        let block = vec![0u8; 1 << 16];
        while f.write_all(&block).is_ok() {}
    }
    let o = child.wait_with_output().unwrap();
    let e = stderr(&o);
    assert!(
        !o.status.success(),
        "the run did not notice the full disk: {e}"
    );
    assert!(
        e.contains("No space left") && e.contains("--resume"),
        "no resume hint on a full disk: {e}"
    );
    fs::remove_file(&filler).unwrap();
    let o = bin()
        .args(sweep)
        .arg("--resume")
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(results(&out), results(&want_dir));
}

/// Item 10: each message of the review names the option or place that is wrong.
#[test]
fn item10_messages_name_what_is_wrong() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("o");
    let refused = |args: &[&str]| -> String {
        let o = bin()
            .args(TINY)
            .args(args)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{args:?} was accepted");
        assert!(!out.exists(), "{args:?} left an output folder");
        stderr(&o)
    };
    // A negative speed is a value, not an unknown flag.
    let e = bin()
        .args(["--speeds", "-5:100:1", "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let e = stderr(&e);
    assert!(
        e.contains("--speeds") && !e.contains("unexpected argument"),
        "{e}"
    );
    // --config: missing, a folder, binary garbage, a TOML error with its line and column.
    let garbage = root.path().join("garbage.toml");
    fs::write(&garbage, [0xff, 0xfe, 0x00, 0x9c, 0x80]).unwrap();
    let bad = root.path().join("bad.toml");
    fs::write(&bad, "[rotor]\nm_p = 32.1\nk = = 3\n").unwrap();
    let missing = root.path().join("missing.toml");
    for (path, says) in [
        (&missing, "no such file"),
        (&root.path().to_path_buf(), "folder"),
        (&garbage, "UTF-8"),
    ] {
        let e = refused(&["--config", path.to_str().unwrap()]);
        assert!(e.contains("--config") && e.contains(says), "{e}");
    }
    let e = refused(&["--config", bad.to_str().unwrap()]);
    assert!(
        e.contains("bad.toml") && e.contains("line 3, column 5"),
        "{e}"
    );
    // --ics file: a 10 MB header is not echoed; a column twice is refused.
    let huge = root.path().join("huge.csv");
    fs::write(&huge, format!("{}\n1\n", "x".repeat(10 << 20))).unwrap();
    let e = refused(&["--ics", &format!("file:{}", huge.display())]);
    assert!(
        e.contains("--ics") && e.len() < 500,
        "{} bytes: {}",
        e.len(),
        &e[..300]
    );
    let twice = root.path().join("twice.csv");
    fs::write(&twice, "x_p,y_p,x_p\n1e-6,0,2e-6\n").unwrap();
    let e = refused(&["--ics", &format!("file:{}", twice.display())]);
    assert!(e.contains("x_p") && e.contains("twice"), "{e}");

    // merge: never into a shard or its checkpoint; a failed merge leaves no folder.
    let s0 = root.path().join("s0");
    let o = shard(&s0, 0, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s1 = root.path().join("s1");
    let o = shard(&s1, 1, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = snapshot(&s0);
    for inside in [
        s0.clone(),
        s0.join("merged"),
        s0.join(".gpusweep-parts"),
        s0.join(".gpusweep-parts/merged"),
    ] {
        let o = merge(&[s0.clone(), s1.clone()], &inside);
        let e = stderr(&o);
        assert!(
            !o.status.success(),
            "merge into {} accepted",
            inside.display()
        );
        assert!(
            e.contains("--out") && e.contains("inside the shard folder"),
            "{e}"
        );
        assert_eq!(
            snapshot(&s0),
            before,
            "merge into {} changed the shard",
            inside.display()
        );
    }
    let failed = root.path().join("failed");
    fs::remove_file(s1.join(".gpusweep-parts").join(format!("{P0}.mp")))
        .or_else(|_| {
            let p = s1.join(".gpusweep-parts");
            let mp = fs::read_dir(&p)
                .unwrap()
                .flatten()
                .find(|e| e.file_name().to_string_lossy().ends_with(".mp"))
                .unwrap()
                .path();
            fs::write(&mp, b"damaged")
        })
        .unwrap();
    let o = merge(&[s0.clone(), s1.clone()], &failed);
    assert!(!o.status.success());
    assert!(!failed.exists(), "a failed merge left {}", failed.display());
}

/// Item 5: SIGTERM stops a run inside its only chunk on every integrator (SIMD RK4, DOP853, the
/// GPU kernel on lavapipe) within a second, printing the resume command; the checkpoint keeps
/// nothing of the dropped chunk. (tests/long_runs.rs resumes a sweep and a basin so stopped.)
#[test]
fn item5_a_signal_stops_a_running_chunk() {
    let root = tempfile::tempdir().unwrap();
    let mut engines: Vec<(&str, Vec<&str>)> = vec![
        ("rk4", vec!["--backend", "cpu"]),
        ("dop853", vec!["--backend", "cpu", "--method", "adaptive"]),
    ];
    if common::have_adapter("item5 on the GPU") {
        engines.push(("gpu", vec!["--backend", "gpu", "--precision", "f32"]));
    }
    // All engines at once: one wait of 2 s instead of one each.
    let runs: Vec<_> = engines
        .iter()
        .map(|(what, engine)| {
            let out = root.path().join(what);
            // One instance of 10⁷ revolutions: minutes in one chunk on any of them.
            let child = bin()
                .args(["--speeds", "2000:2000:1", "--transient-revs", "10000000"])
                .args(["--record-revs", "3", "--no-analysis", "--quiet"])
                .args(engine)
                .arg("--out")
                .arg(&out)
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            (*what, out, child)
        })
        .collect();
    for (_, out, _) in &runs {
        while !out.join(".gpusweep-parts").join("key.json").exists() {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    }
    // Well into the chunk (a GPU has compiled its pipeline by now).
    std::thread::sleep(std::time::Duration::from_secs(2));
    for (what, out, child) in runs {
        let signalled = std::time::Instant::now();
        let pid = child.id().to_string();
        assert!(
            Command::new("kill")
                .args(["-TERM", &pid])
                .status()
                .unwrap()
                .success()
        );
        let o = child.wait_with_output().unwrap();
        let took = signalled.elapsed().as_secs_f64();
        let e = stderr(&o);
        println!("{what}: stopped {took:.2} s after SIGTERM");
        assert!(!o.status.success(), "{what}: {e}");
        assert!(
            e.contains("stopped by SIGTERM inside a chunk") && e.contains("--resume"),
            "{what}: {e}"
        );
        assert!(took < 3.0, "{what}: {took:.2} s from SIGTERM to exit");
        // What it leaves is a checkpoint a resume accepts (nothing of the chunk was kept).
        let parts: Vec<String> = fs::read_dir(out.join(".gpusweep-parts"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(parts, ["key.json"], "{what}");
        assert!(!out.join("run.json").exists(), "{what}");
    }
}

/// Item 11: a run far outside the model's range (a 0.1 m eccentricity, a Hertz stiffness of
/// 10⁻³ N/m^1.5: the rotor ends centimetres off centre against a 5 μm clearance) is reported as
/// outside-model-range in summary.csv and the report, not as a class; the preset is not.
#[test]
fn item11_results_outside_the_models_range_are_flagged_not_classified() {
    let root = tempfile::tempdir().unwrap();
    for (k, (param, inside)) in [("e=0.1", false), ("k_b=1e6", false), ("e=3e-5", true)]
        .into_iter()
        .enumerate()
    {
        let out = root.path().join(format!("r{k}"));
        let o = bin()
            .args([
                "--speeds",
                "2000:2004:2",
                "--transient-revs",
                "50",
                "--record-revs",
                "20",
            ])
            .args([
                "--lyapunov-revs",
                "20",
                "--backend",
                "cpu",
                "--quiet",
                "--param",
                param,
            ])
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        let mut rdr = csv::Reader::from_path(out.join("summary.csv")).unwrap();
        let h = rdr.headers().unwrap().clone();
        let col = |name: &str| h.iter().position(|c| c == name).unwrap();
        let (motion, delta) = (col("motion"), col("peak_deflection_m"));
        let rows: Vec<csv::StringRecord> = rdr.records().map(|r| r.unwrap()).collect();
        assert_eq!(rows.len(), 3);
        for r in &rows {
            let d: f64 = r[delta].parse().unwrap();
            // The 6306's balls: 5.95 mm, 1 % of which is the bound.
            assert_eq!(
                r[motion] == *"outside-model-range",
                !inside,
                "{param}: {r:?}"
            );
            assert_eq!(d <= 0.01 * 5.95e-3, inside, "{param}: deflection {d} m");
        }
        let md = fs::read_to_string(out.join("regimes.md")).unwrap();
        let html = fs::read_to_string(out.join("index.html")).unwrap();
        for page in [&md, &html] {
            assert_eq!(
                page.contains("3 of 3 instances left the model's range"),
                !inside,
                "{param}"
            );
        }
    }
}

/// A small xorshift generator: the campaigns are random but repeatable (the seed is printed).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
}

/// An analysed sweep of eleven chunks: its assembly (plots, report) is a good share of it.
const CAMPAIGN: &[&str] = &[
    "--speeds",
    "2000:2040:1",
    "--transient-revs",
    "100",
    "--record-revs",
    "40",
    "--lyapunov-revs",
    "20",
    "--lyapunov-max-revs",
    "20",
    "--chunk",
    "4",
    "--backend",
    "cpu",
    "--quiet",
];

/// Files a folder may hold between runs: the final names, the manifest, the checkpoint.
fn stray_files(out: &Path) -> Vec<PathBuf> {
    snapshot(out)
        .into_iter()
        .map(|(p, _)| p)
        .filter(|p| {
            let top = p
                .components()
                .next()
                .unwrap()
                .as_os_str()
                .to_string_lossy()
                .into_owned();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            !(gpusweep::report::names::is_output_file(&name)
                || name == ".gpusweep-files"
                || top == ".gpusweep-parts"
                    && (p.components().count() == 1
                        || name == "key.json"
                        || name.starts_with("part-")
                            && (name.ends_with(".mp") || name.ends_with(".samples"))))
        })
        .collect()
}

/// Item 6 and the kill/resume campaign: 12 SIGKILLs of one sweep (`kills_wanted`), at random
/// moments, while a final file is written (assembly) and when the last appears (checkpoint
/// removal). After
/// each, every final file present is the uninterrupted run's (run.json aside) and nothing else
/// is left but the checkpoint; the next run is the same command with --resume where a
/// checkpoint remains. The last run's files are the uninterrupted run's, and nothing stray
/// remains. The states a kill left before these fixes (an .mp without its .samples, a
/// `.NAME.XXXX.partial`) are made by hand too: resume and --force recover both.
///
/// Twelve kills (each of the six kill modes twice), not the 24 it had: with the manifest's
/// each-name-once rule taken out (the bug the campaign found) 12 fail it, as 6 and 24 do, in
/// half the time of 24. A longer soak: `GPUSWEEP_SOAK_KILLS=200 cargo test --release --test
/// end_to_end safety::item6` (docs/TESTING.md).
fn kills_wanted() -> u32 {
    std::env::var("GPUSWEEP_SOAK_KILLS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(12)
}

#[test]
fn item6_kill_resume_campaign_leaves_the_files_of_an_uninterrupted_run() {
    let root = tempfile::tempdir().unwrap();
    let want_dir = root.path().join("whole");
    let t0 = std::time::Instant::now();
    let o = bin()
        .args(CAMPAIGN)
        .arg("--out")
        .arg(&want_dir)
        .output()
        .unwrap();
    let whole_s = t0.elapsed().as_secs_f64();
    assert!(o.status.success(), "{}", stderr(&o));
    let want = results(&want_dir);
    let seed = 0x9e3779b97f4a7c15_u64;
    let mut rng = Rng(seed);
    let out = root.path().join("cut");
    let mut phases = std::collections::BTreeMap::<&str, u32>::new();
    let mut kills = 0;
    let mut runs = 0;
    let wanted = kills_wanted();
    while kills < wanted {
        runs += 1;
        assert!(
            runs < 8 * wanted + 8,
            "the campaign does not get its kills in"
        );
        let resume = out.join(".gpusweep-parts").join("key.json").exists();
        let done = out.join("run.json").exists() && !resume;
        let extra: &[&str] = match (resume, done) {
            (true, _) => &["--resume"],
            (false, true) => &["--force"],
            _ => &[],
        };
        let mut child = bin()
            .args(CAMPAIGN)
            .args(extra)
            .arg("--out")
            .arg(&out)
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // A third of the kills while a final file is written, a sixth on the last (index.html: the
        // checkpoint is being removed), the rest at a random moment of the run's length.
        let how = match kills % 6 {
            0 | 3 => "first final file",
            5 => "index.html",
            _ => "random",
        };
        let start = std::time::Instant::now();
        // A resumed run has only the missing parts to compute: the random moment falls within
        // what is left (and the assembly), so that a loaded machine still gets its kills in.
        let parts_done = fs::read_dir(out.join(".gpusweep-parts")).map_or(0, |d| {
            d.flatten()
                .filter(|e| e.file_name().to_string_lossy().ends_with(".mp"))
                .count()
        });
        let left = (1.0 - parts_done as f64 / 11.0).max(0.3);
        let at =
            std::time::Duration::from_secs_f64(whole_s * left * rng.below(1000) as f64 / 1000.0);
        // A finished run redone with --force first removes its index.html: the kill waits for
        // the new one (without this, a run that had finished left this mode waiting forever).
        let mut page_gone = !out.join("index.html").exists();
        let hit = loop {
            if child.try_wait().unwrap().is_some() {
                break false;
            }
            let now = match how {
                "random" => start.elapsed() >= at,
                "index.html" => {
                    let page = out.join("index.html").exists();
                    page_gone |= !page;
                    page && (page_gone || !done)
                }
                // A final file being written, or every part in: the assembly has begun.
                _ => {
                    fs::read_dir(&out).is_ok_and(|d| {
                        d.flatten()
                            .any(|e| e.file_name().to_string_lossy().ends_with(".partial"))
                    }) || fs::read_dir(out.join(".gpusweep-parts")).is_ok_and(|d| {
                        d.flatten()
                            .filter(|e| e.file_name().to_string_lossy().ends_with(".mp"))
                            .count()
                            == 11
                    }) && !done
                }
            };
            if now {
                child.kill().unwrap();
                break true;
            }
            std::thread::sleep(std::time::Duration::from_micros(200));
        };
        child.wait().unwrap();
        if !hit {
            continue;
        }
        kills += 1;
        // What the kill interrupted, from what it left.
        let parts = out.join(".gpusweep-parts");
        let finals = want
            .iter()
            .filter(|(p, _)| p != Path::new(".gpusweep-files") && out.join(p).exists())
            .count();
        let names: Vec<String> = snapshot(&out)
            .into_iter()
            .map(|(p, _)| p.to_string_lossy().into_owned())
            .collect();
        // A final file's temporary (a part's lives inside the checkpoint folder).
        let partial = names
            .iter()
            .any(|n| !n.contains('/') && n.ends_with(".partial"));
        let mps = names.iter().filter(|n| n.ends_with(".mp")).count();
        // 41 speeds in chunks of 4: 11 parts.
        let phase = match (parts.join("key.json").exists(), finals) {
            (false, 0) => "start-up",
            (false, _) => "after the checkpoint",
            _ if partial => "writing the files",
            (true, n) if n == want.len() - 1 && mps < 11 => "removing the checkpoint",
            _ => "computing",
        };
        *phases.entry(phase).or_default() += 1;
        // The manifest grows as the files are written; every other file is whole or absent.
        let now = results(&out);
        for (p, digest) in want
            .iter()
            .filter(|(p, _)| p != Path::new(".gpusweep-files"))
        {
            if let Some((_, got)) = now.iter().find(|(q, _)| q == p) {
                assert_eq!(
                    got,
                    digest,
                    "kill {kills} ({phase}): {} differs",
                    p.display()
                );
            }
        }
        let stray: Vec<PathBuf> = stray_files(&out)
            .into_iter()
            .filter(|p| !p.to_string_lossy().ends_with(".partial"))
            .collect();
        assert!(stray.is_empty(), "kill {kills} ({phase}) left {stray:?}");
    }
    // Finish: resume where a checkpoint remains, else the run is complete.
    if out.join(".gpusweep-parts").join("key.json").exists() || !out.join("run.json").exists() {
        let extra: &[&str] = if out.join(".gpusweep-parts").join("key.json").exists() {
            &["--resume"]
        } else {
            &[]
        };
        let o = bin()
            .args(CAMPAIGN)
            .args(extra)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
    }
    assert_eq!(
        results(&out),
        want,
        "the campaign's files differ from the uninterrupted run"
    );
    assert!(stray_files(&out).is_empty(), "{:?}", stray_files(&out));
    assert!(!out.join(".gpusweep-parts").exists());
    println!(
        "seed {seed:#x}: {kills} SIGKILLs in {runs} runs: {phases:?}; every resume gave the uninterrupted files"
    );

    // The states the old removal order and a kill among the final writes left.
    let stopped = root.path().join("stopped");
    let mut child = bin()
        .args(CAMPAIGN)
        .arg("--out")
        .arg(&stopped)
        .spawn()
        .unwrap();
    while fs::read_dir(stopped.join(".gpusweep-parts")).map_or(0, |d| {
        d.flatten()
            .filter(|e| e.file_name().to_string_lossy().ends_with(".mp"))
            .count()
    }) < 4
    {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let parts = stopped.join(".gpusweep-parts");
    let samples = fs::read_dir(&parts)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.to_string_lossy().ends_with(".samples"))
        .unwrap();
    fs::remove_file(&samples).unwrap();
    fs::write(stopped.join(".summary.csv.AbC123.partial"), "half a file").unwrap();
    let o = bin()
        .args(CAMPAIGN)
        .arg("--resume")
        .arg("--out")
        .arg(&stopped)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("computing its instances again"),
        "{}",
        stderr(&o)
    );
    assert_eq!(results(&stopped), want);
    fs::write(stopped.join(".poincare.csv.XyZ789.partial"), "half a file").unwrap();
    let o = bin()
        .args(CAMPAIGN)
        .arg("--force")
        .arg("--out")
        .arg(&stopped)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(results(&stopped), want);
    assert!(
        stray_files(&stopped).is_empty(),
        "{:?}",
        stray_files(&stopped)
    );
}

/// The corruption campaign: 36 random damages (seeded) of a finished shard's parts, each kind
/// of a hostile edit or a failing disk. Every one is refused by merge, naming the part; resume
/// recomputes a damaged part or refuses a foreign one; no damaged byte reaches an output.
#[test]
fn corruption_campaign_no_damaged_part_reaches_an_output() {
    let root = tempfile::tempdir().unwrap();
    let base: Vec<PathBuf> = (0..2)
        .map(|i| root.path().join(format!("base{i}")))
        .collect();
    for (i, d) in base.iter().enumerate() {
        let o = shard(d, i as u32, &[]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let want_dir = root.path().join("want");
    assert!(merge(&base, &want_dir).status.success());
    let want = results(&want_dir);
    let parts0 = base[0].join(".gpusweep-parts");
    let mut names: Vec<String> = fs::read_dir(&parts0)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("part-"))
        .collect();
    names.sort();
    let kinds = [
        "truncate",
        "flip a bit",
        "zero a run of bytes",
        "append bytes",
        "delete the .samples",
        "delete the .mp",
        "another part's file in its place",
        "swap two parts' .mp",
        "a part under a shifted name",
    ];
    let seed = 0x2545f4914f6cdd1d_u64;
    let mut rng = Rng(seed);
    let mut tally = std::collections::BTreeMap::<String, u32>::new();
    for trial in 0..36 {
        let kind = kinds[trial % kinds.len()];
        let case: Vec<PathBuf> = (0..2)
            .map(|i| root.path().join(format!("c{trial}-{i}")))
            .collect();
        for (b, c) in base.iter().zip(&case) {
            copy_tree(b, c);
        }
        let dir = case[0].join(".gpusweep-parts");
        let pick = |rng: &mut Rng| dir.join(&names[rng.below(names.len() as u64) as usize]);
        let f = pick(&mut rng);
        let len = fs::metadata(&f).unwrap().len();
        match kind {
            "truncate" => {
                let to = rng.below(len);
                fs::OpenOptions::new()
                    .write(true)
                    .open(&f)
                    .unwrap()
                    .set_len(to)
                    .unwrap();
            }
            "flip a bit" => {
                let mut b = fs::read(&f).unwrap();
                let i = rng.below(len) as usize;
                b[i] ^= 1 << rng.below(8);
                fs::write(&f, b).unwrap();
            }
            "zero a run of bytes" => {
                let mut b = fs::read(&f).unwrap();
                let i = rng.below(len) as usize;
                let n = 1 + rng.below(16) as usize;
                let was = b.clone();
                let end = (i + n).min(b.len());
                b[i..end].fill(0);
                if b == was {
                    b[i] = 0xff;
                }
                fs::write(&f, b).unwrap();
            }
            "append bytes" => {
                let mut b = fs::read(&f).unwrap();
                b.extend((0..1 + rng.below(64)).map(|k| k as u8));
                fs::write(&f, b).unwrap();
            }
            "delete the .samples" | "delete the .mp" => {
                let ext = if kind.ends_with("samples") {
                    "samples"
                } else {
                    "mp"
                };
                let stem = f.to_string_lossy().rsplit_once('.').unwrap().0.to_string();
                fs::remove_file(format!("{stem}.{ext}")).unwrap();
            }
            "another part's file in its place" | "swap two parts' .mp" => {
                let ext = f.extension().unwrap().to_string_lossy().into_owned();
                let ext = if kind.starts_with("swap") {
                    "mp".to_string()
                } else {
                    ext
                };
                let same: Vec<&String> = names.iter().filter(|n| n.ends_with(&ext)).collect();
                let (a, b) = (same[0], same[1 + rng.below(same.len() as u64 - 1) as usize]);
                let (pa, pb) = (dir.join(a), dir.join(b));
                let (ba, bb) = (fs::read(&pa).unwrap(), fs::read(&pb).unwrap());
                fs::write(&pa, &bb).unwrap();
                if kind.starts_with("swap") {
                    fs::write(&pb, &ba).unwrap();
                }
            }
            _ => {
                // A part renamed one instance on: a range it does not hold.
                let stem = f.to_string_lossy().rsplit_once('.').unwrap().0.to_string();
                let (a, b) = stem
                    .rsplit_once("part-")
                    .unwrap()
                    .1
                    .split_once('-')
                    .unwrap();
                let (a, b): (u64, u64) = (a.parse().unwrap(), b.parse().unwrap());
                for ext in ["mp", "samples"] {
                    fs::rename(
                        format!("{stem}.{ext}"),
                        dir.join(format!("part-{:012}-{:012}.{ext}", a + 1, b + 1)),
                    )
                    .unwrap();
                }
            }
        }
        let out = root.path().join(format!("m{trial}"));
        let o = merge(&case, &out);
        let e = stderr(&o);
        assert!(
            !o.status.success(),
            "trial {trial} ({kind}): merge accepted it"
        );
        assert!(
            !out.join("poincare.csv").exists(),
            "trial {trial} ({kind}) wrote output"
        );
        assert!(
            e.contains("part-") || e.contains("instances"),
            "trial {trial} ({kind}): {e}"
        );
        let o = shard(&case[0], 0, &["--resume"]);
        let verdict = if o.status.success() {
            let out = root.path().join(format!("r{trial}"));
            let m = merge(&case, &out);
            assert!(m.status.success(), "trial {trial} ({kind}): {}", stderr(&m));
            assert_eq!(
                results(&out),
                want,
                "trial {trial} ({kind}): damage reached an output"
            );
            "recomputed on resume"
        } else {
            assert!(
                stderr(&o).contains("part-"),
                "trial {trial} ({kind}): {}",
                stderr(&o)
            );
            "refused on resume"
        };
        *tally.entry(format!("{kind}: {verdict}")).or_default() += 1;
    }
    println!("seed {seed:#x}: 36 damaged parts, 36 refused by merge; {tally:#?}");
}

// --- The second hostile review (issue 35): one test per finding, named after what it guards.

/// Runs `cmd` with a deadline: None (the child killed) when it is still running at `secs`.
fn within(mut cmd: Command, secs: u64) -> Option<Output> {
    use std::process::Stdio;
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(secs);
    while child.try_wait().unwrap().is_none() {
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    Some(child.wait_with_output().unwrap())
}

fn mkfifo(path: &Path) {
    let ok = Command::new("mkfifo").arg(path).status().unwrap().success();
    assert!(ok, "mkfifo {}", path.display());
}

/// Finding 1 (severe): `merge up down --out o --force`, the shards inside `o`, deleted both
/// shards. Merge never removes a folder it reads: refused with or without --force, and the
/// refusal says that the folder is the merge's input, not "another run's files".
#[test]
fn merge_never_removes_a_folder_it_reads() {
    let root = tempfile::tempdir().unwrap();
    let o = root.path().join("o");
    let (up, down) = (o.join("up"), o.join("down"));
    assert!(shard(&up, 0, &[]).status.success());
    assert!(shard(&down, 1, &[]).status.success());
    let before = snapshot(&o);
    for force in [true, false] {
        let mut c = bin();
        c.arg("merge").args([&up, &down]).args(["--quiet", "--out"]);
        c.arg(&o);
        if force {
            c.arg("--force");
        }
        let out = c.output().unwrap();
        let e = stderr(&out);
        assert!(
            !out.status.success(),
            "force {force}: merged into its inputs' folder"
        );
        assert!(
            e.contains("which this command reads") && !e.contains("another run's files"),
            "force {force}: {e}"
        );
        assert_eq!(snapshot(&o), before, "force {force}: the shards changed");
    }
    // Merged elsewhere, the same shards give the run.
    let m = root.path().join("m");
    let out = merge(&[up.clone(), down.clone()], &m);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(snapshot(&o), before, "merge read its shards only");
}

/// Finding 2: `--force` on a parent folder deleted a running run's subfolder. Every lock beneath
/// a folder --force would clear is taken first: a held one refuses the whole --force, naming
/// the holder, and nothing is removed.
#[test]
fn force_respects_every_lock_beneath_it() {
    let root = tempfile::tempdir().unwrap();
    let p = root.path().join("p");
    assert!(tiny(&p.join("up"), &[]).status.success());
    assert!(tiny(&p, &["--force"]).status.success());
    assert!(tiny(&p.join("up"), &["--force"]).status.success());
    let before = snapshot(&p);
    // This test process holds the subfolder's lock, as a running gpusweep does.
    let held = fs::File::open(p.join("up")).unwrap();
    held.try_lock().unwrap();
    let o = tiny(&p, &["--force"]);
    let e = stderr(&o);
    assert!(!o.status.success(), "--force cleared a locked subfolder");
    assert!(
        e.contains(&p.join("up").display().to_string())
            && e.contains(&format!("pid {}", std::process::id())),
        "{e}"
    );
    assert_eq!(snapshot(&p), before, "a refused --force removed something");
    drop(held);
    assert!(tiny(&p, &["--force"]).status.success());
}

/// Finding 12: the lock can be taken by anyone who can read the folder. A lock held by a
/// process that is not gpusweep is named as such, with its pid and user, not blamed on
/// "another gpusweep run".
#[test]
fn a_lock_held_by_another_process_is_named_for_what_it_is() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("o");
    fs::create_dir(&out).unwrap();
    let held = fs::File::open(&out).unwrap();
    held.lock_shared().unwrap();
    let o = tiny(&out, &[]);
    let e = stderr(&o);
    assert!(!o.status.success());
    assert!(
        e.contains(&format!("pid {}", std::process::id()))
            && e.contains("not a gpusweep run")
            && !e.contains("another gpusweep run"),
        "{e}"
    );
    assert_eq!(fs::read_dir(&out).unwrap().count(), 0, "nothing written");
}

/// The syscalls of the kill campaign: every call that changes which files a folder holds.
const FILE_CALLS: &[&str] = &[
    "rename",
    "renameat",
    "renameat2",
    "unlink",
    "unlinkat",
    "rmdir",
    "mkdir",
    "mkdirat",
];

/// Whether strace runs here (it needs ptrace); under CI its absence fails the campaign.
fn have_strace() -> bool {
    let ok = Command::new("strace")
        .args(["-qq", "-e", "trace=none", "true"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            !common::ci(),
            "CI is set but strace is missing or cannot trace"
        );
        eprintln!("NOTICE: the syscall fault campaign skipped: no working strace here");
    }
    ok
}

/// A folder's results without an empty checkpoint remnant (a folder a kill at the final rmdir
/// leaves, which any later run removes).
fn results_but_remnant(dir: &Path) -> Vec<(PathBuf, Option<(u64, usize)>)> {
    let cp = dir.join(".gpusweep-parts");
    let remnant = fs::read_dir(&cp).is_ok_and(|d| d.count() == 0);
    records_aside(dir)
        .into_iter()
        .filter(|(p, _)| !(remnant && p == Path::new(".gpusweep-parts")))
        .collect()
}

/// `results`, with a checkpoint's own records present but not compared: key.json and
/// shard.json hold the command line (and its --out) and a shard's wall time.
fn records_aside(dir: &Path) -> Vec<(PathBuf, Option<(u64, usize)>)> {
    results(dir)
        .into_iter()
        .map(|(p, d)| match p.file_name().and_then(|n| n.to_str()) {
            Some("key.json" | "shard.json") => (p, d.map(|_| (0, 0))),
            _ => (p, d),
        })
        .collect()
}

/// Finding 3: a kill just before key.json is renamed, or at the final rmdir (and ENOSPC/EIO
/// there), left folders that neither --resume nor a rerun nor --force would take. The campaign:
/// a kill (SIGKILL, by strace's fault injection) before every rename, unlink, rmdir and mkdir a
/// sharded-in-parts sweep makes, and an EIO from every rename, unlink and rmdir. After each,
/// the run is continued as the Slurm script does (with --resume where a key.json remains, else
/// the same command), and the folder then holds the uninterrupted run's files, byte for byte;
/// where the first run had completed, a --force rerun clears what remains of its checkpoint.
#[test]
fn a_kill_or_a_failed_call_at_any_rename_unlink_rmdir_or_mkdir_leaves_a_resumable_folder() {
    if !have_strace() {
        return;
    }
    let parts: Vec<&str> = PARTS.iter().copied().chain(["--chunk", "2"]).collect();
    let shard: Vec<&str> = parts.iter().copied().chain(["--shard", "0/2"]).collect();
    let analysed = [
        "--speeds",
        "2000:2010:5",
        "--transient-revs",
        "10",
        "--record-revs",
        "8",
        "--lyapunov-revs",
        "20",
        "--backend",
        "cpu",
        "--chunk",
        "1",
        "--quiet",
    ];
    let mut all = (0, 0);
    for args in [&parts[..], &shard[..], &analysed[..]] {
        let (cases, fired) = fault_campaign(args);
        all = (all.0 + cases, all.1 + fired);
    }
    eprintln!(
        "fault campaign: {} injections in all, {} ended the run; every folder resumable to the \
            uninterrupted run's files",
        all.0, all.1
    );
}

/// The campaign of the test above on the run `args`: (injections, how many ended the run).
fn fault_campaign(args: &[&str]) -> (usize, usize) {
    let root = tempfile::tempdir().unwrap();
    let run = |out: &Path, extra: &[&str]| {
        bin()
            .args(args)
            .args(extra)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    let reference = root.path().join("ref");
    assert!(run(&reference, &[]).status.success());
    let want = records_aside(&reference);
    // How many of each call one run makes.
    let log = root.path().join("calls.log");
    let probe = root.path().join("probe");
    let traced = Command::new("strace")
        .args(["-f", "-qq", "-o"])
        .arg(&log)
        .args(["-e", &format!("trace={}", FILE_CALLS.join(","))])
        .arg(exe())
        .args(args)
        .arg("--out")
        .arg(&probe)
        .output()
        .unwrap();
    assert!(traced.status.success(), "{}", stderr(&traced));
    let text = fs::read_to_string(&log).unwrap();
    let mut counts: Vec<(&str, usize)> = Vec::new();
    for call in FILE_CALLS {
        let n = text
            .lines()
            .filter(|l| {
                l.split_whitespace()
                    .nth(1)
                    .is_some_and(|w| w.starts_with(&format!("{call}(")))
            })
            .count();
        if n > 0 {
            counts.push((call, n));
        }
    }
    let total: usize = counts.iter().map(|c| c.1).sum();
    assert!(total >= 8, "only {total} file calls traced: {counts:?}");
    let (mut cases, mut fired) = (0, 0);
    for &(call, n) in &counts {
        let modes: &[&str] = if call.starts_with("mkdir") {
            &["signal=KILL"]
        } else {
            &["signal=KILL", "error=EIO"]
        };
        for mode in modes {
            for k in 1..=n {
                cases += 1;
                let out = root.path().join(format!("case-{cases}"));
                let first = Command::new("strace")
                    .args(["-f", "-qq", "-o", "/dev/null", "-e"])
                    .arg(format!("trace={call}"))
                    .arg("-e")
                    .arg(format!("inject={call}:{mode}:when={k}"))
                    .arg(exe())
                    .args(args)
                    .arg("--out")
                    .arg(&out)
                    .output()
                    .unwrap();
                let what = format!("{call} #{k} {mode}");
                if !first.status.success() {
                    fired += 1;
                }
                assert!(
                    !stderr(&first).contains("panicked"),
                    "{what}: {}",
                    stderr(&first)
                );
                let completed = out.is_dir() && results_but_remnant(&out) == want;
                if out.join(".gpusweep-parts/key.json").is_file() {
                    let r = run(&out, &["--resume"]);
                    assert!(r.status.success(), "{what}: --resume: {}", stderr(&r));
                } else if !completed {
                    let r = run(&out, &[]);
                    assert!(r.status.success(), "{what}: a rerun: {}", stderr(&r));
                }
                assert_eq!(results_but_remnant(&out), want, "{what}");
                if records_aside(&out) != want {
                    let r = run(&out, &["--force"]);
                    assert!(r.status.success(), "{what}: --force: {}", stderr(&r));
                    assert_eq!(records_aside(&out), want, "{what}: after --force");
                }
                fs::remove_dir_all(&out).unwrap();
            }
        }
    }
    eprintln!(
        "fault campaign on {args:?}: {cases} injections over {total} file calls ({counts:?}), \
            {fired} ended the run"
    );
    assert!(
        fired * 2 >= cases,
        "only {fired} of {cases} injections took effect"
    );
    (cases, fired)
}

/// Finding 4: links in hidden files were followed. A manifest that is a link is never written
/// through; a checkpoint folder that is a link is neither resumed nor cleared (the folder it
/// points to keeps its files); a link owned by another user is refused as --out.
#[test]
fn hidden_files_and_the_checkpoint_are_never_followed_through_links() {
    let root = tempfile::tempdir().unwrap();
    let victim = root.path().join("victim");
    fs::write(&victim, "the user's own file\n").unwrap();
    // A shard keeps its checkpoint: a folder --resume takes.
    let o = root.path().join("o");
    assert!(shard(&o, 0, &[]).status.success());
    fs::remove_file(o.join(".gpusweep-files")).unwrap();
    std::os::unix::fs::symlink(&victim, o.join(".gpusweep-files")).unwrap();
    let r = shard(&o, 0, &["--resume"]);
    assert_eq!(
        fs::read_to_string(&victim).unwrap(),
        "the user's own file\n",
        "{}",
        stderr(&r)
    );
    if !r.status.success() {
        assert!(stderr(&r).contains("symbolic link"), "{}", stderr(&r));
    }
    // The checkpoint a link to another folder of parts-like files.
    let other = root.path().join("other");
    let p = root.path().join("p");
    assert!(shard(&p, 0, &[]).status.success());
    copy_tree(&p.join(".gpusweep-parts"), &other);
    fs::write(other.join(".key.json.abc123.partial"), "mine").unwrap();
    fs::remove_dir_all(p.join(".gpusweep-parts")).unwrap();
    std::os::unix::fs::symlink(&other, p.join(".gpusweep-parts")).unwrap();
    let kept = snapshot(&other);
    for extra in [&["--resume"][..], &["--force"][..], &[][..]] {
        let r = shard(&p, 0, extra);
        assert!(!r.status.success(), "{extra:?} ran through the link");
        assert_eq!(
            snapshot(&other),
            kept,
            "{extra:?} touched the link's target"
        );
    }
    // A link as --out owned by another user (as root only: lchown needs it).
    let theirs = root.path().join("theirs");
    std::os::unix::fs::symlink(&other, &theirs).unwrap();
    if std::os::unix::fs::lchown(&theirs, Some(65534), Some(65534)).is_ok() {
        let r = tiny(&theirs, &["--force"]);
        assert!(!r.status.success());
        assert!(
            stderr(&r).contains("owned by another user"),
            "{}",
            stderr(&r)
        );
        assert_eq!(snapshot(&other), kept);
    } else {
        eprintln!("NOTICE: the other user's link skipped: lchown needs root");
    }
}

/// Finding 5: a FIFO or a device as a file the command reads hung it or read without end. Each
/// is refused at once (well within the 20 s deadline), naming the file.
#[test]
fn a_fifo_or_a_device_is_refused_at_once_and_never_read_without_end() {
    let root = tempfile::tempdir().unwrap();
    let fifo = root.path().join("fifo");
    mkfifo(&fifo);
    let f = fifo.display().to_string();
    let ics = format!("file:{f}");
    for (args, says) in [
        (vec!["--config", "/dev/zero"], "a device"),
        (vec!["--config", &f], "a FIFO"),
        (vec!["--ics", &ics], "a FIFO"),
    ] {
        let out = root.path().join("o");
        let mut c = bin();
        c.args(TINY).args(&args).arg("--out").arg(&out);
        let o = within(c, 20).unwrap_or_else(|| panic!("{args:?} hung"));
        let e = stderr(&o);
        assert!(!o.status.success() && e.contains(says), "{args:?}: {e}");
        assert!(!out.exists(), "{args:?} made the output folder");
    }
    // gpusweep's own files: a FIFO or a link to /dev/zero as the manifest, key.json, a part.
    let base = root.path().join("shard");
    assert!(shard(&base, 0, &[]).status.success());
    let cases: [(&str, bool); 4] = [
        (".gpusweep-files", true),
        (".gpusweep-parts/key.json", true),
        (".gpusweep-parts/part-000000000000-000000000002.mp", false),
        (
            ".gpusweep-parts/part-000000000000-000000000002.samples",
            false,
        ),
    ];
    for (i, (name, as_fifo)) in cases.iter().enumerate() {
        for link in [false, true] {
            let o = root.path().join(format!("c{i}-{link}"));
            copy_tree(&base, &o);
            let p = o.join(name);
            fs::remove_file(&p).unwrap();
            if link {
                std::os::unix::fs::symlink("/dev/zero", &p).unwrap();
            } else if *as_fifo || i > 1 {
                mkfifo(&p);
            }
            for extra in [&["--resume"][..], &[][..]] {
                let mut c = bin();
                c.args(PARTS)
                    .args(["--chunk", "2", "--shard", "0/2"])
                    .args(extra)
                    .arg("--out")
                    .arg(&o);
                let r =
                    within(c, 20).unwrap_or_else(|| panic!("{name} link {link} {extra:?} hung"));
                assert!(!stderr(&r).contains("panicked"), "{}", stderr(&r));
            }
            let mut c = bin();
            c.arg("merge").arg(&o).args(["--quiet", "--out"]);
            c.arg(root.path().join(format!("m{i}-{link}")));
            let r = within(c, 20).unwrap_or_else(|| panic!("merge of {name} hung"));
            assert!(!r.status.success(), "merge of half a run");
        }
    }
}

/// Finding 6: a backtick in a path closed regimes.md's code span (live HTML), and a hand-edited
/// shard.json reached the merged pages. The command is one code span whatever it holds, text
/// is escaped for Markdown, and shard.json is sealed: an edited one is refused by merge.
#[test]
fn text_reaching_markdown_is_escaped_and_shard_records_are_sealed() {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("c");
    fs::create_dir(&dir).unwrap();
    let config = dir.join("a` <img src=x onerror=alert(5)> `b.toml");
    fs::write(&config, "[rotor]\ne = 3e-5\n").unwrap();
    let out = root.path().join("o");
    let o = bin()
        .args([
            "--speeds",
            "2000:2010:5",
            "--transient-revs",
            "20",
            "--record-revs",
            "20",
        ])
        .args([
            "--lyapunov-revs",
            "20",
            "--backend",
            "cpu",
            "--quiet",
            "--config",
        ])
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let md = fs::read_to_string(out.join("regimes.md")).unwrap();
    let line = md.lines().find(|l| l.starts_with("Command: ")).unwrap();
    let span = line.strip_prefix("Command: ").unwrap();
    let fence: String = span.chars().take_while(|c| *c == '`').collect();
    assert!(fence.len() >= 2, "{line}");
    let inner = span
        .strip_prefix(&fence)
        .and_then(|s| s.strip_suffix(&fence))
        .unwrap_or_else(|| panic!("not one code span: {line}"));
    assert!(!inner.contains(&fence), "the span closes early: {line}");
    assert!(inner.contains("onerror"), "{line}");
    for other in md.lines().filter(|l| !l.starts_with("Command: ")) {
        assert!(!other.contains("<img"), "{other}");
    }
    // shard.json, edited by hand: merge refuses it.
    let (a, b) = (root.path().join("s0"), root.path().join("s1"));
    assert!(shard(&a, 0, &[]).status.success());
    assert!(shard(&b, 1, &[]).status.success());
    let record = a.join(".gpusweep-parts/shard.json");
    let text = fs::read_to_string(&record).unwrap();
    assert!(text.contains("\"seal\""), "{text}");
    let edited = text.replacen("\"command\": [", "\"command\": [\"<script>x</script>\",", 1);
    assert_ne!(edited, text);
    fs::write(&record, edited).unwrap();
    let m = merge(&[a.clone(), b.clone()], &root.path().join("m"));
    assert!(!m.status.success());
    assert!(stderr(&m).contains("seal does not match"), "{}", stderr(&m));
    assert!(!root.path().join("m").exists());
}

/// Finding 8: a part copied from shard 1 into shard 0, or an edited `group` in key.json, was
/// accepted by --resume and failed only at merge, naming no folder. Both are refused by
/// --resume, naming the checkpoint.
#[test]
fn resume_refuses_another_shards_part_and_an_edited_key() {
    let root = tempfile::tempdir().unwrap();
    let (a, b) = (root.path().join("s0"), root.path().join("s1"));
    assert!(shard(&a, 0, &[]).status.success());
    assert!(shard(&b, 1, &[]).status.success());
    let theirs: Vec<PathBuf> = fs::read_dir(b.join(".gpusweep-parts"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().contains("part-"))
        .collect();
    assert!(!theirs.is_empty());
    for p in &theirs {
        fs::copy(p, a.join(".gpusweep-parts").join(p.file_name().unwrap())).unwrap();
    }
    let r = shard(&a, 0, &["--resume"]);
    let e = stderr(&r);
    assert!(!r.status.success(), "resumed with shard 1's parts");
    assert!(
        e.contains("not this shard's") && e.contains(&a.display().to_string()),
        "{e}"
    );
    let m = merge(&[a.clone(), b.clone()], &root.path().join("m"));
    assert!(
        stderr(&m).contains(&a.display().to_string()),
        "{}",
        stderr(&m)
    );
    // An edited group.
    let c = root.path().join("c");
    assert!(shard(&c, 0, &[]).status.success());
    let key = c.join(".gpusweep-parts/key.json");
    let text = fs::read_to_string(&key).unwrap();
    let edited = text.replacen("\"group\": 1", "\"group\": 2", 1);
    assert_ne!(edited, text, "{text}");
    fs::write(&key, edited).unwrap();
    let r = shard(&c, 0, &["--resume"]);
    assert!(!r.status.success(), "resumed with an edited group");
    assert!(stderr(&r).contains("units of"), "{}", stderr(&r));
}

/// Finding 11: a closed stderr panicked ("failed printing to stderr", exit 101), and messages
/// echoed a whole 100 kB argument and raw escape sequences.
#[test]
fn a_closed_stderr_is_no_panic_and_messages_are_cut_and_escaped() {
    use std::io::Read;
    use std::process::Stdio;
    let root = tempfile::tempdir().unwrap();
    // Progress and file lines on a stderr whose reader goes away after one byte.
    let out = root.path().join("o");
    let mut child = bin()
        .args([
            "--speeds",
            "2000:2004:1",
            "--transient-revs",
            "4",
            "--record-revs",
            "3",
        ])
        .args(["--no-analysis", "--backend", "cpu", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut one = [0u8; 1];
    child.stderr.take().unwrap().read_exact(&mut one).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0), "exit {status:?} with stderr closed");
    assert!(out.join("poincare.csv").is_file());
    // stdout closed early (`gpusweep preset | head -c1`).
    let mut child = bin().arg("preset").stdout(Stdio::piped()).spawn().unwrap();
    child.stdout.take().unwrap().read_exact(&mut one).unwrap();
    assert!(child.wait().unwrap().code() != Some(101));
    // A huge argument and an escape sequence.
    let huge = "1".repeat(100_000);
    let o = bin().args(["--speeds", &huge]).output().unwrap();
    assert!(!o.status.success());
    assert!(o.stderr.len() < 2000, "a {} byte message", o.stderr.len());
    let o = bin().args(["--speeds", "\u{1b}[31mred"]).output().unwrap();
    assert!(!o.status.success());
    assert!(!o.stderr.contains(&0x1b), "{}", stderr(&o));
    assert!(stderr(&o).contains("\\u{1b}"), "{}", stderr(&o));
}

/// Finding 7: a full disk freed again refused --resume, counting the checkpoint on disk twice.
/// A run on an 8 MB tmpfs is killed (strace) just before its poincare.csv takes its name: the
/// whole checkpoint and the table's temporary file are on the disk. The files still to write
/// fit in what is free (with the temporary file, which resume removes first); counted again
/// with the checkpoint, they did not, and --resume was refused.
#[test]
fn the_free_space_check_counts_only_what_is_still_to_be_written() {
    if !have_strace() {
        return;
    }
    let root = tempfile::tempdir().unwrap();
    let args = [
        "--speeds",
        "2000:2019:1",
        "--transient-revs",
        "4",
        "--record-revs",
        "600",
        "--no-analysis",
        "--backend",
        "cpu",
        "--chunk",
        "2",
        "--quiet",
    ];
    // Which rename gives poincare.csv its name.
    let log = root.path().join("calls.log");
    let traced = Command::new("strace")
        .args(["-f", "-qq", "-e", "trace=renameat,rename,renameat2", "-o"])
        .arg(&log)
        .arg(exe())
        .args(args)
        .arg("--out")
        .arg(root.path().join("probe"))
        .output()
        .unwrap();
    assert!(traced.status.success(), "{}", stderr(&traced));
    let text = fs::read_to_string(&log).unwrap();
    let k = 1 + text
        .lines()
        .position(|l| l.contains("/poincare.csv\""))
        .expect("poincare.csv is renamed into place");
    let Some(disk) = SmallDisk::mount(&root.path().join("disk"), "8m") else {
        return;
    };
    let out = disk.0.join("o");
    let killed = Command::new("strace")
        .args(["-f", "-qq", "-o", "/dev/null", "-e", "trace=renameat"])
        .arg("-e")
        .arg(format!("inject=renameat:signal=KILL:when={k}"))
        .arg(exe())
        .args(args)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!killed.status.success(), "the kill did not come");
    assert!(out.join(".gpusweep-parts/key.json").is_file() && !out.join("poincare.csv").exists());
    let r = bin()
        .args(args)
        .arg("--out")
        .arg(&out)
        .arg("--resume")
        .output()
        .unwrap();
    assert!(
        r.status.success(),
        "--resume with room to finish: {}",
        stderr(&r)
    );
    let reference = root.path().join("ref");
    assert!(
        bin()
            .args(args)
            .arg("--out")
            .arg(&reference)
            .output()
            .unwrap()
            .status
            .success()
    );
    assert_eq!(results(&out), results(&reference));
}

/// Finding 9 and the bad-input campaign: unphysical values, malformed options and files that
/// are no input at all. Every case is a clean refusal: exit 1 or 2 (never 0, never a panic's
/// 101), a `gpusweep: ` message of reasonable length naming the option or field, in under
/// 20 s, with no output folder made.
#[test]
fn bad_input_campaign_every_case_is_a_clean_refusal_before_any_file_is_touched() {
    let root = tempfile::tempdir().unwrap();
    let fifo = root.path().join("fifo");
    mkfifo(&fifo);
    let garbage = root.path().join("garbage.bin");
    fs::write(&garbage, [0xffu8, 0x00, 0xfe, 0x80, 0x0a, 0x1b]).unwrap();
    let big = root.path().join("big.toml");
    fs::write(&big, format!("# {}\n", "x".repeat(2 << 20))).unwrap();
    let a_file = root.path().join("a-file");
    fs::write(&a_file, "not a folder").unwrap();
    let header_only = root.path().join("header.csv");
    fs::write(&header_only, "x_p,y_p\n").unwrap();
    let ragged = root.path().join("ragged.csv");
    fs::write(&ragged, "x_p,y_p\n1e-6,2e-6\n1e-6\n").unwrap();
    let (f, g, h, r, dir) = (
        fifo.display().to_string(),
        garbage.display().to_string(),
        header_only.display().to_string(),
        ragged.display().to_string(),
        root.path().display().to_string(),
    );
    let mut cases: Vec<Vec<String>> = Vec::new();
    let mut add = |words: &[&str]| cases.push(words.iter().map(|w| w.to_string()).collect());
    // Each model value out of its range, as --param and (a subset) as a config file.
    let bad_values: &[(&str, &[&str])] = &[
        (
            "m_p",
            &[
                "-1", "0", "nan", "inf", "1e300", "1e-300", "1e308", "2e5", "abc",
            ],
        ),
        ("m_L", &["-1", "0", "nan", "1e300", "1e-300", "1e6"]),
        ("m_R", &["-1", "0", "inf", "1e300", "1e-300", "1e6"]),
        ("k", &["-1", "0", "nan", "inf", "1e300", "1e-300", "0.5"]),
        ("k_b", &["-1", "0", "nan", "inf", "1e300", "1e-300", "1e3"]),
        ("c_p", &["-1", "nan", "inf", "1e300", "2e9"]),
        ("c_b", &["-1", "nan", "inf", "1e300", "2e9"]),
        ("e", &["-1e-6", "nan", "inf", "1", "1e300"]),
        ("gamma", &["-1e-6", "0", "nan", "inf", "1", "1e-3", "1e300"]),
        ("R_o", &["-1", "0", "nan", "inf", "0.03", "1e300", "10"]),
        ("R_i", &["-1", "0", "nan", "0.07", "0.0639", "1e300"]),
        ("N_b", &["0", "-1", "1.5", "1e9", "nan"]),
        ("g", &["nan", "inf", "1e4", "-1e4"]),
        ("r_b", &["-1", "0", "nan", "2"]),
    ];
    let section = |k: &str| match k {
        "R_o" | "R_i" | "r_b" | "N_b" | "gamma" | "k_b" => "bearing",
        "g" => "environment",
        _ => "rotor",
    };
    let mut configs = Vec::new();
    for (key, values) in bad_values {
        for v in *values {
            if *key != "r_b" {
                let p = format!("{key}={v}");
                add(&["--param", &p]);
                add(&["map", "--speeds", "2000:2000:1", "--param", &p]);
            }
            if v.parse::<f64>().is_ok() {
                let path = root.path().join(format!("bad-{}.toml", configs.len()));
                // TOML: N_b a whole number as written; a float field's "1" written "1.0".
                let value = if (*key == "N_b" && v.parse::<i64>().is_ok())
                    || v.contains(['.', 'e', 'n', 'i'])
                {
                    v.to_string()
                } else {
                    format!("{v}.0")
                };
                fs::write(&path, format!("[{}]\n{key} = {value}\n", section(key))).unwrap();
                configs.push(path.display().to_string());
            }
        }
    }
    for c in &configs {
        add(&["--config", c]);
    }
    // Files that are no config.
    for c in [
        "/dev/zero",
        &f,
        &g,
        &dir,
        "/nonexistent/x.toml",
        &big.display().to_string(),
    ] {
        add(&["--config", c]);
        add(&["orbit", "--speed", "2000", "--config", c]);
    }
    for text in [
        "[rotor]\nm_p = \"heavy\"\n",
        "[rotor]\nunknown = 1.0\n",
        "[nowhere]\nm_p = 1.0\n",
        "rotor = 3\n",
        "[rotor]\nm_p = = 3\n",
        "[bearing]\nN_b = 8.5\n",
    ] {
        let path = root.path().join(format!("bad-{}.toml", configs.len()));
        fs::write(&path, text).unwrap();
        configs.push(path.display().to_string());
        add(&["--config", configs.last().unwrap()]);
    }
    // Speed grids.
    for s in [
        "",
        "1",
        "1:2",
        "2:1:1",
        "1:2:0",
        "1:2:-1",
        "nan:2:1",
        "1:inf:1",
        "-5:10:1",
        "0:10:1",
        "a:b:c",
        "1:2:1:3",
        "1:1e9:1e-9",
        "1e300:1e301:1e299",
        "2000:2000:nan",
        "  ",
    ] {
        add(&["--speeds", s]);
    }
    // Initial conditions.
    let fi = format!("file:{f}");
    let gi = format!("file:{g}");
    let hi = format!("file:{h}");
    let ri = format!("file:{r}");
    let di = format!("file:{dir}");
    for ics in [
        "grid:",
        "grid:x_p=1..2:0",
        "grid:q=0..1:2",
        "random:0:seed=1:box=x_p=0..1e-6",
        "random:5",
        "file:/nonexistent.csv",
        "file:/dev/zero",
        &fi,
        &gi,
        &hi,
        &ri,
        &di,
        "bogus:1",
        "grid:x_p=nan..1:2",
    ] {
        add(&["--ics", ics]);
    }
    for ic in [
        "1,2,3",
        "nan,0,0,0,0,0,0,0,0,0,0,0",
        "a,b",
        "1e400,0,0,0,0,0,0,0,0,0,0,0",
    ] {
        add(&["--ic", ic]);
    }
    // Run lengths, engines, options.
    for (opt, v) in [
        ("--steps-per-rev", "0"),
        ("--steps-per-rev", "-1"),
        ("--steps-per-rev", "1e9"),
        ("--transient-revs", "-1"),
        ("--transient-revs", "abc"),
        ("--record-revs", "0"),
        ("--lyapunov-revs", "15"),
        ("--lyapunov-revs", "0"),
        ("--lyapunov-max-revs", "-1"),
        ("--chunk", "0"),
        ("--shard", "2/2"),
        ("--shard", "0/0"),
        ("--shard", "a/b"),
        ("--shard", "1/0"),
        ("--format", "bogus"),
        ("--backend", "bogus"),
        ("--precision", "f16"),
        ("--method", "euler"),
        ("--rtol", "0"),
        ("--rtol", "-1"),
        ("--rtol", "nan"),
        ("--atol", "-1"),
        ("--devices", "x"),
        ("--dispatch-steps", "0"),
        ("--continuation", "sideways"),
        ("--diagram", "nowhere"),
        ("--param", "nonsense=1"),
        ("--param", "gamma"),
        ("--param", "gamma=1..2:0"),
        ("--param", "gamma=-1..2:3:log"),
    ] {
        add(&[opt, v]);
    }
    for w in ["NaN", "-1", "0", "inf", "abc"] {
        add(&[
            "--basin-speeds",
            w,
            "--basin-x",
            "x_p=-1e-5..1e-5:3",
            "--basin-y",
            "y_p=-1e-5..1e-5:3",
        ]);
    }
    for (speed, x, y) in [
        ("nan", "x_p=-1e-5..1e-5:3", "y_p=-1e-5..1e-5:3"),
        ("-1", "x_p=-1e-5..1e-5:3", "y_p=-1e-5..1e-5:3"),
        ("2000", "x_p=-1e-5..1e-5:3", "x_p=-1e-5..1e-5:3"),
        ("2000", "x_p=-1e-5..1e-5:0", "y_p=-1e-5..1e-5:3"),
        ("2000", "q=0..1:3", "y_p=-1e-5..1e-5:3"),
    ] {
        add(&["basin", "--speed", speed, "--x", x, "--y", y]);
    }
    for speed in ["0", "-1", "nan", "inf", "abc"] {
        add(&["orbit", "--speed", speed]);
    }
    add(&["merge"]);
    add(&["merge", &dir]);
    add(&["merge", "/nonexistent"]);
    add(&["--out-of-nowhere"]);
    let total = cases.len();
    assert!(total >= 200, "only {total} cases");
    let out = root.path().join("out");
    let mut clean = 0;
    for case in &cases {
        let mut c = bin();
        let sub = matches!(case[0].as_str(), "map" | "orbit" | "basin" | "merge");
        if !sub && !case.iter().any(|w| w == "--speeds") {
            c.args(["--speeds", "2000:2000:1"]);
        }
        c.args(case)
            .args(["--backend", "cpu", "--quiet", "--out"])
            .arg(&out);
        if case[0] == "merge" {
            c = bin();
            c.args(case).args(["--out"]).arg(&out);
        }
        let o = within(c, 20).unwrap_or_else(|| panic!("{case:?} hung"));
        let e = stderr(&o);
        assert!(
            matches!(o.status.code(), Some(1 | 2)),
            "{case:?}: exit {:?}: {e}",
            o.status.code()
        );
        assert!(
            e.starts_with("gpusweep: ") && !e.contains("panicked"),
            "{case:?}: {e}"
        );
        assert!(e.len() < 4096, "{case:?}: a {} byte message", e.len());
        assert!(!out.exists(), "{case:?} made the output folder: {e}");
        clean += 1;
    }
    eprintln!("bad-input campaign: {clean} of {total} cases refused cleanly");
    // The output folder given as a file, and a file inside /proc: refused, the file untouched.
    for o in [a_file.clone(), PathBuf::from("/proc/self/nothere")] {
        let r = bin().args(TINY).arg("--out").arg(&o).output().unwrap();
        assert_eq!(r.status.code(), Some(1), "{}", stderr(&r));
    }
    assert_eq!(fs::read_to_string(&a_file).unwrap(), "not a folder");
}

/// The checkpoint's bytes when the run first unlinks a file (strace kills it there): the
/// checkpoint's first part, once the files are written, so its largest size.
fn checkpoint_at_removal(args: &[&str], out: &Path) -> u64 {
    let _ = Command::new("strace")
        .args([
            "-f",
            "-qq",
            "-o",
            "/dev/null",
            "-e",
            "trace=unlink,unlinkat",
        ])
        .args(["-e", "inject=unlink,unlinkat:signal=KILL:when=1"])
        .arg(exe())
        .args(args)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .output()
        .unwrap();
    fs::read_dir(out.join(".gpusweep-parts"))
        .map(|d| d.map(|e| e.unwrap().metadata().unwrap().len()).sum())
        .unwrap_or(0)
}

/// Review 2, finding 10: every command's estimate is within 1.3× of what it uses — a map's and
/// a basin's output (a map's was 2.2–5.7× low), their memory and checkpoint, and `orbit`'s,
/// which printed none. (benches/estimates.py prints the same figures for more shapes.)
#[test]
fn every_command_s_estimate_is_within_1_3_times_of_what_it_uses() {
    if !have_time() {
        return;
    }
    let root = tempfile::tempdir().unwrap();
    let within = |what: &str, est: u64, got: u64| {
        let ratio = est as f64 / got as f64;
        println!("{what}: estimate {est} B, measured {got} B, ratio {ratio:.3}");
        assert!(
            (1.0 / 1.3..=1.3).contains(&ratio),
            "{what}: {est} B estimated, {got} B measured"
        );
    };
    let shapes: [(&str, &[&str]); 3] = [
        (
            "map",
            &[
                "map",
                "--speeds",
                "2000:2100:10",
                "--param",
                "gamma=5e-6..8e-6:4",
                "--backend",
                "cpu",
            ],
        ),
        (
            "basin",
            &[
                "basin",
                "--speed",
                "2407.5",
                "--x",
                "x_p=-60e-6..60e-6:12",
                "--y",
                "y_p=-60e-6..60e-6:12",
                "--backend",
                "cpu",
            ],
        ),
        ("orbit", &["orbit", "--speed", "2000", "--dense-revs", "32"]),
    ];
    for (k, (what, args)) in shapes.iter().enumerate() {
        let out = root.path().join(format!("s{k}"));
        let (ok, e, peak) = run_measured(args, &out);
        assert!(ok, "{what}: {e}");
        within(&format!("{what} memory"), estimated(&e, "memory"), peak);
        within(
            &format!("{what} output"),
            estimated(&e, "output"),
            written(&out),
        );
        if *what != "orbit" && have_strace() {
            let out = root.path().join(format!("k{k}"));
            within(
                &format!("{what} checkpoint"),
                estimated(&e, "checkpoint"),
                checkpoint_at_removal(args, &out),
            );
        }
    }
}
