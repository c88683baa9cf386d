//! Long and large runs end to end through the binary: shards merged into exactly the files of
//! one run (sweep, map, basin), a run killed with SIGKILL and resumed into identical files,
//! SIGTERM stopping a sweep and a basin (inside or between chunks), two devices equal to one,
//! Parquet tables equal to the CSV ones, resume and merge refusing another run's parts by the
//! field that differs, and a GPU fault that keeps the checkpoint for `--resume --backend cpu`.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const PARTS: &str = ".gpusweep-parts";

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_gpusweep"));
    c.env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("GPUSWEEP_FAULT");
    c
}

fn run(args: &[&str], out: &Path) -> Output {
    bin()
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("binary runs")
}

fn ok(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "gpusweep failed: {err}");
    err
}

fn failed(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "gpusweep should have failed: {err}");
    err
}

/// The visible files of `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.starts_with('.'))
        .collect();
    v.sort();
    v
}

/// A JSON record without what differs between runs of the same results: timing, the command
/// line, the shards and backends that computed it, why the backend was chosen, and the GPU's
/// counters.
fn without_timing(path: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let o = v.as_object_mut().unwrap();
    for k in [
        "wall_time_s",
        "phases",
        "device_busy_share",
        "command",
        "shards",
        "computed_by",
    ] {
        o.remove(k);
    }
    if let Some(b) = o.get_mut("backend").and_then(|b| b.as_object_mut()) {
        for k in [
            "device_busy_s",
            "kernel_runs",
            "dispatches",
            "buffers_created",
            "buffers_reused",
            "reason",
        ] {
            b.remove(k);
        }
    }
    v
}

/// Every file of `a` equals `b`'s, byte for byte (JSON records: but for timing fields).
fn same_files(a: &Path, b: &Path) {
    let (na, nb) = (names(a), names(b));
    assert_eq!(
        na,
        nb,
        "different files in {} and {}",
        a.display(),
        b.display()
    );
    assert!(na.len() >= 2, "nothing written in {}: {na:?}", a.display());
    for n in &na {
        if n.ends_with(".json") {
            assert_eq!(
                without_timing(&a.join(n)),
                without_timing(&b.join(n)),
                "{n} differs beyond its timing fields"
            );
        } else {
            assert!(
                std::fs::read(a.join(n)).unwrap() == std::fs::read(b.join(n)).unwrap(),
                "{n} differs between {} and {}",
                a.display(),
                b.display()
            );
        }
    }
}

// 13 speeds × 2 eccentricities × 2 ICs, analysed: every table, the waterfall and the plots.
const SWEEP: &[&str] = &[
    "--speeds",
    "2000:2060:5",
    "--param",
    "e=2e-6,4e-6",
    "--ics",
    "random:2:seed=3:box=x_p=-2e-5..2e-5",
    "--transient-revs",
    "60",
    "--record-revs",
    "30",
    "--lyapunov-revs",
    "20",
    "--lyapunov-max-revs",
    "20",
    "--backend",
    "cpu",
    "--quiet",
];

