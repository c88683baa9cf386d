//! The report in a real browser: headless Chromium opens a sweep's index.html#selftest, whose
//! script draws the interactive diagram, hovers a point, measures every picture and writes what
//! it found into the page; this test reads the page back (--dump-dom) and holds it to the
//! run's own summary.csv. Without Chromium the test skips with a notice, except under CI
//! (tests/run.sh installs it there).

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

/// The Chromium binary on PATH, if any.
fn chromium() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    for name in [
        "chromium",
        "chromium-browser",
        "google-chrome",
        "google-chrome-stable",
    ] {
        for dir in std::env::split_paths(&path) {
            let p = dir.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

/// Chromium for a test, or None (the test skips, with a notice) outside CI.
fn browser_or_skip() -> Option<PathBuf> {
    let b = chromium();
    if b.is_none() {
        assert!(
            !common::ci(),
            "CI is set but no Chromium is installed (tests/run.sh installs it)"
        );
        eprintln!("NOTICE: browser test skipped: no chromium on PATH");
    }
    b
}

/// What the page's self-test found (the JSON of its <pre id="selftest">).
fn selftest(browser: &Path, page: &Path) -> serde_json::Value {
    let url = format!("file://{}#selftest", page.display());
    let out = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--allow-file-access-from-files",
            "--virtual-time-budget=10000",
            "--dump-dom",
            &url,
        ])
        .output()
        .expect("chromium runs");
    let dom = String::from_utf8_lossy(&out.stdout);
    let start = dom.rfind("<pre id=\"selftest\">").unwrap_or_else(|| {
        panic!(
            "no self-test result in the page: {}",
            String::from_utf8_lossy(&out.stderr)
        )
    }) + "<pre id=\"selftest\">".len();
    let text = &dom[start..start + dom[start..].find("</pre>").unwrap()];
    serde_json::from_str(
        &text
            .replace("&amp;", "&")
            .replace("&lt;", "<")
            .replace("&gt;", ">"),
    )
    .unwrap()
}

/// Why the page fails: a blank diagram or picture, a console error, or a hover that shows
/// nothing. Ok for a page a reader can use.
fn verdict(v: &serde_json::Value) -> Result<(), String> {
    let errors = v["errors"].as_array().unwrap();
    if !errors.is_empty() {
        return Err(format!("script errors: {errors:?}"));
    }
    // A handful of pixels is no diagram (the smallest test run draws about 600).
    if v["drawn_pixels"].as_u64().unwrap() < 50 {
        return Err(format!(
            "the diagram is blank ({} pixels drawn)",
            v["drawn_pixels"]
        ));
    }
    for im in v["images"].as_array().unwrap() {
        if im["width"].as_u64().unwrap() == 0 || im["drawn_pixels"].as_u64().unwrap() < 500 {
            return Err(format!("picture {} is blank or missing", im["src"]));
        }
    }
    if v["zoom_works"] != serde_json::Value::Bool(true) {
        return Err("the wheel does not zoom, or a double click does not restore the view".into());
    }
    if v["tip"].as_str().unwrap().is_empty() {
        return Err("hovering a point shows nothing".into());
    }
    Ok(())
}

