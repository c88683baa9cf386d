//! Property tests of every parser of user input (the config file, --speeds, --param, --ic,
//! --ics, the basin axes --x/--y, --shard and a Slurm array's variables, --devices): for arbitrary text and for text built from the grammar's own
//! pieces (numbers of every kind, known and unknown names), no input panics, and every error
//! names its option or config field. Case counts per property are CASES (proptest's runner
//! reports a failing input shrunk to its smallest form).

use gpusweep::cli::values::{parse_axis, parse_devices, parse_ic, parse_ics, parse_param, parse_shard, parse_speeds, shard_from_slurm};
use gpusweep::model::config::{Config, PARAMS};
use proptest::prelude::*;

/// Cases per property: 17 properties × CASES inputs in all.
const CASES: u32 = 2000;

fn config() -> ProptestConfig {
    ProptestConfig { cases: CASES, failure_persistence: None, ..ProptestConfig::default() }
}

/// A number as a user might type it: ordinary, zero, negative, huge, tiny, non-finite, or junk.
fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|v| format!("{v}")),
        (-1e4f64..1e4).prop_map(|v| format!("{v}")),
        (1u32..100000).prop_map(|v| v.to_string()),
        Just("0".to_string()),
        Just("-0".to_string()),
        Just("1e308".to_string()),
        Just("1e-320".to_string()),
        Just("NaN".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("".to_string()),
        Just(" 7 ".to_string()),
        "[a-z0-9.+-]{0,6}",
    ]
}

/// A count: small, zero, at the limits, above them, or not a count.
fn count() -> impl Strategy<Value = String> {
    prop_oneof![
        (0u32..300).prop_map(|v| v.to_string()),
        Just("65536".to_string()),
        Just("65537".to_string()),
        Just("18446744073709551616".to_string()),
        Just("-1".to_string()),
        Just("1.5".to_string()),
        "[0-9a-z]{0,4}",
    ]
}

/// A coordinate name: known, differently cased, or unknown.
fn coord() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec!["x_R", "y_R", "x_p", "y_p", "x_L", "y_L", "vx_R", "vy_p", "vy_L"]).prop_map(str::to_string),
        Just("X_P".to_string()),
        "[a-zA-Z_]{0,5}",
    ]
}

fn axis() -> impl Strategy<Value = String> {
    (coord(), number(), number(), count(), prop::sample::select(vec!["=", ":", ""]), prop::sample::select(vec!["..", ".", "..."]))
        .prop_map(|(c, lo, hi, n, eq, dots)| format!("{c}{eq}{lo}{dots}{hi}:{n}"))
}