#[test]
fn sharded_sweep_merges_into_the_files_of_one_run() {
    let t = tempfile::tempdir().unwrap();
    let whole = t.path().join("whole");
    ok(&run(SWEEP, &whole));
    let shard = |i: usize| t.path().join(format!("s{i}"));
    ok(&run(&[SWEEP, &["--shard", "0/3"]].concat(), &shard(0)));
    // Shard 1 as a Slurm array task (ids from 6): the shard comes from the environment.
    let o = bin()
        .args(SWEEP)
        .arg("--out")
        .arg(shard(1))
        .env("SLURM_ARRAY_TASK_ID", "7")
        .env("SLURM_ARRAY_TASK_MIN", "6")
        .env("SLURM_ARRAY_TASK_COUNT", "3")
        .output()
        .unwrap();
    ok(&o);
    ok(&run(
        &[SWEEP, &["--shard", "2/3", "--chunk", "3"]].concat(),
        &shard(2),
    ));
    // A shard folder holds only its checkpoint: the files are merge's to write.
    assert!(names(&shard(1)).is_empty(), "{:?}", names(&shard(1)));
    let merged = t.path().join("merged");
    let o = bin()
        .arg("merge")
        .args([shard(2), shard(0), shard(1)])
        .arg("--out")
        .arg(&merged)
        .arg("--quiet")
        .output()
        .unwrap();
    ok(&o);
    same_files(&whole, &merged);
    let run_json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("run.json")).unwrap()).unwrap();
    let shards = run_json["shards"].as_array().unwrap();
    assert_eq!(
        shards
            .iter()
            .map(|s| s["shard"]["index"].as_u64().unwrap())
            .collect::<Vec<_>>(),
        vec![0, 1, 2]
    );

    // Refusals name what is wrong.
    let m2 = t.path().join("m2");
    let e = failed(
        &bin()
            .arg("merge")
            .args([shard(0), shard(2)])
            .arg("--out")
            .arg(&m2)
            .output()
            .unwrap(),
    );
    assert!(e.contains("1/3 missing"), "{e}");
    let e = failed(
        &bin()
            .arg("merge")
            .args([shard(0), shard(1), shard(1)])
            .arg("--out")
            .arg(&m2)
            .output()
            .unwrap(),
    );
    assert!(e.contains("given twice"), "{e}");
    let other = t.path().join("other");
    let changed: Vec<&str> = SWEEP
        .iter()
        .map(|a| if *a == "30" { "31" } else { a })
        .collect();
    ok(&run(&[&changed[..], &["--shard", "2/3"]].concat(), &other));
    let e = failed(
        &bin()
            .arg("merge")
            .args([shard(0), shard(1), other.clone()])
            .arg("--out")
            .arg(&m2)
            .output()
            .unwrap(),
    );
    assert!(
        e.contains("different runs") && e.contains("schedule.record_revs"),
        "{e}"
    );
    let e = failed(
        &bin()
            .arg("merge")
            .args([whole.clone()])
            .arg("--out")
            .arg(&m2)
            .output()
            .unwrap(),
    );
    assert!(e.contains("holds no shard"), "{e}");
    // Never into a shard's own folder, even with --force (it would delete the parts it reads).
    let e = failed(
        &bin()
            .arg("merge")
            .args([shard(0), shard(1), shard(2)])
            .arg("--force")
            .arg("--out")
            .arg(shard(1))
            .output()
            .unwrap(),
    );
    assert!(e.contains("inside the shard folder"), "{e}");
    assert!(shard(1).join(PARTS).join("key.json").exists());
}

#[test]
fn sharded_map_and_basin_merge_into_the_files_of_one_run() {
    let t = tempfile::tempdir().unwrap();
    let map: &[&str] = &[
        "map",
        "--speeds",
        "2000:2040:10",
        "--param",
        "gamma=5e-6,1e-5,2e-5",
        "--transient-revs",
        "60",
        "--record-revs",
        "30",
        "--lyapunov-revs",
        "20",
        "--backend",
        "cpu",
        "--quiet",
    ];
    let basin: &[&str] = &[
        "basin",
        "--speed",
        "2400",
        "--x",
        "x_p=-4e-5..4e-5:6",
        "--y",
        "y_p=-4e-5..4e-5:5",
        "--transient-revs",
        "60",
        "--record-revs",
        "16",
        "--lyapunov-revs",
        "20",
        "--backend",
        "cpu",
        "--quiet",
    ];
    // A basin's points stop early against the attractors their own chunk confirmed, so its
    // whole run takes the shards' chunks (5 points, and each shard of 10 starts one).
    for (name, args, n, chunk) in [("map", map, 4, "2"), ("basin", basin, 3, "5")] {
        let whole = t.path().join(format!("{name}-whole"));
        let same_chunks = [args, &["--chunk", chunk]].concat();
        ok(&run(
            if name == "basin" { &same_chunks } else { args },
            &whole,
        ));
        let mut shards: Vec<PathBuf> = Vec::new();
        for i in 0..n {
            let s = t.path().join(format!("{name}-s{i}"));
            ok(&run(
                &[args, &["--shard", &format!("{i}/{n}"), "--chunk", chunk]].concat(),
                &s,
            ));
            shards.push(s);
        }
        let merged = t.path().join(format!("{name}-merged"));
        ok(&bin()
            .arg("merge")
            .args(shards.iter().rev())
            .arg("--out")
            .arg(&merged)
            .arg("--quiet")
            .output()
            .unwrap());
        same_files(&whole, &merged);
    }
}

