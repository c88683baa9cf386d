//! The names gpusweep writes into an output folder, in one list: what `--force` may remove, what
//! marks a folder without a manifest as holding a run's output, and which temporary files are
//! stale leftovers of a killed run. `AtomicFile::commit` refuses a name missing here, so the
//! list cannot fall behind what the program writes.

/// Files a run writes into its folder (besides the plots in `PLOTS`).
pub const FILES: &[&str] = &[
    "poincare.csv",
    "poincare.parquet",
    "summary.csv",
    "summary.parquet",
    "attractors.csv",
    "regimes.csv",
    "regimes.md",
    "run.json",
    "waterfall.csv",
    "index.html",
    "jumps.csv",
    "continuation.md",
    "map.csv",
    "map.parquet",
    "basin.csv",
    "basin_attractors.csv",
    "basin.json",
    "orbit.json",
    "orbit.csv",
    "spectrum.csv",
    "contact_force.csv",
];

/// Plots, each written as `STEM.png` and `STEM.svg`.
pub const PLOTS: &[&str] = &[
    "bifurcation",
    "waterfall",
    "continuation",
    "basin",
    "time_history",
    "phase_portrait",
    "orbits",
    "poincare_map",
    "contact_force",
    "spectrum",
    "double_section",
    "double_sections",
    "map_motion",
    "map_lyapunov",
    "map_amplitude",
    "map_load",
    "map_contact_loss",
];

/// Largest key.json read: the key lists every initial condition, and an --ics file holds at
/// most `MAX_ICS_FILE_BYTES` of them as text (JSON writes each number in about as many bytes).
pub const MAX_KEY_BYTES: u64 = 4 << 30;

/// The checkpoint folder inside a run's output folder (report::parts writes it).
pub const CHECKPOINT_DIR: &str = ".gpusweep-parts";

/// The hidden list of what gpusweep has written into a folder (report::atomic).
pub const MANIFEST: &str = ".gpusweep-files";

/// Whether `name` is a file gpusweep writes into an output folder.
pub fn is_output_file(name: &str) -> bool {
    FILES.contains(&name)
        || name
            .strip_suffix(".png")
            .or_else(|| name.strip_suffix(".svg"))
            .is_some_and(|stem| PLOTS.contains(&stem))
}

/// Whether `name` is a subfolder gpusweep makes inside an output folder: a continuation's `up`
/// and `down`, a linked basin's `basin-W` (W the speed in rad/s, as Rust prints an f64).
pub fn is_output_dir(name: &str) -> bool {
    matches!(name, "up" | "down" | CHECKPOINT_DIR)
        || name
            .strip_prefix("basin-")
            .is_some_and(|w| w.parse::<f64>().is_ok_and(|v| v.is_finite() && v > 0.0))
}

/// Whether `name` is a checkpoint part or record (inside `CHECKPOINT_DIR`).
pub fn is_checkpoint_file(name: &str) -> bool {
    if matches!(name, "key.json" | "shard.json") {
        return true;
    }
    let Some(rest) = name.strip_prefix("part-") else {
        return false;
    };
    let Some((range, ext)) = rest.split_once('.') else {
        return false;
    };
    let digits = |s: &str| s.len() == 12 && s.bytes().all(|b| b.is_ascii_digit());
    matches!(ext, "samples" | "mp")
        && range
            .split_once('-')
            .is_some_and(|(a, b)| digits(a) && digits(b))
}

/// Whether `name` is the temporary file of an `AtomicFile` for a name `is_final` accepts:
/// `.NAME.XXXXXX.partial`, which a kill leaves behind.
pub fn is_partial_of(name: &str, is_final: impl Fn(&str) -> bool) -> bool {
    let Some(inner) = name
        .strip_prefix('.')
        .and_then(|n| n.strip_suffix(".partial"))
    else {
        return false;
    };
    inner.rsplit_once('.').is_some_and(|(stem, random)| {
        !random.is_empty() && random.bytes().all(|b| b.is_ascii_alphanumeric()) && is_final(stem)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_names_are_recognised_and_nothing_else() {
        for n in [
            "poincare.csv",
            "map_load.svg",
            "bifurcation.png",
            "run.json",
        ] {
            assert!(is_output_file(n), "{n}");
        }
        for n in [
            "notes.txt",
            "thesis.csv",
            "../summary.csv",
            "bifurcation.pdf",
            "map_load",
            "",
        ] {
            assert!(!is_output_file(n), "{n}");
        }
        for n in [
            "up",
            "down",
            "basin-2400",
            "basin-2397.5",
            ".gpusweep-parts",
        ] {
            assert!(is_output_dir(n), "{n}");
        }
        for n in [
            "basin-",
            "basin-x",
            "basin-inf",
            "basin--3",
            "..",
            ".",
            "upx",
            "data",
        ] {
            assert!(!is_output_dir(n), "{n}");
        }
        assert!(is_checkpoint_file("part-000000000000-000000000208.mp"));
        assert!(!is_checkpoint_file("part-0-208.mp"));
        assert!(!is_checkpoint_file("part-000000000000-000000000208.txt"));
        assert!(is_partial_of(
            ".poincare.csv.Ab12Cd.partial",
            is_output_file
        ));
        assert!(!is_partial_of(".thesis.tex.Ab12Cd.partial", is_output_file));
        assert!(!is_partial_of("poincare.csv.partial", is_output_file));
    }
}
