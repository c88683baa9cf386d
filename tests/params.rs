//! Per-instance model parameters (`--param`): an instance whose values come from `--param`
//! integrates exactly like the same values given through `--config`, on the CPU (f64) and the
//! GPU (f32), including parameters that change the phase and ball tables (N_b, R_i); and the
//! per-instance RK4 agrees with DOP853 on non-default parameter sets.

use crate::common;

use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

fn gpusweep(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_gpusweep"))
        .args(args)
        .output()
        .expect("binary runs");
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// x_p samples of poincare.csv keyed by (ω, the varied parameters' columns), in file order.
fn xp_by_cell(path: &Path, param_cols: &[&str]) -> HashMap<String, Vec<String>> {
    let mut rdr = csv::Reader::from_path(path).unwrap();
    let h = rdr.headers().unwrap().clone();
    let col = |name: &str| {
        h.iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name} in {h:?}"))
    };
    let keys: Vec<usize> = std::iter::once("omega_rad_s")
        .chain(param_cols.iter().copied())
        .map(col)
        .collect();
    let xp = col("x_p_m");
    let mut out: HashMap<String, Vec<String>> = HashMap::new();
    for r in rdr.records() {
        let r = r.unwrap();
        let key: Vec<&str> = keys.iter().map(|&k| &r[k]).collect();
        out.entry(key.join("|"))
            .or_default()
            .push(r[xp].to_string());
    }
    out
}

/// A config file with `[section] key = value` overrides.
fn config_file(dir: &Path, name: &str, body: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    p.to_str().unwrap().to_string()
}

const SHORT: [&str; 6] = [
    "--transient-revs",
    "60",
    "--record-revs",
    "12",
    "--no-analysis",
    "--quiet",
];

fn per_instance_equals_config(backend: &str, precision: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = |s: &str| dir.path().join(s).to_str().unwrap().to_string();
    let mut args = vec![
        "--speeds",
        "2000:2100:50",
        "--backend",
        backend,
        "--precision",
        precision,
    ];
    args.extend(SHORT);
    // gamma and c_b go into the per-instance constants; N_b changes the ball table.
    let varied = out("varied");
    let mut a = args.clone();
    a.extend([
        "--param",
        "gamma=5e-6,20e-6",
        "--param",
        "c_b=800",
        "--param",
        "N_b=8,9",
        "--out",
        &varied,
    ]);
    gpusweep(&a);
    let got = xp_by_cell(
        &Path::new(&varied).join("poincare.csv"),
        &["gamma_m", "c_b_N_s_m", "N_b"],
    );
    assert_eq!(got.len(), 3 * 2 * 2);
    assert!(got.values().all(|xp| xp.len() == 12), "12 samples per cell");
    for (gamma, n_b) in [("5e-6", "8"), ("2e-5", "9"), ("2e-5", "8")] {
        let cfg = config_file(
            dir.path(),
            "c.toml",
            &format!("[bearing]\ngamma = {gamma}\nN_b = {n_b}\n[rotor]\nc_b = 800.0\n"),
        );
        let single = out(&format!("single-{gamma}-{n_b}"));
        let mut a = args.clone();
        a.extend(["--config", &cfg, "--out", &single]);
        gpusweep(&a);
        let want = xp_by_cell(&Path::new(&single).join("poincare.csv"), &[]);
        assert_eq!(want.len(), 3, "{single}: three speeds");
        for w in ["2000", "2050", "2100"] {
            let key = format!("{w}|{gamma}|8e2|{}e0", n_b);
            assert_eq!(
                got[&key], want[w],
                "{backend} {precision}: cell {key} differs from --config"
            );
        }
    }
}

#[test]
fn per_instance_parameters_equal_the_config_path_on_the_cpu() {
    per_instance_equals_config("cpu", "f64");
}

#[test]
fn per_instance_parameters_equal_the_config_path_on_the_gpu() {
    if common::have_adapter("the per-instance GPU test") {
        per_instance_equals_config("gpu", "f32");
    }
}

#[test]
fn per_instance_rk4_agrees_with_dop853_on_non_default_sets() {
    // Two sets far from the preset at 2060 rad/s: the 20 μm clearance (MODEL.md measured 1.8 nm
    // there, against 0.05 nm for the preset: harsher contacts), and a lighter, stiffer rotor on
    // nine balls with another race ratio (a new cage ratio). Measured: 1.825 nm and 0.036 nm.
    // (At 2200 rad/s with γ = 20 μm and c_b = 700 the response is sensitive: the two
    // integrators' samples part by tens of μm, so a pointwise check means nothing there.)
    let dir = tempfile::tempdir().unwrap();
    let sets: [(&[&str], &[&str]); 2] = [
        (&["--param", "gamma=20e-6"], &["gamma_m"]),
        (
            &[
                "--param",
                "m_p=25",
                "--param",
                "k=3e7",
                "--param",
                "N_b=9",
                "--param",
                "R_i=45e-3",
            ],
            &["m_p_kg", "k_N_m", "N_b", "R_i_m"],
        ),
    ];
    let bounds = [5e-9, 0.2e-9];
    for (k, (params, cols)) in sets.iter().enumerate() {
        let mut files = Vec::new();
        for method in ["rk4", "adaptive"] {
            let o = dir.path().join(format!("{k}-{method}"));
            let mut a = vec![
                "--speeds",
                "2060:2060:1",
                "--backend",
                "cpu",
                "--method",
                method,
                "--rtol",
                "1e-11",
                "--atol",
                "1e-16",
            ];
            a.extend([
                "--transient-revs",
                "300",
                "--record-revs",
                "100",
                "--no-analysis",
                "--quiet",
                "--out",
                o.to_str().unwrap(),
            ]);
            a.extend(params.iter());
            gpusweep(&a);
            files.push(xp_by_cell(&o.join("poincare.csv"), cols));
        }
        // One cell each (every --param has one value), 100 samples in both files: an empty or
        // short file must fail here rather than pass an empty comparison.
        assert_eq!(files[0].len(), 1, "set {k}: cells {:?}", files[0].keys());
        for (cell, rk4) in &files[0] {
            let dop = &files[1][cell];
            assert_eq!((rk4.len(), dop.len()), (100, 100), "set {k} cell {cell}");
            let d = rk4
                .iter()
                .zip(dop)
                .map(|(a, b)| (a.parse::<f64>().unwrap() - b.parse::<f64>().unwrap()).abs())
                .fold(0.0, f64::max);
            println!(
                "set {k} cell {cell}: RK4 256/rev vs DOP853 rtol 1e-11, max |Δx_p| over 100 \
                    samples after 300 revs = {:.3} nm",
                d * 1e9
            );
            assert!(d < bounds[k], "set {k} cell {cell}: {d:e} m");
        }
    }
}