// 41 speeds in chunks of 2: long enough to be killed between chunks.
const LONG: &[&str] = &[
    "--speeds",
    "2000:2200:5",
    "--transient-revs",
    "150",
    "--record-revs",
    "40",
    "--lyapunov-revs",
    "20",
    "--lyapunov-max-revs",
    "20",
    "--backend",
    "cpu",
    "--quiet",
];

/// Starts `args` into `out` and waits until its checkpoint holds at least `parts` parts.
fn start_until_parts(args: &[&str], out: &Path, parts: usize) -> std::process::Child {
    let mut child = bin()
        .args(args)
        .arg("--out")
        .arg(out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        let n = std::fs::read_dir(out.join(PARTS))
            .map(|d| {
                d.filter(|e| {
                    e.as_ref()
                        .unwrap()
                        .file_name()
                        .to_string_lossy()
                        .ends_with(".mp")
                })
                .count()
            })
            .unwrap_or(0);
        if n >= parts {
            return child;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before {parts} parts were written: make it longer"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no checkpoint parts after 120 s"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn killed_run_resumes_into_the_files_of_an_uninterrupted_one() {
    let t = tempfile::tempdir().unwrap();
    let whole = t.path().join("whole");
    ok(&run(LONG, &whole));
    let cut = t.path().join("cut");
    let args = [LONG, &["--chunk", "2"]].concat();
    let mut child = start_until_parts(&args, &cut, 3);
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(
        !cut.join("run.json").exists() && !cut.join("poincare.csv").exists(),
        "a killed run left final files"
    );
    // The same command again is refused (the folder holds a checkpoint), naming --resume.
    let e = failed(&run(&args, &cut));
    assert!(e.contains("--resume"), "{e}");
    // Resumed with another chunk size: the parts do not depend on it.
    let err = ok(&bin()
        .args([LONG, &["--chunk", "3", "--resume"]].concat())
        .arg("--out")
        .arg(&cut)
        .env_remove("X")
        .output()
        .unwrap());
    assert!(
        !cut.join(PARTS).exists(),
        "the checkpoint outlived the finished run"
    );
    let _ = err;
    same_files(&whole, &cut);
    // Nothing left to resume.
    let e = failed(&run(&[LONG, &["--resume"]].concat(), &cut));
    assert!(e.contains("no checkpoint"), "{e}");
}

#[test]
fn sigterm_stops_the_run_and_says_how_to_resume() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("o");
    let args = [LONG, &["--chunk", "2"]].concat();
    let child = start_until_parts(&args, &out, 2);
    let pid = child.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-TERM", &pid])
            .status()
            .unwrap()
            .success()
    );
    let o = child.wait_with_output().unwrap();
    let e = failed(&o);
    assert!(
        e.contains("stopped by SIGTERM") && e.contains("--resume"),
        "{e}"
    );
    assert!(
        !out.join("run.json").exists(),
        "a stopped run wrote its final files"
    );
    let left: Vec<String> = std::fs::read_dir(out.join(PARTS))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        left.iter().all(|n| !n.ends_with(".partial")),
        "half-written part files left: {left:?}"
    );
    // Every part with an analysis has its samples: the checkpoint is consistent.
    for n in left.iter().filter(|n| n.ends_with(".mp")) {
        assert!(
            left.contains(&n.replace(".mp", ".samples")),
            "{n} without its samples"
        );
    }
    // Settings that change results are refused on resume, naming the field; then the same
    // command finishes.
    for (changed, field) in [
        (&["--record-revs", "41"][..], "schedule.record_revs"),
        (&["--method", "adaptive"][..], "method"),
        (&["--precision", "f32"][..], "precision"),
        (&["--param", "e=3e-6"][..], "parameters"),
        (
            &["--ic", "1e-6,0,0,0,0,0,0,0,0,0,0,0"][..],
            "initial_conditions",
        ),
    ] {
        let mut a: Vec<&str> = LONG
            .iter()
            .copied()
            .filter(|x| !(changed[0] == "--record-revs" && (*x == "--record-revs" || *x == "40")))
            .collect();
        a.extend(changed);
        a.push("--resume");
        let e = failed(&run(&a, &out));
        assert!(
            e.contains(field) && e.contains("changed"),
            "{changed:?}: {e}"
        );
    }
    ok(&run(&[LONG, &["--resume"]].concat(), &out));
    let whole = t.path().join("whole");
    ok(&run(LONG, &whole));
    same_files(&whole, &out);
}

