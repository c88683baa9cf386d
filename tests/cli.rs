//! The command line end to end: a small sweep's files, and every kind of bad input refused with
//! a message naming it and no output file left behind.

use gpusweep::report::names::MANIFEST;
use std::path::Path;
use std::process::Command;

fn gpusweep(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_gpusweep"))
        .args(args)
        .output()
        .expect("binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The files of `dir` a user sees: not the hidden manifest of what the run wrote.
fn files_in(dir: &Path) -> Vec<String> {
    match std::fs::read_dir(dir) {
        Ok(rd) => rd
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n != MANIFEST)
            .collect(),
        Err(_) => vec![],
    }
}

#[test]
fn small_sweep_writes_complete_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let (ok, err) = gpusweep(&[
        "--speeds",
        "2000:2010:5",
        "--transient-revs",
        "10",
        "--record-revs",
        "4",
        "--lyapunov-revs",
        "20",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let mut names = files_in(&out);
    names.sort();
    assert_eq!(
        names,
        [
            "attractors.csv",
            "bifurcation.png",
            "bifurcation.svg",
            "double_sections.png",
            "double_sections.svg",
            "index.html",
            "poincare.csv",
            "regimes.csv",
            "regimes.md",
            "run.json",
            "summary.csv",
            "waterfall.csv",
            "waterfall.png",
            "waterfall.svg"
        ]
    );
    // Browser-free check of the report: every src/href names a file that exists beside it.
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    let mut refs = 0;
    for attr in ["src=\"", "href=\""] {
        for part in html.split(attr).skip(1) {
            let target = &part[..part.find('"').unwrap()];
            assert!(
                !target.contains("://") && !target.starts_with('/'),
                "external reference {target}"
            );
            assert!(
                out.join(target).is_file(),
                "index.html references missing {target}"
            );
            refs += 1;
        }
    }
    assert!(refs >= 10, "only {refs} references");
    // The report says how it was made: the command, the configuration, and the paper beside it.
    assert!(html.contains("Command: <code>") && html.contains("--speeds 2000:2010:5"));
    assert!(html.contains("Configuration: the embedded preset (configs/jis6306.toml), unchanged."));
    assert!(html.contains("What the paper reports"));
    let md = std::fs::read_to_string(out.join("regimes.md")).unwrap();
    assert!(md.contains("Configuration: the embedded preset") && md.contains("| k (pieces) |"));
    // One regime (whatever its class) over the three speeds: one double-section panel, at the
    // kept speed nearest its middle.
    let regimes = std::fs::read_to_string(out.join("regimes.csv")).unwrap();
    let sections = std::fs::read_to_string(out.join("double_sections.svg")).unwrap();
    let panels = sections.matches(" rad/s, ").count();
    assert_eq!(panels, regimes.lines().count() - 1, "{regimes}");
    if panels == 1 {
        assert!(sections.contains("ω = 2005 rad/s"), "the middle speed");
    }
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let mut lines = summary.lines();
    assert_eq!(lines.next().unwrap(), gpusweep::report::csv::SUMMARY_HEADER);
    assert_eq!(lines.count(), 3);
    let mut rdr = csv::Reader::from_path(out.join("poincare.csv")).unwrap();
    assert_eq!(
        rdr.headers().unwrap().iter().collect::<Vec<_>>().join(","),
        "omega_rad_s,ic,n,t_s,x_R_m,y_R_m,x_p_m,y_p_m,x_L_m,y_L_m,vx_R_m_s,vy_R_m_s,vx_p_m_s,\
            vy_p_m_s,vx_L_m_s,vy_L_m_s"
    );
    let rows: Vec<csv::StringRecord> = rdr.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), 3 * 4);
    for r in &rows {
        let omega: f64 = r[0].parse().unwrap();
        let n: f64 = r[2].parse().unwrap();
        let t: f64 = r[3].parse().unwrap();
        assert_eq!(t, (10.0 + n) * std::f64::consts::TAU / omega);
        assert!(
            r.iter()
                .skip(4)
                .all(|v| v.parse::<f64>().unwrap().is_finite())
        );
    }
    assert_eq!(&rows[11][0], "2010");
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["instances"], 3);
    assert_eq!(run["samples_written"], 12);
    assert_eq!(run["backend"]["kind"], "cpu");
    assert_eq!(run["schedule"]["steps_per_rev"], 256);
    assert_eq!(run["config"]["rotor"]["m_p"], 32.1);
}

