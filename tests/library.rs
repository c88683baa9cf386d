//! The library as a caller other than the binary uses it (the Python module): a command line
//! parsed into a spec, the samples kept in memory equal to poincare.csv, a Watch that sees the
//! run's progress, and a stop asked for in-process that keeps the checkpoint, then forgotten so
//! that the resumed run completes. One test: the stop request is process-wide, and a second
//! test running beside it would be stopped too.

use gpusweep::cli::args::{Cli, Request};
use gpusweep::commands::progress::{Watch, watch_this_thread};
use gpusweep::commands::spec::SweepSpec;
use gpusweep::commands::stop;
use gpusweep::commands::sweep::run_sweep;
use gpusweep::error::Error;
use gpusweep::model::config::Config;
use std::path::Path;
use std::sync::Arc;

fn sweep_request(args: &[&str]) -> (Config, SweepSpec, Vec<String>) {
    let argv: Vec<String> = ["gpusweep"]
        .iter()
        .chain(args)
        .map(|s| s.to_string())
        .collect();
    let cli = Cli::try_parse_from_with_defaults(&argv).expect("the command line parses");
    match cli.request().expect("the request is valid") {
        Request::Sweep(cfg, spec) => (cfg, spec, argv),
        other => panic!("not a sweep: {other:?}"),
    }
}

/// poincare.csv's rows as the numbers their text reads back to.
fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

/// 4 speeds × 2 clearances × 2 ICs, 20 + 6 revolutions each, on the CPU, samples only.
const SMALL: [&str; 16] = [
    "--speeds",
    "2000:2060:20",
    "--param",
    "gamma=1e-5,3e-5",
    "--ics",
    "grid:x_p=-1e-5..1e-5:2",
    "--backend",
    "cpu",
    "--transient-revs",
    "20",
    "--record-revs",
    "6",
    "--no-analysis",
    "--quiet",
    "--out",
    "",
];

/// SMALL into `out`, with `extra`.
fn small(out: &Path, extra: &[&str]) -> (Config, SweepSpec, Vec<String>) {
    let mut a = SMALL.to_vec();
    let folder = out.to_str().unwrap();
    *a.last_mut().unwrap() = folder;
    a.extend(extra);
    sweep_request(&a)
}

#[test]
fn a_library_caller_keeps_the_samples_sees_progress_and_stops_a_run() {
    let dir = tempfile::tempdir().unwrap();
    for precision in ["f64", "f32"] {
        let out = dir.path().join(precision);
        let (cfg, mut spec, argv) = small(&out, &["--precision", precision]);
        spec.keep_samples = true;
        let watch = Arc::new(Watch::default());
        watch_this_thread(watch.clone());
        let outcome = run_sweep(&cfg, &spec, argv).expect("the sweep runs");
        let kept = outcome.samples.expect("kept samples");
        let seen = watch.seen().expect("the watch saw the pass");
        assert_eq!(seen.done, seen.total, "{seen:?}");
        // 16 instances × 25 revolutions: the last of 6 samples is taken 20 + 5 revolutions in.
        assert_eq!(seen.total, 4 * 2 * 2 * 25, "instances × revolutions");

        let (header, rows) = csv_rows(&out.join("poincare.csv"));
        assert_eq!(header[2], "gamma_m", "{header:?}");
        assert_eq!(rows.len(), 4 * 2 * 2 * 6);
        assert_eq!(kept.rows(), rows.len());
        for (i, row) in rows.iter().enumerate() {
            let mut want = vec![kept.omega[i], kept.ic[i] as f64, kept.params[0][i]];
            want.extend([kept.n[i] as f64, kept.t[i]]);
            want.extend(kept.state.iter().map(|c| c[i]));
            for (k, (got, want)) in row.iter().zip(&want).enumerate() {
                // The CSV holds an f32 run's values as f32 text: read back in f32, they are
                // the kept values exactly; the rest (and an f64 run's) read back in f64.
                let f32_state = precision == "f32" && k >= 5;
                let equal = if f32_state {
                    *got as f32 == *want as f32 && *want == (*want as f32) as f64
                } else {
                    got == want
                };
                assert!(
                    equal,
                    "row {i} column {}: {got} in the CSV, {want} kept",
                    header[k]
                );
            }
        }
    }

    // A stop asked for before the run stops it at its first chunk boundary, with the checkpoint
    // kept and the resume command named; once reset, the same run resumed completes and writes
    // the files an uninterrupted run writes.
    let whole = dir.path().join("f64");
    let out = dir.path().join("stopped");
    let args = |extra: &[&str]| {
        let mut a = vec!["--precision", "f64", "--chunk", "4"];
        a.extend(extra);
        small(&out, &a)
    };
    let (cfg, spec, argv) = args(&[]);
    stop::request("a test's request");
    let Err(err) = run_sweep(&cfg, &spec, argv) else {
        panic!("a run asked to stop completed");
    };
    let msg = err.to_string();
    assert!(matches!(err, Error::Stopped(_)), "{msg}");
    assert!(msg.contains("stopped by a test's request"), "{msg}");
    assert!(msg.contains("--resume"), "{msg}");
    assert!(
        !out.join("poincare.csv").exists(),
        "no sample file from a stopped run"
    );
    stop::reset();
    assert_eq!(stop::requested(), None);
    let (cfg, spec, argv) = args(&["--resume"]);
    run_sweep(&cfg, &spec, argv).expect("the resumed run completes");
    assert_eq!(
        std::fs::read(out.join("poincare.csv")).unwrap(),
        std::fs::read(whole.join("poincare.csv")).unwrap(),
        "stopped, reset and resumed: the samples of a run never stopped"
    );

    // A folder is claimed for as long as the thread whose run claimed it: a later run in the
    // same process, on a thread of its own as the Python module runs each, of other settings
    // into that folder is refused as another process's would be.
    let shared = dir.path().join("claimed");
    let on_thread = |record_revs: &'static str| {
        let (cfg, spec, argv) = sweep_request(&[
            "--speeds",
            "2000:2000:1",
            "--backend",
            "cpu",
            "--transient-revs",
            "20",
            "--record-revs",
            record_revs,
            "--no-analysis",
            "--quiet",
            "--out",
            shared.to_str().unwrap(),
        ]);
        std::thread::spawn(move || run_sweep(&cfg, &spec, argv).err().map(|e| e.to_string()))
            .join()
            .unwrap()
    };
    assert_eq!(on_thread("4"), None);
    let refused = on_thread("5").expect("another run's folder is refused");
    assert!(refused.contains("holds another run's files"), "{refused}");
}