#[test]
fn gpu_fault_keeps_the_checkpoint_and_the_cpu_finishes_the_run() {
    if !common::have_adapter("the GPU fault test") {
        return;
    }
    let t = tempfile::tempdir().unwrap();
    let args: &[&str] = &[
        "--speeds",
        "2000:2060:5",
        "--transient-revs",
        "60",
        // No instance continues to settle: the injected fault counts the kernel runs of the
        // chunks themselves.
        "--max-transient-revs",
        "60",
        "--record-revs",
        "20",
        "--lyapunov-revs",
        "20",
        "--lyapunov-max-revs",
        "20",
        "--precision",
        "f32",
        "--chunk",
        "3",
        "--quiet",
    ];
    for (fault, kept) in [("device-lost:3", 6u64), ("map-error:4", 0)] {
        let out = t.path().join(fault.replace(':', "-"));
        let o = bin()
            .args(args)
            .args(["--backend", "gpu"])
            .arg("--out")
            .arg(&out)
            .env("GPUSWEEP_FAULT", fault)
            .output()
            .unwrap();
        let e = failed(&o);
        assert!(
            e.contains("injected by GPUSWEEP_FAULT")
                && e.contains("--backend cpu")
                && e.contains("--resume"),
            "{e}"
        );
        assert!(
            e.contains(&format!("{kept} of 13 instances are kept")),
            "{e}"
        );
        assert!(
            out.join(PARTS).join("key.json").exists(),
            "the failure deleted the checkpoint"
        );
        ok(&bin()
            .args(args)
            .args(["--backend", "cpu", "--resume"])
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap());
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
        assert_eq!(r["instances"], 13);
        assert_eq!(r["backend"]["kind"], "cpu");
        let by = r["computed_by"].as_array().cloned().unwrap_or_default();
        if kept > 0 {
            assert_eq!(by.len(), 2, "both backends recorded: {by:?}");
            assert!(
                by[0]["backend"].as_str().unwrap().starts_with("gpu") && by[0]["instances"] == kept,
                "{by:?}"
            );
        } else {
            assert!(by.is_empty(), "{by:?}");
        }
    }
}