#[test]
fn orbit_writes_every_single_speed_plot_and_its_data() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("orbit");
    let (ok, err) = gpusweep(&[
        "orbit",
        "--speed",
        "2060",
        "--transient-revs",
        "50",
        "--record-revs",
        "30",
        "--dense-revs",
        "8",
        "--lyapunov-revs",
        "20",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    for stem in [
        "time_history",
        "phase_portrait",
        "orbits",
        "poincare_map",
        "contact_force",
        "spectrum",
    ] {
        for ext in ["svg", "png"] {
            assert!(out.join(format!("{stem}.{ext}")).is_file(), "{stem}.{ext}");
        }
    }
    let orbit = std::fs::read_to_string(out.join("orbit.csv")).unwrap();
    assert_eq!(orbit.lines().count(), 1 + 8 * 256 + 1);
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("orbit.json")).unwrap()).unwrap();
    assert!(j["motion"].is_string() && j["lyapunov_1_s"].is_number());
    // The strongest line of x_p is the unbalance at 1 × ω.
    assert!((j["spectrum_lines"][0][0].as_f64().unwrap() - 1.0).abs() < 0.02);
    // The contact trace: one row per step end; over whole revolutions of this bounded motion the
    // two bearings carry the rotor's weight (4 + 32.1 + 4 kg at 9.8 m/s²); its peak resultant is
    // the record window's (orbit.json) within the torus's slow modulation.
    let trace = std::fs::read_to_string(out.join("contact_force.csv")).unwrap();
    let rows: Vec<Vec<f64>> = trace
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 8 * 256);
    let mean_fy = rows.iter().map(|r| r[2] + r[4]).sum::<f64>() / rows.len() as f64;
    assert!(
        (mean_fy - 40.1 * 9.8).abs() < 1e-3 * 40.1 * 9.8,
        "mean f_y {mean_fy} N"
    );
    let peak = rows
        .iter()
        .map(|r| (r[1] * r[1] + r[2] * r[2]).sqrt())
        .fold(0.0, f64::max);
    let record_peak = j["loads"]["bearings"][0]["peak_force_n"].as_f64().unwrap();
    assert!(
        (peak - record_peak).abs() < 0.02 * record_peak,
        "trace peak {peak} N, record {record_peak} N"
    );
    let (ok, err) = gpusweep(&["orbit", "--speed", "-5", "--out", out.to_str().unwrap()]);
    assert!(!ok && err.contains("--speed"), "{err}");
    // The time history shows the first 4 of the 8 dense revolutions (a polyline per
    // coordinate); the spectrum, of all 8, in orders and dB by default.
    let th = std::fs::read_to_string(out.join("time_history.svg")).unwrap();
    let longest = th
        .split("<polyline")
        .skip(1)
        .map(|p| {
            let p = &p[p.find("points=\"").unwrap() + 8..];
            p.split('"').next().unwrap().split_whitespace().count()
        })
        .max()
        .unwrap();
    assert_eq!(longest, 4 * 256 + 1);
    let sp = std::fs::read_to_string(out.join("spectrum.svg")).unwrap();
    assert!(sp.contains("order (× shaft speed)") && sp.contains("dB re 1 μm"));
    for (args, what) in [
        (["--plot-revs", "9"], "--plot-revs"),
        (["--plot-revs", "0"], "--plot-revs"),
    ] {
        let (ok, err) = gpusweep(
            &[
                &["orbit", "--speed", "2060", "--dense-revs", "8"][..],
                &args[..],
                &["--out", out.to_str().unwrap(), "--force"],
            ]
            .concat(),
        );
        assert!(!ok && err.contains(what), "{err}");
    }
}