#[test]
fn the_report_draws_every_figure_and_a_hover_shows_a_known_point() {
    let Some(browser) = browser_or_skip() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let status = Command::new(env!("CARGO_BIN_EXE_gpusweep"))
        .args([
            "--speeds",
            "2000:2060:10",
            "--transient-revs",
            "200",
            "--record-revs",
            "40",
        ])
        .args([
            "--lyapunov-revs",
            "20",
            "--lyapunov-max-revs",
            "20",
            "--backend",
            "cpu",
        ])
        .args(["--quiet", "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let page = out.join("index.html");
    let v = selftest(&browser, &page);
    println!("{v}");
    verdict(&v).unwrap();
    let names: Vec<&str> = v["images"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["src"].as_str().unwrap())
        .collect();
    assert!(
        names.contains(&"waterfall.png") && names.contains(&"double_sections.png"),
        "{names:?}"
    );
    // The hovered point's speed, class and λ1 are the run's own (summary.csv, IC 0).
    let omega = v["probe"][0].as_f64().unwrap();
    let tip = v["tip"].as_str().unwrap();
    assert!(tip.starts_with(&format!("ω = {omega} rad/s")), "{tip}");
    let mut rdr = csv::Reader::from_path(out.join("summary.csv")).unwrap();
    let h = rdr.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let (w, motion, lyap) = (col("omega_rad_s"), col("motion"), col("lyapunov_1_s"));
    let row = rdr
        .records()
        .map(|r| r.unwrap())
        .find(|r| r[w].parse::<f64>().unwrap() == omega)
        .expect("the hovered speed is in summary.csv");
    assert!(
        tip.contains(&format!(" · {} ", &row[motion])),
        "{tip} vs {row:?}"
    );
    let l: f64 = row[lyap].parse().unwrap();
    assert!(tip.contains(&format!("λ1 = {l:.1} 1/s")), "{tip} vs λ1 {l}");
    // Its piece is one of the set's pieces (summary.csv's count), named only for several.
    let pieces: u64 = row[col("pieces")].parse().unwrap();
    assert_eq!(v["probe"][4].as_u64().unwrap(), pieces, "{v}");
    let piece = v["probe"][3].as_u64().unwrap();
    if pieces > 1 {
        assert!(piece < pieces, "{v}");
        let named = format!(" · piece {} of {pieces}", piece + 1);
        assert!(tip.contains(&named), "{tip}");
    } else {
        assert!(piece == 0 && !tip.contains("piece"), "{tip}");
    }

    // The test fails on a blank figure: the same page with its diagram's points removed.
    let html = std::fs::read_to_string(&page).unwrap();
    let at = html.find("\"points\":[").unwrap() + "\"points\":[".len();
    let end = at + html[at..].find("],\"speeds\"").unwrap();
    let blank = format!("{}{}", &html[..at], &html[end..]);
    let blank_page = out.join("blank.html");
    std::fs::write(&blank_page, blank).unwrap();
    let b = selftest(&browser, &blank_page);
    let why = verdict(&b).expect_err("a blank diagram must fail");
    assert!(why.contains("blank"), "{why}");
}

#[test]
fn the_map_report_draws_and_a_hover_shows_a_cells_values() {
    let Some(browser) = browser_or_skip() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("m");
    let status = Command::new(env!("CARGO_BIN_EXE_gpusweep"))
        .args([
            "map",
            "--speeds",
            "2000:2030:10",
            "--param",
            "gamma=5e-6,10e-6,15e-6",
        ])
        .args([
            "--transient-revs",
            "100",
            "--record-revs",
            "20",
            "--lyapunov-revs",
            "20",
        ])
        .args([
            "--lyapunov-max-revs",
            "20",
            "--backend",
            "cpu",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let v = selftest(&browser, &out.join("index.html"));
    println!("{v}");
    verdict(&v).unwrap();
    assert_eq!(v["images"].as_array().unwrap().len(), 5, "the five maps");
    // The hovered cell (the middle one, i = 2 of 4 speeds, j = 1 of 3 clearances) is
    // map.csv's row for 2020 rad/s and 10 μm, class and λ1 included.
    let tip = v["tip"].as_str().unwrap();
    assert!(
        tip.starts_with("ω = 2020 rad/s · radial clearance γ = 10 μm · "),
        "{tip}"
    );
    let mut rdr = csv::Reader::from_path(out.join("map.csv")).unwrap();
    let h = rdr.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let (w, g, motion, lyap) = (
        col("omega_rad_s"),
        col("gamma_m"),
        col("motion"),
        col("lyapunov_1_s"),
    );
    let row = rdr
        .records()
        .map(|r| r.unwrap())
        .find(|r| &r[w] == "2020" && r[g].parse::<f64>().unwrap() == 1e-5)
        .expect("the cell is in map.csv");
    assert!(
        tip.contains(&format!(" · {}", &row[motion])),
        "{tip} vs {row:?}"
    );
    let l: f64 = row[lyap].parse().unwrap();
    assert!(tip.contains(&format!("λ1 = {l:.1} ± ")), "{tip} vs λ1 {l}");
}