/// Asserts that `r` is Ok or an error whose message names `what`.
fn names<T>(r: gpusweep::error::Result<T>, what: &str, input: &str) {
    if let Err(e) = r {
        let msg = e.to_string();
        assert!(msg.contains(what), "error for `{input}` does not name {what}: {msg}");
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn speeds_from_any_text(text in "\\PC{0,40}") {
        names(parse_speeds(&text), "--speeds", &text);
    }

    #[test]
    fn speeds_from_the_grammar(lo in number(), hi in number(), step in number(), sep in prop::sample::select(vec![":", "::", ","])) {
        let text = format!("{lo}{sep}{hi}:{step}");
        names(parse_speeds(&text), "--speeds", &text);
    }

    #[test]
    fn param_from_any_text(text in "\\PC{0,40}") {
        names(parse_param(&text), "--param", &text);
    }

    #[test]
    fn param_from_the_grammar(
        key in prop_oneof![prop::sample::select(PARAMS.iter().map(|p| p.0).collect::<Vec<_>>()).prop_map(str::to_string), "[a-zA-Z_]{0,5}"],
        a in number(), b in number(), n in count(),
        form in 0..4usize,
    ) {
        let spec = match form {
            0 => a.clone(),
            1 => format!("{a},{b},{a}"),
            2 => format!("{a}..{b}:{n}"),
            _ => format!("{a}..{b}:{n}:log"),
        };
        let text = format!("{key}={spec}");
        names(parse_param(&text), "--param", &text);
    }

    #[test]
    fn ic_from_any_text(text in "\\PC{0,60}") {
        names(parse_ic(&text), "--ic", &text);
    }

    #[test]
    fn ic_from_the_grammar(vals in prop::collection::vec(number(), 0..15)) {
        let text = vals.join(",");
        names(parse_ic(&text), "--ic", &text);
    }

    #[test]
    fn axis_from_any_text(text in "\\PC{0,40}") {
        names(parse_axis("--x", &text), "--x", &text);
    }

    #[test]
    fn axis_from_the_grammar(text in axis()) {
        names(parse_axis("--y", &text), "--y", &text);
    }

    #[test]
    fn ics_from_any_text(text in "\\PC{0,60}") {
        // A file: path that cannot be read names the path instead (the file is the input).
        let r = parse_ics(&text, [0.0; 12]);
        if let (Err(e), Some(path)) = (&r, text.strip_prefix("file:")) {
            let msg = e.to_string();
            prop_assert!(msg.contains("--ics") || msg.contains(path.trim()), "{msg}");
        } else {
            names(r, "--ics", &text);
        }
    }

    #[test]
    fn ics_from_the_grammar(
        axes in prop::collection::vec(axis(), 1..3),
        n in count(), seed in number(),
        form in 0..2usize,
    ) {
        let text = match form {
            0 => format!("grid:{}", axes.join(",")),
            _ => format!("random:{n}:seed={seed}:box={}", axes.join(",")),
        };
        names(parse_ics(&text, [0.0; 12]), "--ics", &text);
    }

    #[test]
    fn config_from_any_text(text in "\\PC{0,80}") {
        names(Config::from_overrides("fuzz.toml", &text), "config", &text);
    }

    #[test]
    fn config_from_the_grammar(
        entries in prop::collection::vec((
            prop_oneof![prop::sample::select(vec!["bearing", "rotor", "environment"]).prop_map(str::to_string), "[a-z]{0,6}"],
            prop_oneof![
                prop::sample::select(vec!["R_o", "R_i", "r_b", "N_b", "gamma", "k_b", "m_p", "m_L", "m_R", "k", "c_p", "c_b", "e", "g"]).prop_map(str::to_string),
                "[a-zA-Z_]{1,5}",
            ],
            prop_oneof![
                number().prop_filter("TOML needs a value", |v| !v.trim().is_empty()),
                (-5i64..5_000_000_000).prop_map(|v| v.to_string()),
                Just("\"text\"".to_string()),
                Just("[1, 2]".to_string()),
                Just("true".to_string()),
            ],
        ), 0..6),
    ) {
        let mut text = String::new();
        for (section, key, value) in &entries {
            text += &format!("[{section}]\n{key} = {value}\n");
        }
        // A bad value names its field (`config field …`), bad syntax names the file.
        names(Config::from_overrides("fuzz.toml", &text), "config", &text);
    }

    #[test]
    fn shard_from_any_text(text in "\\PC{0,20}") {
        names(parse_shard(&text), "--shard", &text);
    }

    #[test]
    fn shard_from_the_grammar(i in count(), n in count(), sep in prop::sample::select(vec!["/", "//", ":", ""])) {
        let text = format!("{i}{sep}{n}");
        let r = parse_shard(&text);
        if let Ok(s) = &r {
            prop_assert!(s.index < s.count, "{text} gave {s:?}");
        }
        names(r, "--shard", &text);
    }

    #[test]
    fn shard_from_slurm_variables(id in prop::option::of(count()), min in prop::option::of(count()), n in prop::option::of(count())) {
        let var = |k: &str| match k {
            "SLURM_ARRAY_TASK_ID" => id.clone(),
            "SLURM_ARRAY_TASK_MIN" => min.clone(),
            "SLURM_ARRAY_TASK_COUNT" => n.clone(),
            _ => None,
        };
        match shard_from_slurm(var) {
            Ok(Some(s)) => prop_assert!(s.index < s.count),
            Ok(None) => prop_assert!(id.is_none()),
            Err(e) => prop_assert!(e.to_string().contains("SLURM_ARRAY_TASK_"), "{e}"),
        }
    }

    #[test]
    fn devices_from_any_text(text in "\\PC{0,30}") {
        names(parse_devices(&text), "--devices", &text);
    }

    #[test]
    fn devices_from_the_grammar(list in prop::collection::vec(count(), 0..20), all in any::<bool>()) {
        let text = if all { "all".to_string() } else { list.join(",") };
        names(parse_devices(&text), "--devices", &text);
    }
}
