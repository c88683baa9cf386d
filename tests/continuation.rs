//! Continuation through the binary: each speed of a chain starts from the previous speed's
//! final state with the cage phase carried, which is checked sample for sample against the
//! library's scalar RK4 started from that state and phase (and against the run from rest, which
//! a chain that carried nothing would equal).

use gpusweep::integrate::ensemble::{Instance, Schedule};
use gpusweep::integrate::fixed;
use gpusweep::model::config::Config;
use gpusweep::model::equations::{DIM, State, cage_phase_at_rev};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

const SCHED: Schedule = Schedule {
    steps_per_rev: 256,
    transient_revs: 30,
    record_revs: 6,
};

/// poincare.csv's samples per speed, in file order (f64 CSV values round-trip exactly).
fn samples_by_speed(path: &Path) -> BTreeMap<u64, Vec<State<f64>>> {
    let mut rdr = csv::Reader::from_path(path).unwrap();
    // The state follows ω, ic, the varied parameters' columns, n and t.
    let first = rdr
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == "x_R_m")
        .unwrap();
    let mut out: BTreeMap<u64, Vec<State<f64>>> = BTreeMap::new();
    for r in rdr.records() {
        let r = r.unwrap();
        let omega: f64 = r[0].parse().unwrap();
        let mut s = [0.0; DIM];
        for (i, v) in s.iter_mut().enumerate() {
            *v = r[first + i].parse().unwrap();
        }
        out.entry(omega.to_bits()).or_default().push(s);
    }
    out
}

/// Runs an up chain over 2380, 2390, 2400 rad/s (with `extra` options) and checks every speed
/// against the scalar RK4 from the carried state and phase, for a model of `cfg`.
fn chain_carries_state_and_phase(extra: &[&str], cfg: &Config) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c");
    let o = Command::new(env!("CARGO_BIN_EXE_gpusweep"))
        .args(extra)
        .args([
            "--speeds",
            "2380:2400:10",
            "--continuation",
            "up",
            "--backend",
            "cpu",
        ])
        .args([
            "--precision",
            "f64",
            "--transient-revs",
            "30",
            "--record-revs",
            "6",
        ])
        .args([
            "--lyapunov-revs",
            "20",
            "--lyapunov-max-revs",
            "20",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let chain = samples_by_speed(&out.join("up").join("poincare.csv"));
    let speeds: Vec<f64> = chain.keys().map(|b| f64::from_bits(*b)).collect();
    assert_eq!(speeds, [2380.0, 2390.0, 2400.0]);
    let (mut state, mut phase) = ([0.0; DIM], 0.0);
    for (k, &omega) in speeds.iter().enumerate() {
        let mut inst = Instance::new(cfg, omega, 0, state);
        inst.cage_phase0 = phase;
        let want = fixed::run_scalar::<f64>(&inst, SCHED).samples;
        let got = &chain[&omega.to_bits()];
        assert_eq!(got, &want, "speed {k} ({omega} rad/s) of the chain");
        if k > 0 {
            let rest = fixed::run_scalar::<f64>(&Instance::new(cfg, omega, 0, [0.0; DIM]), SCHED);
            assert_ne!(
                got, &rest.samples,
                "{omega} rad/s: the chain carried nothing"
            );
        }
        state = *got.last().unwrap();
        let revs = SCHED.total_revs();
        phase =
            (phase + cage_phase_at_rev(cfg.cage_ratio(), revs)).rem_euclid(std::f64::consts::TAU);
    }
}

#[test]
fn each_speed_of_a_chain_starts_from_the_last_state_and_cage_phase() {
    chain_carries_state_and_phase(&[], &Config::preset());
}

#[test]
fn a_chain_with_another_race_carries_its_own_cage_phase() {
    // R_i sets the cage ratio, so the phase a chain carries depends on the instance's races.
    let cfg = Config::preset().with_value("R_i", 45e-3).unwrap();
    chain_carries_state_and_phase(&["--param", "R_i=45e-3"], &cfg);
}