#[test]
fn no_analysis_writes_only_samples_and_provenance() {
    let dir = tempfile::tempdir().unwrap();
    let (ok, err) = gpusweep(&[
        "--speeds",
        "2000:2000:1",
        "--transient-revs",
        "3",
        "--record-revs",
        "2",
        "--no-analysis",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let mut names = files_in(dir.path());
    names.sort();
    assert_eq!(names, ["poincare.csv", "run.json"]);
    let mut listed: Vec<String> = std::fs::read_to_string(dir.path().join(MANIFEST))
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect();
    listed.sort();
    // And the checkpoint it wrote and removed (a kill before a rewrite of the list would leave
    // a finished folder that differs from an uninterrupted run's).
    assert_eq!(
        listed,
        [".gpusweep-parts/", "poincare.csv", "run.json"],
        "the manifest lists what the run wrote"
    );
}

#[test]
fn a_folder_with_another_runs_files_is_refused_unless_forced() {
    // A full run, then --no-analysis into the same folder: refused, naming the folder; with
    // --force the old summary and report are gone and the user's own file stays.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = out.to_str().unwrap();
    let (ok, err) = gpusweep(&[
        "--speeds",
        "2000:2000:1",
        "--transient-revs",
        "10",
        "--record-revs",
        "4",
        "--lyapunov-revs",
        "20",
        "--backend",
        "cpu",
        "--quiet",
        "--out",
        o,
    ]);
    assert!(ok, "{err}");
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let again = [
        "--speeds",
        "2000:2000:1",
        "--transient-revs",
        "3",
        "--record-revs",
        "2",
        "--no-analysis",
        "--backend",
        "cpu",
        "--quiet",
        "--out",
        o,
    ];
    let (ok, err) = gpusweep(&again);
    assert!(!ok, "a second run into the folder must be refused");
    assert!(
        err.starts_with("gpusweep: --out:") && err.contains(o) && err.contains("--force"),
        "{err}"
    );
    assert!(
        out.join("summary.csv").exists(),
        "a refused run touches nothing"
    );
    let mut forced = again.to_vec();
    forced.push("--force");
    let (ok, err) = gpusweep(&forced);
    assert!(ok, "{err}");
    let mut names = files_in(&out);
    names.sort();
    assert_eq!(names, ["notes.txt", "poincare.csv", "run.json"]);
}

#[test]
fn bad_input_is_refused_by_name_without_output() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let malformed = write("malformed.toml", "[rotor\nm_p = 3");
    let unknown = write("unknown.toml", "[rotor]\nmass = 3.0\n");
    let negative = write("negative.toml", "[rotor]\nm_p = -32.1\n");
    let no_balls = write("noballs.toml", "[bearing]\nN_b = 0\n");
    let clearance = write("clearance.toml", "[bearing]\ngamma = 0.0\n");
    let blocker = write("a_file", "");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["--config".into(), malformed.clone()], "malformed.toml"),
        (vec!["--config".into(), unknown], "rotor.mass"),
        (vec!["--config".into(), negative], "rotor.m_p"),
        (vec!["--config".into(), no_balls], "bearing.N_b"),
        (vec!["--config".into(), clearance], "bearing.gamma"),
        (
            vec![
                "--config".into(),
                dir.path().join("missing.toml").to_str().unwrap().into(),
            ],
            "missing.toml",
        ),
        (vec!["--speeds".into(), "2500:1700:1".into()], "empty range"),
        (
            vec!["--speeds".into(), "1700:2500:0".into()],
            "STEP must be > 0",
        ),
        (vec!["--ic".into(), "1,2,3".into()], "--ic"),
        (
            vec![
                "--method".into(),
                "adaptive".into(),
                "--precision".into(),
                "f32".into(),
            ],
            "--precision",
        ),
        (
            vec![
                "--method".into(),
                "adaptive".into(),
                "--rtol".into(),
                "-1".into(),
            ],
            "--rtol",
        ),
        (
            vec!["--steps-per-rev".into(), "0".into()],
            "--steps-per-rev",
        ),
        (
            vec!["--lyapunov-revs".into(), "5".into()],
            "--lyapunov-revs",
        ),
        (
            vec![
                "--backend".into(),
                "gpu".into(),
                "--method".into(),
                "adaptive".into(),
            ],
            "--backend",
        ),
        (
            vec!["--out".into(), format!("{blocker}/sub")],
            "output folder",
        ),
        (
            vec!["--param".into(), "gamma=1e-6,-1e-6".into()],
            "gamma=-0.000001: config field `bearing.gamma`: must be > 0",
        ),
        (vec!["--param".into(), "N_b=8.5".into()], "bearing.N_b"),
        (
            vec!["--param".into(), "mass=3".into()],
            "unknown parameter `mass`",
        ),
        (
            vec![
                "--param".into(),
                "e=1e-5".into(),
                "--param".into(),
                "e=2e-5".into(),
            ],
            "e is given twice",
        ),
        (
            vec!["--dispatch-steps".into(), "0".into()],
            "--dispatch-steps",
        ),
        (
            vec!["--dispatch-steps".into(), "70000".into()],
            "--dispatch-steps",
        ),
    ];
    for (extra, want) in cases {
        let out = dir.path().join("out");
        let mut args: Vec<String> = vec![
            "--transient-revs".into(),
            "2".into(),
            "--record-revs".into(),
            "2".into(),
        ];
        args.extend(extra.iter().cloned());
        if !extra.iter().any(|a| a == "--speeds") {
            args.extend(["--speeds".into(), "2000:2001:1".into()]);
        }
        if !extra.iter().any(|a| a == "--out") {
            args.extend(["--out".into(), out.to_str().unwrap().into()]);
        }
        let refs: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
        let (ok, err) = gpusweep(&refs);
        assert!(!ok, "{extra:?} should fail");
        assert!(err.starts_with("gpusweep: "), "{extra:?}: {err}");
        assert!(err.contains(want), "{extra:?}: expected `{want}` in: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            files_in(&out).is_empty(),
            "{extra:?} left files {:?}",
            files_in(&out)
        );
    }
}