#[test]
fn two_devices_on_one_adapter_give_the_files_of_one_device() {
    let t = tempfile::tempdir().unwrap();
    let args: &[&str] = &[
        "--speeds",
        "2000:2060:5",
        "--ics",
        "random:2:seed=5:box=x_p=-2e-5..2e-5",
        "--transient-revs",
        "60",
        "--record-revs",
        "20",
        "--lyapunov-revs",
        "20",
        "--lyapunov-max-revs",
        "20",
        "--precision",
        "f32",
        "--chunk",
        "4",
        "--backend",
        "gpu",
        "--quiet",
    ];
    if !common::have_adapter("the two-device test") {
        return;
    }
    let one = t.path().join("one");
    ok(&run(args, &one));
    // Adapter 0 opened twice: two wgpu devices, each on its own thread, sharing the chunks.
    let two = t.path().join("two");
    ok(&run(&[args, &["--devices", "0,0"]].concat(), &two));
    same_files(&one, &two);
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(two.join("run.json")).unwrap()).unwrap();
    let by = r["computed_by"].as_array().unwrap();
    assert_eq!(by.len(), 2, "{by:?}");
    assert_eq!(
        by.iter()
            .map(|b| b["instances"].as_u64().unwrap())
            .sum::<u64>(),
        26
    );
    assert!(
        by.iter().all(|b| b["instances"].as_u64().unwrap() > 0),
        "a device computed nothing: {by:?}"
    );
    let e = failed(&run(
        &[args, &["--devices", "9"]].concat(),
        &t.path().join("bad"),
    ));
    assert!(
        e.contains("--devices") && e.contains("adapter 9 does not exist"),
        "{e}"
    );
}

/// Every row of a Parquet file as its fields.
fn parquet_rows(path: &Path) -> (Vec<String>, Vec<Vec<parquet::record::Field>>) {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    let r = SerializedFileReader::new(std::fs::File::open(path).unwrap()).unwrap();
    let names = r
        .metadata()
        .file_metadata()
        .schema_descr()
        .columns()
        .iter()
        .map(|c| c.name().to_string())
        .collect();
    let rows = r
        .get_row_iter(None)
        .unwrap()
        .map(|row| {
            row.unwrap()
                .get_column_iter()
                .map(|(_, f)| f.clone())
                .collect()
        })
        .collect();
    (names, rows)
}

/// The Parquet table `pq` holds `csv`'s columns and, field by field, its values: the same
/// number (f32 for an f32 run's states, else f64, bit for bit), integer, flag or text, and a
/// null where the CSV field is empty.
fn same_table(csv: &Path, pq: &Path) {
    use parquet::record::Field;
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let (names, rows) = parquet_rows(pq);
    assert_eq!(
        header,
        names,
        "{} and {} have different columns",
        csv.display(),
        pq.display()
    );
    let csv_rows: Vec<&str> = lines.collect();
    assert_eq!(csv_rows.len(), rows.len(), "row counts of {}", pq.display());
    for (k, (line, row)) in csv_rows.iter().zip(&rows).enumerate() {
        for ((field, value), name) in line.split(',').zip(row).zip(&header) {
            let same = match value {
                Field::Null => field.is_empty(),
                Field::Long(v) => field.parse::<i64>() == Ok(*v),
                Field::Double(v) => field.parse::<f64>().map(f64::to_bits) == Ok(v.to_bits()),
                Field::Float(v) => field.parse::<f32>().map(f32::to_bits) == Ok(v.to_bits()),
                Field::Bool(v) => field == v.to_string(),
                Field::Str(v) => field == v,
                other => panic!("unexpected Parquet field {other:?} in {name}"),
            };
            assert!(
                same,
                "{} row {k} column {name}: CSV `{field}`, Parquet {value:?}",
                pq.display()
            );
        }
    }
}