#[test]
fn continuation_and_multi_ic_sweep_write_their_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c");
    let (ok, err) = gpusweep(&[
        "--speeds",
        "2000:2004:2",
        "--continuation",
        "both",
        "--ics",
        "grid:x_p=-2e-5..2e-5:2",
        "--transient-revs",
        "20",
        "--record-revs",
        "8",
        "--lyapunov-revs",
        "20",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    for f in [
        "jumps.csv",
        "continuation.md",
        "continuation.png",
        "continuation.svg",
        "up/summary.csv",
        "down/summary.csv",
        "up/attractors.csv",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // Down-sweep rows run from the top speed; each speed has both chains.
    let down = std::fs::read_to_string(out.join("down/summary.csv")).unwrap();
    let speeds: Vec<&str> = down
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(speeds, ["2004", "2004", "2002", "2002", "2000", "2000"]);
    let att = std::fs::read_to_string(out.join("up/attractors.csv")).unwrap();
    let shares: f64 = att
        .lines()
        .skip(1)
        .filter(|l| l.starts_with("2000,"))
        .map(|l| l.rsplit(',').next().unwrap().parse::<f64>().unwrap())
        .sum();
    assert!((shares - 1.0).abs() < 1e-12);
}

#[test]
fn sweep_report_links_requested_basins() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let (ok, err) = gpusweep(&[
        "--speeds",
        "2000:2002:2",
        "--ics",
        "grid:x_p=-2e-5..2e-5:2",
        "--transient-revs",
        "10",
        "--record-revs",
        "4",
        "--lyapunov-revs",
        "20",
        "--basin-speeds",
        "2001",
        "--basin-x",
        "x_p=-2e-5..2e-5:3",
        "--basin-y",
        "y_p=-2e-5..2e-5:3",
        "--backend",
        "cpu",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("Basins at 2001 rad/s"));
    for part in html
        .split("src=\"")
        .skip(1)
        .chain(html.split("href=\"").skip(1))
    {
        let target = &part[..part.find('"').unwrap()];
        assert!(out.join(target).is_file(), "missing {target}");
    }
    let (ok, err) = gpusweep(&[
        "--speeds",
        "2000:2002:2",
        "--basin-speeds",
        "2001",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("--basin-speeds"), "{err}");
}

#[test]
fn basin_writes_map_grid_and_record() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b");
    let (ok, err) = gpusweep(&[
        "basin",
        "--speed",
        "2000",
        "--x",
        "x_p=-2e-5..2e-5:6",
        "--y",
        "vy_p=-0.1..0.1:5",
        "--transient-revs",
        "20",
        "--record-revs",
        "8",
        "--lyapunov-revs",
        "20",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let grid = std::fs::read_to_string(out.join("basin.csv")).unwrap();
    assert_eq!(grid.lines().next().unwrap(), "i,j,x_p_m,vy_p_m_s,attractor");
    assert_eq!(grid.lines().count(), 1 + 30);
    // Each attractor is marked where its first point ends: its last 8 returns (the whole
    // record), whose x_p lie within the attractor's own x_p set.
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("basin.json")).unwrap()).unwrap();
    let atts = rec["attractors"].as_array().unwrap();
    let marks = rec["marks"].as_array().unwrap();
    assert_eq!(marks.len(), atts.len());
    for (a, m) in atts.iter().zip(marks) {
        assert_eq!(a["attractor"], m["attractor"]);
        let (mean, ext) = (
            a["x_p_mean_m"].as_f64().unwrap(),
            a["x_p_extent_m"].as_f64().unwrap(),
        );
        let pts = m["points"].as_array().unwrap();
        assert_eq!(pts.len(), 8, "{m}");
        for p in pts {
            let x = p[0].as_f64().unwrap();
            assert!(
                (x - mean).abs() <= ext * (1.0 + 1e-12) + 1e-15,
                "x_p {x} off {a}"
            );
        }
    }
    let svg = std::fs::read_to_string(out.join("basin.svg")).unwrap();
    assert!(
        svg.contains("stroboscopic set"),
        "the key explains the marks"
    );
    for f in [
        "basin.png",
        "basin.svg",
        "basin_attractors.csv",
        "basin.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let (ok, err) = gpusweep(&[
        "basin",
        "--speed",
        "2000",
        "--x",
        "x_p=0..1:2",
        "--y",
        "x_p=0..1:2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("--y"), "{err}");
    let (ok, err) = gpusweep(&[
        "basin",
        "--speed",
        "2000",
        "--x",
        "q=0..1:2",
        "--y",
        "x_p=0..1:2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        !ok && err.contains("--x") && err.contains("unknown coordinate"),
        "{err}"
    );
}

#[test]
fn map_writes_its_table_plots_and_report_over_speed_and_over_two_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let short = [
        "--transient-revs",
        "20",
        "--record-revs",
        "16",
        "--lyapunov-revs",
        "20",
        "--backend",
        "cpu",
        "--quiet",
    ];
    let speed_map = dir.path().join("speed");
    let mut a = vec![
        "map",
        "--speeds",
        "2000:2020:10",
        "--param",
        "gamma=5e-6,10e-6",
        "--ics",
        "grid:x_p=-20e-6..20e-6:2",
        "--out",
        speed_map.to_str().unwrap(),
    ];
    a.extend(short);
    let (ok, err) = gpusweep(&a);
    assert!(ok, "{err}");
    let mut names = files_in(&speed_map);
    names.sort();
    assert_eq!(
        names,
        [
            "index.html",
            "map.csv",
            "map_amplitude.png",
            "map_amplitude.svg",
            "map_contact_loss.png",
            "map_contact_loss.svg",
            "map_load.png",
            "map_load.svg",
            "map_lyapunov.png",
            "map_lyapunov.svg",
            "map_motion.png",
            "map_motion.svg",
            "run.json"
        ]
    );
    let csv = std::fs::read_to_string(speed_map.join("map.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "omega_rad_s,gamma_m,motion,period,pieces,lyapunov_1_s,lyapunov_std_err_1_s,x_p_extent_m,\
            peak_force_N,peak_ball_load_N,contact_loss,transient_revs,settled,attractors"
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 3 * 2, "{csv}");
    // Speed varies fastest along a row of the map, γ from row to row.
    assert!(
        rows[0].starts_with("2000,5e-6,")
            && rows[1].starts_with("2010,5e-6,")
            && rows[3].starts_with("2000,1e-5,"),
        "{csv}"
    );
    for r in &rows {
        let f: Vec<&str> = r.split(',').collect();
        let n: usize = f[13].parse().unwrap();
        assert!((1..=2).contains(&n), "attractors of {r}");
        // Unbalance loads every bearing: a positive peak ball load, below the peak resultant
        // (the resultant sums every loaded ball's share) and a loss fraction in [0, 1].
        let (force, ball, loss): (f64, f64, f64) = (
            f[8].parse().unwrap(),
            f[9].parse().unwrap(),
            f[10].parse().unwrap(),
        );
        assert!(
            ball > 0.0 && ball <= force && (0.0..=1.0).contains(&loss),
            "loads of {r}"
        );
    }
    let html = std::fs::read_to_string(speed_map.join("index.html")).unwrap();
    for f in [
        "map_motion.png",
        "map_lyapunov.png",
        "map_amplitude.png",
        "map_load.png",
        "map_contact_loss.png",
        "map.csv",
    ] {
        assert!(html.contains(f), "index.html lacks {f}");
    }
    // Parameter × parameter at one speed.
    let pp = dir.path().join("pp");
    let mut a = vec![
        "map",
        "--speeds",
        "2000:2000:1",
        "--param",
        "gamma=5e-6,10e-6,15e-6",
        "--param",
        "c_b=800,1050",
        "--out",
        pp.to_str().unwrap(),
    ];
    a.extend(short);
    let (ok, err) = gpusweep(&a);
    assert!(ok, "{err}");
    let csv = std::fs::read_to_string(pp.join("map.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3 * 2);
    // The axes as a reader names them, ticks in display units; continuous maps with a colour
    // bar (BAR_STEPS = 100 swatches beside the 6 cells), the classes with swatches.
    let svg = std::fs::read_to_string(pp.join("map_load.svg")).unwrap();
    assert!(svg.contains("radial clearance γ (μm)") && svg.contains("bearing damping c_b (N·s/m)"));
    let texts: Vec<&str> = svg
        .split("<text")
        .skip(1)
        .map(|t| t[t.find('>').unwrap() + 1..t.find("</text>").unwrap()].trim())
        .collect();
    assert!(
        texts.contains(&"10") && texts.contains(&"1050"),
        "ticks 10 μm, 1050 N·s/m: {texts:?}"
    );
    assert!(!svg.contains("gamma_m"));
    assert!(svg.matches("<rect").count() >= 100, "a colour bar");
    let motion = std::fs::read_to_string(pp.join("map_motion.svg")).unwrap();
    assert!(
        motion.matches("<rect").count() < 30,
        "class swatches, no bar"
    );
    assert!(
        csv.lines().nth(2).unwrap().starts_with("2000,1e-5,8e2,"),
        "{csv}"
    );
    // A map with the wrong number of parameters is refused by name, with no output.
    let bad = dir.path().join("bad");
    let (ok, err) = gpusweep(&[
        "map",
        "--speeds",
        "2000:2000:1",
        "--param",
        "gamma=5e-6,1e-5",
        "--out",
        bad.to_str().unwrap(),
    ]);
    assert!(
        !ok && err.contains("--param") && err.contains("two --params"),
        "{err}"
    );
    assert!(files_in(&bad).is_empty());
}

/// Free bytes, for an unprivileged user, of the file system that holds `dir`: what `df` reports
/// from statvfs, as the program itself reads it.
fn free_bytes(dir: &Path) -> u64 {
    let df = Command::new("df")
        .args(["-B1", "--output=avail"])
        .arg(dir)
        .output()
        .expect("df runs");
    let text = String::from_utf8_lossy(&df.stdout);
    assert!(df.status.success(), "df {}: {text}", dir.display());
    let avail = text.lines().nth(1).unwrap_or_default().trim();
    avail
        .parse()
        .unwrap_or_else(|_| panic!("df {}: {text}", dir.display()))
}

/// Bytes of a size as the estimate prints it: `12.3 GB`, `45 MB` or `6 kB`.
fn printed_bytes(figure: &str) -> f64 {
    let (v, unit) = figure.trim().split_once(' ').expect("a number and a unit");
    let scale = match unit {
        "GB" => 1e9,
        "MB" => 1e6,
        "kB" => 1e3,
        _ => panic!("unknown unit in `{figure}`"),
    };
    v.parse::<f64>().expect("a number") * scale
}

/// The text of `line` between `from` and the next `to`.
fn between<'a>(line: &'a str, from: &str, to: &str) -> &'a str {
    let rest = &line[line
        .find(from)
        .unwrap_or_else(|| panic!("no `{from}` in {line}"))
        + from.len()..];
    &rest[..rest
        .find(to)
        .unwrap_or_else(|| panic!("no `{to}` in {line}"))]
}

#[test]
fn a_run_that_cannot_fit_is_refused_before_it_starts() {
    // 10^7 recorded revolutions (the limit) of 256 instances read back at once: about 570 GB of
    // samples in memory (the figure names --record-revs). Neither this run nor the next creates
    // its folder.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = out.to_str().unwrap();
    let (ok, err) = gpusweep(&[
        "--speeds",
        "2000:2255:1",
        "--record-revs",
        "10000000",
        "--backend",
        "cpu",
        "--out",
        o,
    ]);
    assert!(
        !ok && err.contains("gpusweep: estimate:")
            && err.contains("gpusweep: --record-revs:")
            && err.contains("of memory"),
        "{err}"
    );
    assert!(
        err.lines()
            .next()
            .unwrap()
            .starts_with("gpusweep: estimate:"),
        "the estimate is the first line: {err}"
    );
    // A run sized from this machine's free space, so that its files and checkpoint are always
    // several times what the disk holds (at 100 bytes per recorded revolution, a quarter of what
    // a sample row and its checkpoint take, it would be 4× the free space): names --out. One
    // instance per chunk keeps its memory small (about 104 bytes per recorded revolution), and
    // 4 steps per revolution without a transient keep it short should it ever start.
    let free = free_bytes(dir.path());
    let revs_times_instances = (free / 25).max(1);
    let revs = revs_times_instances
        .div_ceil(10_000)
        .clamp(2000, 10_000_000);
    let instances = revs_times_instances.div_ceil(revs).max(2);
    let speeds = format!("2000:{}:1", 2000 + instances - 1);
    let revs = revs.to_string();
    let (ok, err) = gpusweep(&[
        "--speeds",
        &speeds,
        "--record-revs",
        &revs,
        "--steps-per-rev",
        "4",
        "--transient-revs",
        "0",
        "--chunk",
        "1",
        "--no-analysis",
        "--backend",
        "cpu",
        "--out",
        o,
    ]);
    assert!(
        !ok && err.contains("gpusweep: --out:") && err.contains("free"),
        "{instances} instances × {revs} revolutions with {free} bytes free: {err}"
    );
    assert!(!out.exists(), "a refused run creates nothing");
    // The estimate the refusal rests on is indeed a multiple of the free space.
    let estimate = err.lines().next().unwrap();
    let written = printed_bytes(between(estimate, " and ", " of output"))
        + printed_bytes(between(estimate, "(+", " of checkpoint"));
    assert!(
        written >= 2.0 * free as f64,
        "{written} bytes estimated with {free} free: {estimate}"
    );
}

#[test]
fn a_log_without_a_terminal_gets_progress_lines() {
    // stderr is a pipe here, as in a Slurm log: plain lines, each within 80 columns, the
    // percentages rising to 100; --quiet prints none.
    let dir = tempfile::tempdir().unwrap();
    let run = |quiet: bool| {
        let out = dir.path().join(if quiet { "q" } else { "o" });
        let mut args = vec![
            "--speeds",
            "2000:2040:1",
            "--transient-revs",
            "200",
            "--record-revs",
            "20",
            "--lyapunov-revs",
            "20",
            "--lyapunov-max-revs",
            "20",
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ];
        if quiet {
            args.push("--quiet");
        }
        let (ok, err) = gpusweep(&args);
        assert!(ok, "{err}");
        err.lines()
            .filter(|l| l.contains("% of "))
            .map(String::from)
            .collect::<Vec<_>>()
    };
    let lines = run(false);
    assert!(!lines.is_empty());
    let percents: Vec<f64> = lines
        .iter()
        .map(|l| {
            assert!(l.chars().count() <= 80, "{l}");
            l["gpusweep:".len()..]
                .trim_start()
                .split(' ')
                .next()
                .unwrap()
                .parse()
                .unwrap()
        })
        .collect();
    assert!(percents.windows(2).all(|w| w[0] <= w[1]), "{lines:?}");
    assert_eq!(*percents.last().unwrap(), 100.0, "{lines:?}");
    assert!(lines.last().unwrap().contains("ETA 0:00:00"), "{lines:?}");
    let named = [
        "integrating",
        "lambda1",
        "dense",
        "analysing",
        "checkpoint",
        "samples",
        "plotting",
        "pages",
        "settling",
    ];
    assert!(
        lines
            .iter()
            .all(|l| named.iter().any(|p| l.ends_with(p)) || l.ends_with("ETA 0:00:00")),
        "each line names its phase: {lines:?}"
    );
    assert!(run(true).is_empty());
}

#[test]
fn run_json_says_where_the_time_goes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let (ok, err) = gpusweep(&[
        "--speeds",
        "2000:2040:2",
        "--transient-revs",
        "200",
        "--record-revs",
        "40",
        "--lyapunov-revs",
        "20",
        "--backend",
        "cpu",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    let phases = rec["phases"].as_array().unwrap();
    let names: Vec<&str> = phases
        .iter()
        .map(|p| p["phase"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "integration",
            "lyapunov",
            "dense_windows",
            "analysis",
            "checkpoint",
            "samples",
            "plots",
            "pages",
            "settling"
        ]
    );
    let wall = |n: &str| {
        phases[names.iter().position(|p| *p == n).unwrap()]["wall_s"]
            .as_f64()
            .unwrap()
    };
    for n in [
        "integration",
        "lyapunov",
        "dense_windows",
        "analysis",
        "plots",
        "pages",
    ] {
        assert!(wall(n) > 0.0, "{n} took no time: {phases:?}");
    }
    // One engine: the phases run one after another, and cover the run but for its set-up.
    let sum: f64 = names.iter().map(|n| wall(n)).sum();
    let total = rec["wall_time_s"].as_f64().unwrap();
    assert!(
        sum <= total && sum >= 0.5 * total,
        "{sum} s of phases in {total} s"
    );
    let cpu: f64 = phases.iter().map(|p| p["cpu_s"].as_f64().unwrap()).sum();
    assert!(cpu > 0.0 && phases.iter().all(|p| p["cpu_s"].as_f64().unwrap() >= 0.0));
}

#[test]
fn preset_prints_the_embedded_configuration_a_config_file_can_start_from() {
    let out = Command::new(env!("CARGO_BIN_EXE_gpusweep"))
        .arg("preset")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("paper, Table 1"), "the sources are printed");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("preset.toml");
    std::fs::write(&path, &text).unwrap();
    let cfg = gpusweep::model::config::Config::load(&path).unwrap();
    assert_eq!(cfg, gpusweep::model::config::Config::preset());
}

#[test]
fn each_command_shows_its_own_defaults() {
    let help = |cmd: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_gpusweep"))
            .args(cmd)
            .arg("--help")
            .output()
            .unwrap();
        assert!(out.status.success());
        let text = String::from_utf8(out.stdout).unwrap();
        // The default printed under an option's help.
        let default_of = |opt: &str| -> String {
            let at = text
                .find(&format!("{opt} <"))
                .unwrap_or_else(|| panic!("{opt} in {cmd:?}"));
            let rest = &text[at..];
            let d = rest.find("[default: ").unwrap() + "[default: ".len();
            rest[d..d + rest[d..].find(']').unwrap()].to_string()
        };
        (
            default_of("--transient-revs"),
            default_of("--record-revs"),
            default_of("--lyapunov-revs"),
            text,
        )
    };
    let sweep = help(&[]);
    assert_eq!(
        (&sweep.0[..], &sweep.1[..], &sweep.2[..]),
        ("500", "200", "200")
    );
    assert!(
        sweep.3.contains("[default: 1e-10]"),
        "--rtol as a person writes it"
    );
    let basin = help(&["basin"]);
    assert_eq!(
        (&basin.0[..], &basin.1[..], &basin.2[..]),
        ("300", "64", "100")
    );
    let orbit = help(&["orbit"]);
    assert_eq!(
        (&orbit.0[..], &orbit.1[..], &orbit.2[..]),
        ("500", "200", "200")
    );
    let map = help(&["map"]);
    assert_eq!((&map.0[..], &map.1[..]), ("500", "200"));
    for h in [&sweep.3, &basin.3, &orbit.3, &map.3] {
        assert!(!h.contains("basin: "), "no other command's defaults");
    }
}

#[test]
fn a_gpu_api_without_an_adapter_is_refused_by_gpu_and_left_by_auto() {
    // On Linux no Metal adapter exists (and on a Mac no DX12 one): `--backend gpu` refuses with
    // the API named and writes nothing; `--backend auto` runs on the CPU and says why.
    let api = if cfg!(target_os = "macos") {
        "dx12"
    } else {
        "metal"
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let args = |backend: &'static str| {
        vec![
            "--speeds",
            "2000:2000:1",
            "--transient-revs",
            "2",
            "--record-revs",
            "2",
            "--no-analysis",
            "--backend",
            backend,
            "--gpu-backend",
            api,
            "--out",
            out.to_str().unwrap(),
        ]
    };
    let (ok, err) = gpusweep(&args("gpu"));
    assert!(!ok);
    assert!(
        err.contains(&format!(
            "gpusweep: --backend: gpu: no GPU adapter found through {api}"
        )),
        "{err}"
    );
    assert!(files_in(&out).is_empty(), "{:?}", files_in(&out));
    let (ok, err) = gpusweep(&args("auto"));
    assert!(ok, "{err}");
    assert!(
        err.contains(&format!(
            "--backend auto: no GPU adapter found through {api}"
        )),
        "{err}"
    );
    let (ok, err) = gpusweep(&["--speeds", "2000:2000:1", "--gpu-backend", "opengl"]);
    assert!(!ok && err.contains("--gpu-backend"), "{err}");
    let list = |api: &str| {
        let out = Command::new(env!("CARGO_BIN_EXE_gpusweep"))
            .args(["devices", "--gpu-backend", api])
            .output()
            .expect("binary runs");
        assert!(out.status.success());
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    assert_eq!(
        list(api).trim(),
        format!("no GPU adapter found through {api}")
    );
    // Every adapter listed under auto is numbered in order and names its API.
    let all = list("auto");
    for (i, line) in all.lines().enumerate() {
        if line.starts_with("no GPU adapter") {
            break;
        }
        assert!(line.starts_with(&format!("{i}: ")), "{all}");
        assert!(
            ["vulkan)", "metal)", "dx12)", "gl)"]
                .iter()
                .any(|a| line.contains(a)),
            "{all}"
        );
    }
}