#[test]
fn parquet_tables_hold_the_values_of_the_csv_tables() {
    let t = tempfile::tempdir().unwrap();
    for precision in ["f64", "f32"] {
        let args = [SWEEP, &["--precision", precision]].concat();
        let (csv, pq) = (
            t.path().join(format!("csv-{precision}")),
            t.path().join(format!("pq-{precision}")),
        );
        ok(&run(&[&args[..], &["--format", "csv"]].concat(), &csv));
        ok(&run(&[&args[..], &["--format", "parquet"]].concat(), &pq));
        for table in ["poincare", "summary"] {
            same_table(
                &csv.join(format!("{table}.csv")),
                &pq.join(format!("{table}.parquet")),
            );
        }
        // Every other file is the CSV run's.
        for n in names(&csv).iter().filter(|n| {
            !n.starts_with("poincare")
                && !n.starts_with("summary")
                && *n != "run.json"
                && *n != "index.html"
        }) {
            assert!(
                std::fs::read(csv.join(n)).unwrap() == std::fs::read(pq.join(n)).unwrap(),
                "{n} differs with --format parquet"
            );
        }
    }
    // A map's table, and a merge that writes Parquet from shards.
    let map: &[&str] = &[
        "map",
        "--speeds",
        "2000:2030:10",
        "--param",
        "gamma=5e-6,1e-5",
        "--transient-revs",
        "60",
        "--record-revs",
        "30",
        "--lyapunov-revs",
        "20",
        "--backend",
        "cpu",
        "--quiet",
    ];
    let (mc, mp) = (t.path().join("map-csv"), t.path().join("map-pq"));
    ok(&run(map, &mc));
    ok(&run(&[map, &["--format", "parquet"]].concat(), &mp));
    same_table(&mc.join("map.csv"), &mp.join("map.parquet"));
    let shards: Vec<PathBuf> = (0..2).map(|i| t.path().join(format!("pq-s{i}"))).collect();
    for (i, s) in shards.iter().enumerate() {
        ok(&run(&[SWEEP, &["--shard", &format!("{i}/2")]].concat(), s));
    }
    let merged = t.path().join("pq-merged");
    ok(&bin()
        .arg("merge")
        .args(&shards)
        .args(["--format", "parquet", "--quiet", "--out"])
        .arg(&merged)
        .output()
        .unwrap());
    same_table(
        &t.path().join("csv-f64").join("poincare.csv"),
        &merged.join("poincare.parquet"),
    );
    same_table(
        &t.path().join("csv-f64").join("summary.csv"),
        &merged.join("summary.parquet"),
    );
}

#[test]
fn a_stopped_basin_resumes_into_the_files_of_an_uninterrupted_one() {
    let t = tempfile::tempdir().unwrap();
    let basin: &[&str] = &[
        "basin",
        "--speed",
        "2400",
        "--x",
        "x_p=-4e-5..4e-5:8",
        "--y",
        "y_p=-4e-5..4e-5:4",
        "--transient-revs",
        "150",
        "--record-revs",
        "16",
        "--lyapunov-revs",
        "20",
        "--backend",
        "cpu",
        "--quiet",
    ];
    // Chunks of 8 in both runs: a basin's points stop early against the attractors their own
    // chunk confirmed, and 8 points leave room for that (the whole run shows it did).
    let basin: &[&str] = &[basin, &["--chunk", "8"]].concat();
    let whole = t.path().join("whole");
    ok(&run(basin, &whole));
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(whole.join("basin.json")).unwrap()).unwrap();
    assert!(
        rec["early_stop"]["points_stopped"].as_u64().unwrap() > 0,
        "{}",
        rec["early_stop"]
    );
    let cut = t.path().join("cut");
    let child = start_until_parts(basin, &cut, 2);
    assert!(
        Command::new("kill")
            .args(["-TERM", &child.id().to_string()])
            .status()
            .unwrap()
            .success()
    );
    let e = failed(&child.wait_with_output().unwrap());
    assert!(
        e.contains("stopped by SIGTERM") && e.contains("--resume"),
        "{e}"
    );
    assert!(
        !cut.join("basin.json").exists(),
        "a stopped basin wrote its final files"
    );
    ok(&run(&[basin, &["--resume"]].concat(), &cut));
    same_files(&whole, &cut);
}
