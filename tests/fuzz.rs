//! Property tests of every parser of user input (the config file, --speeds, --param, --ic,
//! --ics, the basin axes --x/--y, --shard and a Slurm array's variables, --devices), for
//! arbitrary text and for text built from the grammar's own pieces (numbers of every kind, known
//! and unknown names, biased towards valid input so that acceptance is exercised too).
//!
//! Each parser is held against a reference model written here from its documented grammar
//! (`*_model`: None where the grammar rejects the text): the parser must reject exactly what the
//! model rejects, with the typed error of its own option (`Error::InvalidArg { arg }`, or for a
//! config `ConfigSyntax` naming the source or `ConfigField` naming a field the input got wrong),
//! and accept the rest with exactly the values typed; a result must also hold the invariants of
//! its type (finite values, LO <= HI, STEP > 0, counts >= 1, a config that validates). Case
//! counts per property are CASES (proptest's runner reports a failing input shrunk to its
//! smallest form).

use gpusweep::cli::values::{
    MAX_ICS, MAX_PARAM_VALUES, parse_axis, parse_devices, parse_ic, parse_ics, parse_param,
    parse_shard, parse_speeds, shard_from_slurm,
};
use gpusweep::commands::spec::{MAX_INSTANCES, MAX_SPEED_RAD_S, ParamSweep, SpeedGrid};
use gpusweep::engine::backend::{Devices, MAX_DEVICES};
use gpusweep::error::{Error, Result};
use gpusweep::integrate::ensemble::Axis;
use gpusweep::model::config::{Config, MAX_BALLS, MAX_CLEARANCE_PER_RADIUS, PARAMS, PLAUSIBLE};
use gpusweep::report::parts::Shard;
use proptest::prelude::*;
use std::collections::BTreeSet;
use std::fmt::Debug;

/// Cases per property: 17 properties × CASES inputs in all.
const CASES: u32 = 2000;

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: CASES,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

// ---- Strategies -------------------------------------------------------------------------------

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

/// A plausible positive number, spelled plainly, in exponent form or padded with spaces.
fn plausible() -> impl Strategy<Value = String> {
    (1e-3f64..1e4, 0..3usize).prop_map(|(v, form)| match form {
        0 => format!("{v}"),
        1 => format!("{v:e}"),
        _ => format!(" {v} "),
    })
}

/// A number field: half plausible (so that whole inputs are often valid), half anything.
fn value() -> impl Strategy<Value = String> {
    prop_oneof![number(), plausible()]
}

/// Two number fields LO, HI: one in eight the same field twice (a range of one value, which
/// interpolation must not leave), otherwise put in order three times in four where both are
/// numbers (so that ranges are often valid; the rest are in any order).
fn range() -> impl Strategy<Value = (String, String)> {
    (value(), value(), 0..8u32).prop_map(|(a, b, form)| match (finite(&a), finite(&b)) {
        _ if form == 0 => (a.clone(), a),
        (Some(x), Some(y)) if form > 2 && x > y => (b, a),
        _ => (a, b),
    })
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

/// A count field: mostly a small valid count, otherwise anything count() gives.
fn small_count() -> impl Strategy<Value = String> {
    prop_oneof![3 => (1u32..40).prop_map(|v| v.to_string()), 1 => count()]
}

/// A coordinate name: known, differently cased, or unknown.
fn coord() -> impl Strategy<Value = String> {
    prop_oneof![
        8 => prop::sample::select(vec![
            "x_R", "y_R", "x_p", "y_p", "x_L", "y_L", "vx_R", "vy_p", "vy_L", "x_p_m", "vy_R_m_s"
        ])
        .prop_map(str::to_string),
        1 => Just("X_P".to_string()),
        1 => "[a-zA-Z_]{0,5}",
    ]
}

/// `COORD=LO..HI:N`, its `=` and `..` sometimes missing or mistyped.
fn axis() -> impl Strategy<Value = String> {
    axis_with(small_count())
}

/// An axis with counts from `count`.
fn axis_with(count: impl Strategy<Value = String>) -> impl Strategy<Value = String> {
    (
        coord(),
        range(),
        count,
        prop_oneof![8 => Just("="), 1 => Just(":"), 1 => Just("")],
        prop_oneof![8 => Just(".."), 1 => Just("."), 1 => Just("...")],
    )
        .prop_map(|(c, (lo, hi), n, eq, dots)| format!("{c}{eq}{lo}{dots}{hi}:{n}"))
}

// ---- Oracles ----------------------------------------------------------------------------------

/// A number field as every grammar here reads it: trimmed, a Rust f64, finite.
fn finite(s: &str) -> Option<f64> {
    s.trim().parse::<f64>().ok().filter(|v| v.is_finite())
}

/// The value of an Ok; for an Err, asserts that it is an `InvalidArg` of option `arg` (with a
/// message) and gives None.
fn arg_result<T>(r: Result<T>, arg: &str, input: &str) -> Option<T> {
    match r {
        Ok(v) => Some(v),
        Err(Error::InvalidArg { arg: a, msg }) => {
            assert_eq!(
                a, arg,
                "the error for `{input}` names {a}, not {arg}: {msg}"
            );
            assert!(!msg.is_empty(), "the error for `{input}` has no message");
            None
        }
        Err(e) => panic!("the error for `{input}` is not an InvalidArg of {arg}: {e:?}"),
    }
}

/// The parser's answer against the model's: both reject (the parser with an error of `arg`),
/// or both accept, the parser with the model's value.
fn agrees<T: PartialEq + Debug>(
    got: Result<T>,
    want: Option<T>,
    arg: &str,
    input: &str,
) -> Option<T> {
    let got = arg_result(got, arg, input);
    match (&got, &want) {
        (Some(g), Some(w)) => assert_eq!(g, w, "`{input}` parsed to another value"),
        (None, None) => {}
        (Some(g), None) => panic!("`{input}` is accepted as {g:?}; the grammar rejects it"),
        (None, Some(w)) => panic!("`{input}` is rejected; the grammar reads it as {w:?}"),
    }
    got
}

/// `LO:HI:STEP`, LO > 0, LO <= HI <= MAX_SPEED_RAD_S, STEP > 0, all finite; HI included when it
/// lies on the grid to 1e-9 of a step; at most MAX_INSTANCES speeds.
fn speeds_model(text: &str) -> Option<SpeedGrid> {
    let parts: Vec<&str> = text.split(':').collect();
    let [lo, hi, step] = parts[..] else {
        return None;
    };
    let (lo, hi, step) = (finite(lo)?, finite(hi)?, finite(step)?);
    if !(lo > 0.0 && lo <= hi && hi <= MAX_SPEED_RAD_S && step > 0.0) {
        return None;
    }
    let count = ((hi - lo) / step + 1e-9).floor() + 1.0;
    (count <= MAX_INSTANCES as f64).then_some(SpeedGrid {
        lo,
        hi,
        step,
        count: count as usize,
    })
}

/// What a grid must be whatever the text: finite, LO > 0, LO <= HI, STEP > 0, at least one
/// speed, the last at most HI and the next past it.
fn speeds_invariants(g: &SpeedGrid, text: &str) {
    assert!(
        [g.lo, g.hi, g.step].iter().all(|v| v.is_finite())
            && g.lo > 0.0
            && g.lo <= g.hi
            && g.step > 0.0
            && g.count >= 1
            && g.count as u64 <= MAX_INSTANCES,
        "`{text}` gave {g:?}"
    );
    let tol = 1e-6 * g.step + 4.0 * f64::EPSILON * g.hi;
    assert!(
        g.speed(g.count - 1) <= g.hi + tol && g.speed(g.count) > g.hi - tol,
        "`{text}`: {g:?} does not end at HI"
    );
}

/// The values a `--param` spec means.
#[derive(Debug)]
enum Values {
    /// `V` or `V1,V2,…`, in order.
    List(Vec<f64>),
    /// `LO..HI:N` (`log`: `LO..HI:N:log`): N values from LO to HI, both included, evenly spaced
    /// (in log).
    Range {
        lo: f64,
        hi: f64,
        n: usize,
        log: bool,
    },
}

/// `NAME=SPEC`, NAME a key of PARAMS; `V1,V2,…` finite, or `LO..HI:N[:log]` with LO <= HI
/// finite, N in 1..=MAX_PARAM_VALUES and LO > 0 for log (three dots, `LO...HI`, refused).
fn param_model(text: &str) -> Option<(String, Values)> {
    let (key, spec) = text.split_once('=')?;
    let key = key.trim();
    if !PARAMS.iter().any(|p| p.0 == key) {
        return None;
    }
    let values = match spec.split_once("..") {
        None => Values::List(spec.split(',').map(finite).collect::<Option<_>>()?),
        Some((_, rest)) if rest.starts_with('.') => return None,
        Some((lo, rest)) => {
            let parts: Vec<&str> = rest.split(':').collect();
            let log = match parts[..] {
                [_, _] => false,
                [_, _, "log"] => true,
                _ => return None,
            };
            let (lo, hi) = (finite(lo)?, finite(parts[0])?);
            let n: usize = parts[1].trim().parse().ok()?;
            if n == 0 || n > MAX_PARAM_VALUES || lo > hi || (log && lo <= 0.0) {
                return None;
            }
            Values::Range { lo, hi, n, log }
        }
    };
    Some((key.to_string(), values))
}

/// Asserts that `p` holds key `key` and the values `want` means: a list exactly; a range as
/// `range_holds` says.
fn param_matches(p: &ParamSweep, key: &str, want: &Values, text: &str) {
    assert_eq!(p.key, key, "`{text}`");
    let v = &p.values;
    assert!(!v.is_empty(), "`{text}` gave no values");
    match *want {
        Values::List(ref w) => assert_eq!(v, w, "`{text}`"),
        Values::Range { lo, hi, n, log } => {
            assert_eq!(v.len(), n, "`{text}` gave {} values", v.len());
            range_holds(v, lo, hi, log, text);
        }
    }
}

/// Asserts that `v` are the values of the range LO..HI (`log`: spaced in log): the first LO and
/// the last HI exactly (a single value LO), all finite, within [LO, HI], non-decreasing, and
/// evenly spaced (in log) to 1e-12 of the larger end (1e-9 of the value), whatever the ends.
fn range_holds(v: &[f64], lo: f64, hi: f64, log: bool, text: &str) {
    let n = v.len();
    let last = if n == 1 { lo } else { hi };
    assert!(
        v[0].to_bits() == lo.to_bits() && v[n - 1].to_bits() == last.to_bits(),
        "`{text}` runs from {:?} to {:?}, not from {lo:?} to {last:?}",
        v[0],
        v[n - 1]
    );
    let m = (n.max(2) - 1) as f64;
    let scale = lo.abs().max(hi.abs());
    for (i, &x) in v.iter().enumerate() {
        assert!(
            x.is_finite() && lo <= x && x <= hi,
            "`{text}`: value {i} is {x:?}, outside [{lo:?}, {hi:?}]"
        );
        if i > 0 {
            assert!(
                v[i - 1] <= x,
                "`{text}`: value {i} is {x:?}, below {:?}",
                v[i - 1]
            );
        }
        // The exact value, computed so that it cannot overflow (halving is exact but for
        // subnormals, hence the MIN_POSITIVE).
        let t = i as f64 / m;
        let (want, tol) = if log {
            let w = (lo.ln() + t * (hi.ln() - lo.ln())).exp().clamp(lo, hi);
            (w, 1e-9 * w)
        } else {
            (2.0 * (lo / 2.0 * (1.0 - t) + hi / 2.0 * t), 1e-12 * scale)
        };
        assert!(
            (x - want).abs() <= tol + f64::MIN_POSITIVE,
            "`{text}`: value {i} is {x:?}, not {want:?}"
        );
    }
}

/// The state index of a coordinate name: `x_p`, `vy_L`, … or its CSV column `x_p_m`, `vy_L_m_s`.
fn coord_model(name: &str) -> Option<usize> {
    const NAMES: [&str; 12] = [
        "x_R", "y_R", "x_p", "y_p", "x_L", "y_L", "vx_R", "vy_R", "vx_p", "vy_p", "vx_L", "vy_L",
    ];
    let n = name.trim();
    NAMES
        .iter()
        .enumerate()
        .position(|(i, c)| *c == n || format!("{c}{}", if i < 6 { "_m" } else { "_m_s" }) == n)
}

/// `COORD=LO..HI:N`: a known coordinate, LO <= HI finite, N in 1..=65536 (three dots,
/// `LO...HI`, refused).
fn axis_model(text: &str) -> Option<Axis> {
    let (name, rest) = text.split_once('=')?;
    let coord = coord_model(name)?;
    let (range, n) = rest.rsplit_once(':')?;
    let (lo, hi) = range.split_once("..")?;
    if hi.starts_with('.') {
        return None;
    }
    let n: usize = n.trim().parse().ok()?;
    let (lo, hi) = (finite(lo)?, finite(hi)?);
    ((1..=1 << 16).contains(&n) && lo <= hi).then_some(Axis { coord, lo, hi, n })
}

/// A distinct, finite base state: what --ics varies must differ from what it keeps.
const BASE: [f64; 12] = [
    1e-6, 2e-6, 3e-6, 4e-6, 5e-6, 6e-6, 7e-3, 8e-3, 9e-3, 10e-3, 11e-3, 12e-3,
];

/// SplitMix64 (Steele, Lea and Flood 2014), written out again here: `seed=S` must give the same
/// initial conditions in every version of the program.
fn splitmix64(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// What an `--ics` text means: every combination of a grid's axes (the last fastest), or N
/// states drawn uniformly from a box, each on BASE.
#[derive(Debug)]
enum Ics {
    /// The axes and the number of states.
    Grid(Vec<Axis>, usize),
    /// The box's axes and, state by state, axis by axis, SplitMix64's draws u in [0, 1).
    Random(Vec<Axis>, Vec<Vec<f64>>),
}

impl Ics {
    fn len(&self) -> usize {
        match self {
            Ics::Grid(_, total) => *total,
            Ics::Random(_, draws) => draws.len(),
        }
    }
}

/// Whether two axes name one coordinate (refused: which would win?).
fn coord_twice(axes: &[Axis]) -> bool {
    axes.iter()
        .enumerate()
        .any(|(i, a)| axes[..i].iter().any(|b| b.coord == a.coord))
}

/// `grid:AXIS,…` or `random:N:seed=S:box=AXIS,…` (N states uniform in the box from
/// SplitMix64(S), the axes' counts checked but unused), no coordinate twice, at most MAX_ICS
/// states. `file:` is not modelled (None: reject).
fn ics_model(text: &str) -> Option<Ics> {
    if let Some(rest) = text.strip_prefix("grid:") {
        let axes: Vec<Axis> = rest.split(',').map(axis_model).collect::<Option<_>>()?;
        let total = axes
            .iter()
            .try_fold(1usize, |t, a| t.checked_mul(a.n))
            .filter(|t| *t <= MAX_ICS && !coord_twice(&axes))?;
        return Some(Ics::Grid(axes, total));
    }
    let rest = text.strip_prefix("random:")?;
    let mut parts = rest.splitn(3, ':');
    let n: usize = parts
        .next()?
        .parse()
        .ok()
        .filter(|n| (1..=MAX_ICS).contains(n))?;
    let mut seed: u64 = parts.next()?.strip_prefix("seed=")?.parse().ok()?;
    let axes: Vec<Axis> = parts
        .next()?
        .strip_prefix("box=")?
        .split(',')
        .map(|a| {
            axis_model(&if a.contains(':') {
                a.to_string()
            } else {
                format!("{a}:2")
            })
        })
        .collect::<Option<_>>()?;
    if coord_twice(&axes) {
        return None;
    }
    let draws = (0..n)
        .map(|_| axes.iter().map(|_| splitmix64(&mut seed)).collect())
        .collect();
    Some(Ics::Random(axes, draws))
}

/// The indices of `len` states that are compared: all of up to 2^16, an even spread of about
/// 2^16 (and the last) of more.
fn checked(len: usize) -> impl Iterator<Item = usize> {
    (0..len)
        .step_by(len.div_ceil(1 << 16).max(1))
        .chain(len.checked_sub(1))
}

/// Asserts the parser's answer agrees with the model's: both reject (the parser with an error of
/// --ics), or both accept, with as many states, each BASE but on the axes' coordinates. Of a
/// grid, each axis' values (read off the states where the other axes are at LO) must hold as
/// `range_holds` says, and every state must combine them. Of a box, a value must be SplitMix64's
/// LO + (HI − LO)·u bit for bit (clamped to [LO, HI]) where that is finite, and otherwise finite,
/// within [LO, HI] and at u of the way to 1e-12 of the larger end.
fn ics_agrees(
    got: Result<Vec<[f64; 12]>>,
    want: Option<Ics>,
    text: &str,
) -> Option<Vec<[f64; 12]>> {
    let got = arg_result(got, "--ics", text);
    match (&got, &want) {
        (Some(got), Some(want)) => {
            assert_eq!(
                got.len(),
                want.len(),
                "`{text}`: number of initial conditions"
            );
            let base = |k: usize, axes: &[Axis]| {
                for (c, v) in got[k].iter().enumerate() {
                    let on_axis = axes.iter().any(|a| a.coord == c);
                    assert!(
                        on_axis || v.to_bits() == BASE[c].to_bits(),
                        "`{text}`: state {k} moves coordinate {c} off the base, to {v:?}"
                    );
                }
            };
            match want {
                Ics::Grid(axes, total) => {
                    // Axis j's value i is that of state i·stride_j.
                    let mut stride = vec![0; axes.len()];
                    let mut s = 1;
                    for (j, a) in axes.iter().enumerate().rev() {
                        (stride[j], s) = (s, s * a.n);
                    }
                    let values: Vec<Vec<f64>> = axes
                        .iter()
                        .zip(&stride)
                        .map(|(a, s)| (0..a.n).map(|i| got[i * s][a.coord]).collect())
                        .collect();
                    for (a, v) in axes.iter().zip(&values) {
                        range_holds(v, a.lo, a.hi, false, text);
                    }
                    for k in checked(*total) {
                        base(k, axes);
                        for ((a, v), s) in axes.iter().zip(&values).zip(&stride) {
                            let want = v[k / s % a.n];
                            assert!(
                                got[k][a.coord].to_bits() == want.to_bits(),
                                "`{text}`: state {k} has {:?} for coordinate {}, not {want:?}",
                                got[k][a.coord],
                                a.coord
                            );
                        }
                    }
                }
                Ics::Random(axes, draws) => {
                    for k in checked(draws.len()) {
                        base(k, axes);
                        for (a, &u) in axes.iter().zip(&draws[k]) {
                            let (lo, hi, x) = (a.lo, a.hi, got[k][a.coord]);
                            let ordinary = lo + (hi - lo) * u;
                            if ordinary.is_finite() {
                                let want = ordinary.clamp(lo, hi);
                                assert!(
                                    x.to_bits() == want.to_bits(),
                                    "`{text}`: state {k} has {x:?} for coordinate {}, not {want:?}",
                                    a.coord
                                );
                            } else {
                                let want = 2.0 * (lo / 2.0 * (1.0 - u) + hi / 2.0 * u);
                                let tol = 1e-12 * lo.abs().max(hi.abs());
                                assert!(
                                    x.is_finite() && lo <= x && x <= hi && (x - want).abs() <= tol,
                                    "`{text}`: state {k} has {x:?} for coordinate {}, not {want:?}",
                                    a.coord
                                );
                            }
                        }
                    }
                }
            }
        }
        (None, None) => {}
        (g, w) => panic!(
            "`{text}` gave {:?} states; the grammar says {:?}",
            g.as_ref().map(|g| g.len()),
            w.as_ref().map(|w| w.len())
        ),
    }
    got
}

/// What any set of initial conditions must be: 1..=MAX_ICS finite states.
fn ics_invariants(states: &[[f64; 12]], text: &str) {
    assert!(
        !states.is_empty() && states.len() <= MAX_ICS,
        "`{text}`: {} states",
        states.len()
    );
    if let Some(s) = states.iter().find(|s| s.iter().any(|v| !v.is_finite())) {
        panic!("`{text}` gave the non-finite state {s:?}");
    }
}

/// `I/N`, whole numbers, 0 <= I < N.
fn shard_model(text: &str) -> Option<Shard> {
    let (i, n) = text.split_once('/')?;
    let (index, count): (u32, u32) = (i.trim().parse().ok()?, n.trim().parse().ok()?);
    (index < count).then_some(Shard { index, count })
}

/// `all`, or at most MAX_DEVICES adapter indices 0..=255, comma-separated.
fn devices_model(text: &str) -> Option<Devices> {
    if text.trim() == "all" {
        return Some(Devices::All);
    }
    let v: Vec<u8> = text
        .split(',')
        .map(|t| t.trim().parse().ok())
        .collect::<Option<_>>()?;
    let mut idx = [0; MAX_DEVICES];
    idx.get_mut(..v.len())?.copy_from_slice(&v);
    Some(Devices::List {
        n: v.len() as u8,
        idx,
    })
}

/// The fields of the preset (section, key), N_b the one whole number.
const FIELDS: [(&str, &str); 14] = [
    ("bearing", "R_o"),
    ("bearing", "R_i"),
    ("bearing", "r_b"),
    ("bearing", "N_b"),
    ("bearing", "gamma"),
    ("bearing", "k_b"),
    ("rotor", "m_p"),
    ("rotor", "m_L"),
    ("rotor", "m_R"),
    ("rotor", "k"),
    ("rotor", "c_p"),
    ("rotor", "c_b"),
    ("rotor", "e"),
    ("environment", "g"),
];

/// A float field of a config.
fn float_field<'a>(c: &'a mut Config, section: &str, key: &str) -> &'a mut f64 {
    let (b, r) = (&mut c.bearing, &mut c.rotor);
    match (section, key) {
        ("bearing", "R_o") => &mut b.r_o,
        ("bearing", "R_i") => &mut b.r_i,
        ("bearing", "r_b") => &mut b.r_b,
        ("bearing", "gamma") => &mut b.gamma,
        ("bearing", "k_b") => &mut b.k_b,
        ("rotor", "m_p") => &mut r.m_p,
        ("rotor", "m_L") => &mut r.m_l,
        ("rotor", "m_R") => &mut r.m_r,
        ("rotor", "k") => &mut r.k,
        ("rotor", "c_p") => &mut r.c_p,
        ("rotor", "c_b") => &mut r.c_b,
        ("rotor", "e") => &mut r.e,
        ("environment", "g") => &mut c.environment.g,
        _ => unreachable!("{section}.{key} is not a float field"),
    }
}

/// What a config override means.
#[derive(Debug)]
enum ConfigWant {
    /// Not TOML: an error naming the source.
    Syntax,
    /// An error naming one of these fields (the parser stops at the first it meets).
    Field(BTreeSet<String>),
    Ok(Config),
}

/// The preset with every key of `user` set to its value: a known section holding known keys, a
/// number for a float (an integer read as a float), a whole number 0..=u32::MAX for N_b; the
/// result validated (lengths, masses, stiffnesses > 0, dampings and eccentricity >= 0, all
/// finite, 1..=MAX_BALLS balls, each within its PLAUSIBLE range; then R_i < R_o and a clearance
/// of at most MAX_CLEARANCE_PER_RADIUS of R_i).
fn config_model(user: &toml::Table) -> ConfigWant {
    let mut cfg = Config::preset();
    let mut bad = BTreeSet::new();
    for (section, table) in user {
        if !FIELDS.iter().any(|f| f.0 == section) {
            bad.insert(section.clone());
            continue;
        }
        let Some(table) = table.as_table() else {
            bad.insert(section.clone());
            continue;
        };
        for (key, v) in table {
            let name = format!("{section}.{key}");
            match (FIELDS.iter().any(|f| (f.0, f.1) == (section, key)), v) {
                (false, _) => {
                    bad.insert(name);
                }
                (true, toml::Value::Integer(i)) if key == "N_b" => match u32::try_from(*i) {
                    Ok(n) => cfg.bearing.n_b = n,
                    Err(_) => {
                        bad.insert(name);
                    }
                },
                (true, _) if key == "N_b" => {
                    bad.insert(name);
                }
                (true, toml::Value::Float(x)) => *float_field(&mut cfg, section, key) = *x,
                (true, toml::Value::Integer(i)) => *float_field(&mut cfg, section, key) = *i as f64,
                (true, _) => {
                    bad.insert(name);
                }
            }
        }
    }
    if !bad.is_empty() {
        return ConfigWant::Field(bad);
    }
    let (b, r) = (&cfg.bearing, &cfg.rotor);
    let positive = [
        ("bearing.R_o", b.r_o),
        ("bearing.R_i", b.r_i),
        ("bearing.r_b", b.r_b),
        ("bearing.gamma", b.gamma),
        ("bearing.k_b", b.k_b),
        ("rotor.m_p", r.m_p),
        ("rotor.m_L", r.m_l),
        ("rotor.m_R", r.m_r),
        ("rotor.k", r.k),
    ];
    let non_negative = [("rotor.c_p", r.c_p), ("rotor.c_b", r.c_b), ("rotor.e", r.e)];
    let g = cfg.environment.g;
    let invalid = positive
        .iter()
        .filter(|(_, v)| !(v.is_finite() && *v > 0.0))
        .chain(
            non_negative
                .iter()
                .filter(|(_, v)| !(v.is_finite() && *v >= 0.0)),
        )
        .map(|(name, _)| name.to_string())
        .chain((!g.is_finite()).then(|| "environment.g".to_string()))
        .chain((!(1..=MAX_BALLS).contains(&b.n_b)).then(|| "bearing.N_b".to_string()));
    let mut invalid: BTreeSet<String> = invalid.collect();
    for &(name, lo, hi, _) in PLAUSIBLE {
        let (section, key) = name.split_once('.').unwrap();
        let v = *float_field(&mut cfg.clone(), section, key);
        if v.is_finite() && !(lo..=hi).contains(&v) {
            invalid.insert(name.to_string());
        }
    }
    let (b, r_i_ok) = (&cfg.bearing, cfg.bearing.r_i < cfg.bearing.r_o);
    if invalid.is_empty() && !r_i_ok {
        invalid.insert("bearing.R_i".into());
    }
    if invalid.is_empty() && b.gamma > b.r_i * MAX_CLEARANCE_PER_RADIUS {
        invalid.insert("bearing.gamma".into());
    }
    if invalid.is_empty() {
        ConfigWant::Ok(cfg)
    } else {
        ConfigWant::Field(invalid)
    }
}

/// Asserts that `Config::from_overrides("fuzz.toml", text)` gives what `want` says: a syntax
/// error naming fuzz.toml, an error naming one of the bad fields (each part of its name in the
/// text), or the modelled config, which validates.
fn config_agrees(text: &str, want: ConfigWant) {
    match (Config::from_overrides("fuzz.toml", text), want) {
        (Err(Error::ConfigSyntax { source_name, msg }), ConfigWant::Syntax) => {
            assert_eq!(source_name, "fuzz.toml", "{text:?}: {msg}");
        }
        (Err(Error::ConfigField { field, msg }), ConfigWant::Field(bad)) => {
            assert!(
                bad.contains(&field),
                "{text:?}: the error names `{field}` ({msg}), not one of {bad:?}"
            );
            // A relation between two fields names one, which the input may have left alone.
            let relation = msg.contains("outer race radius R_o") || msg.contains("race radius R_i");
            assert!(
                relation || field.split('.').all(|part| text.contains(part)),
                "{text:?}: `{field}` is not in the input"
            );
        }
        (Ok(got), ConfigWant::Ok(cfg)) => {
            assert_eq!(got, cfg, "{text:?}");
            assert!(got.validate().is_ok(), "{text:?} gave an invalid {got:?}");
        }
        (got, want) => panic!("{text:?} gave {got:?}; the grammar says {want:?}"),
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn speeds_from_any_text(text in "\\PC{0,40}") {
        let got = agrees(parse_speeds(&text), speeds_model(&text), "--speeds", &text);
        if let Some(g) = got {
            speeds_invariants(&g, &text);
        }
    }

    #[test]
    fn speeds_from_the_grammar(
        (lo, hi) in range(), step in value(),
        sep in prop_oneof![4 => Just(":"), 1 => Just("::"), 1 => Just(",")],
    ) {
        let text = format!("{lo}{sep}{hi}:{step}");
        let got = agrees(parse_speeds(&text), speeds_model(&text), "--speeds", &text);
        if let Some(g) = got {
            speeds_invariants(&g, &text);
            prop_assert_eq!(sep, ":");
            prop_assert_eq!((Some(g.lo), Some(g.hi)), (finite(&lo), finite(&hi)));
            prop_assert_eq!(Some(g.step), finite(&step));
        }
    }

    #[test]
    fn param_from_any_text(text in "\\PC{0,40}") {
        let want = param_model(&text);
        match (arg_result(parse_param(&text), "--param", &text), want) {
            (Some(p), Some((key, values))) => param_matches(&p, &key, &values, &text),
            (None, None) => {}
            (got, want) => panic!("`{text}` gave {got:?}; the grammar says {want:?}"),
        }
    }

    #[test]
    fn param_from_the_grammar(
        key in prop_oneof![
            3 => prop::sample::select(PARAMS.iter().map(|p| p.0).collect::<Vec<_>>())
                .prop_map(str::to_string),
            1 => "[a-zA-Z_]{0,5}",
        ],
        (a, b) in range(), n in small_count(),
        list in prop::collection::vec(prop_oneof![1 => number(), 3 => plausible()], 2..5),
        form in 0..4usize,
    ) {
        let spec = match form {
            0 => a.clone(),
            1 => list.join(","),
            2 => format!("{a}..{b}:{n}"),
            _ => format!("{a}..{b}:{n}:log"),
        };
        let text = format!("{key}={spec}");
        let want = param_model(&text);
        match (arg_result(parse_param(&text), "--param", &text), want) {
            (Some(p), Some((key, values))) => {
                param_matches(&p, &key, &values, &text);
                // Where the pieces split cleanly, the values are the numbers typed (a range's
                // ends exactly).
                let (fa, fb) = (finite(&a), finite(&b));
                let v = &p.values;
                match form {
                    0 if !spec.contains("..") => {
                        prop_assert_eq!(Some(v.clone()), fa.map(|a| vec![a]));
                    }
                    1 if !spec.contains("..") => {
                        let typed: Vec<Option<f64>> = list.iter().map(|x| finite(x)).collect();
                        prop_assert_eq!(v.iter().map(|v| Some(*v)).collect::<Vec<_>>(), typed);
                    }
                    2 | 3 if spec.find("..") == Some(a.len()) => {
                        prop_assert_eq!(Some(v.len()), n.trim().parse().ok());
                        let hi = if v.len() > 1 { fb } else { fa };
                        prop_assert_eq!((Some(v[0]), Some(v[v.len() - 1])), (fa, hi), "{}", text);
                    }
                    _ => {}
                }
            }
            (None, None) => {}
            (got, want) => panic!("`{text}` gave {got:?}; the grammar says {want:?}"),
        }
    }

    #[test]
    fn ic_from_any_text(text in "\\PC{0,60}") {
        let want = text.split(',').map(finite).collect::<Option<Vec<_>>>();
        agrees(parse_ic(&text), want.and_then(|v| v.try_into().ok()), "--ic", &text);
    }

    #[test]
    fn ic_from_the_grammar(
        vals in prop_oneof![
            1 => prop::collection::vec(number(), 0..15),
            2 => prop::collection::vec(prop_oneof![1 => number(), 5 => plausible()], 12),
        ],
    ) {
        let text = vals.join(",");
        let want: Option<[f64; 12]> =
            vals.iter().map(|v| finite(v)).collect::<Option<Vec<_>>>()
                .and_then(|v| v.try_into().ok());
        let got = agrees(parse_ic(&text), want, "--ic", &text);
        if let Some(s) = got {
            prop_assert_eq!(vals.len(), 12);
            prop_assert!(s.iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn axis_from_any_text(text in "\\PC{0,40}") {
        agrees(parse_axis("--x", &text), axis_model(&text), "--x", &text);
    }

    #[test]
    fn axis_from_the_grammar(text in axis()) {
        let got = agrees(parse_axis("--y", &text), axis_model(&text), "--y", &text);
        if let Some(a) = got {
            prop_assert!(a.lo.is_finite() && a.hi.is_finite() && a.lo <= a.hi, "{:?}", a);
            prop_assert!(a.n >= 1 && a.n <= 1 << 16 && a.coord < 12, "{:?}", a);
        }
    }

    #[test]
    fn ics_from_any_text(text in "\\PC{0,60}") {
        // A file: names a file (not modelled): any error is still one of --ics.
        let r = parse_ics(&text, BASE);
        if text.starts_with("file:") {
            if let Some(states) = arg_result(r, "--ics", &text) {
                ics_invariants(&states, &text);
            }
        } else if let Some(states) = ics_agrees(r, ics_model(&text), &text) {
            ics_invariants(&states, &text);
        }
    }

    #[test]
    fn ics_from_the_grammar(
        // Counts up to the limits less often than for one axis: a grid of 2^22 states takes
        // 0.1 s to build.
        axes in prop::collection::vec(
            axis_with(prop_oneof![12 => (1u32..40).prop_map(|v| v.to_string()), 1 => count()]),
            1..3,
        ),
        n in small_count(), seed in prop_oneof![number(), any::<u64>().prop_map(|s| s.to_string())],
        form in 0..2usize,
    ) {
        let text = match form {
            0 => format!("grid:{}", axes.join(",")),
            _ => format!("random:{n}:seed={seed}:box={}", axes.join(",")),
        };
        // ics_agrees checks each state against the axes (only their coordinates off BASE).
        if let Some(got) = ics_agrees(parse_ics(&text, BASE), ics_model(&text), &text) {
            ics_invariants(&got, &text);
        }
    }

    #[test]
    fn config_from_any_text(text in "\\PC{0,80}") {
        let want = match text.parse::<toml::Table>() {
            Ok(user) => config_model(&user),
            Err(_) => ConfigWant::Syntax,
        };
        config_agrees(&text, want);
    }

    #[test]
    fn config_from_the_grammar(
        entries in prop::collection::vec(prop_oneof![
            // A field of the preset with a plausible value (an integer where N_b is right).
            3 => (
                prop::sample::select(FIELDS.to_vec()),
                prop_oneof![
                    (1e-6f64..1e3).prop_map(|v| format!("{v:e}")),
                    (1i64..=MAX_BALLS as i64).prop_map(|v| v.to_string()),
                ],
            ).prop_map(|((s, k), v)| (s.to_string(), k.to_string(), v)),
            1 => (
                prop_oneof![
                    prop::sample::select(vec!["bearing", "rotor", "environment"])
                        .prop_map(str::to_string),
                    "[a-z]{0,6}",
                ],
                prop_oneof![
                    prop::sample::select(FIELDS.iter().map(|f| f.1).collect::<Vec<_>>())
                        .prop_map(str::to_string),
                    "[a-zA-Z_]{1,5}",
                ],
                prop_oneof![
                    number().prop_filter("TOML needs a value", |v| !v.trim().is_empty()),
                    (-5i64..5_000_000_000).prop_map(|v| v.to_string()),
                    Just("\"text\"".to_string()),
                    Just("[1, 2]".to_string()),
                    Just("true".to_string()),
                ],
            ),
        ], 0..6),
        grouped in prop::bool::weighted(0.75),
    ) {
        // One [section] header per entry, or one per section with its keys in turn. TOML itself
        // refuses a table or key given twice: a repeated override is a syntax error.
        let mut text = String::new();
        let mut sections: Vec<&str> = Vec::new();
        for (section, _, _) in &entries {
            if !grouped || !sections.contains(&section.as_str()) {
                sections.push(section);
            }
        }
        let mut twice = sections.iter().enumerate().any(|(i, s)| sections[..i].contains(s));
        if grouped {
            for s in &sections {
                text += &format!("[{s}]\n");
                for (_, key, value) in entries.iter().filter(|e| e.0 == *s) {
                    text += &format!("{key} = {value}\n");
                }
            }
            twice = entries.iter().enumerate().any(|(i, e)| {
                entries[..i].iter().any(|f| (&f.0, &f.1) == (&e.0, &e.1))
            });
        } else {
            for (section, key, value) in &entries {
                text += &format!("[{section}]\n{key} = {value}\n");
            }
        }
        let mut user = toml::Table::new();
        let mut syntax = twice;
        for (section, key, value) in &entries {
            let v = format!("v = {value}").parse::<toml::Table>().ok()
                .and_then(|t| t.get("v").cloned());
            syntax |= section.is_empty() || v.is_none();
            let table = user.entry(section).or_insert(toml::Table::new().into());
            if let (Some(v), toml::Value::Table(t)) = (v, table) {
                t.insert(key.clone(), v);
            }
        }
        config_agrees(&text, if syntax { ConfigWant::Syntax } else { config_model(&user) });
    }

    #[test]
    fn shard_from_any_text(text in "\\PC{0,20}") {
        let got = agrees(parse_shard(&text), shard_model(&text), "--shard", &text);
        if let Some(s) = got {
            prop_assert!(s.index < s.count, "{} gave {:?}", text, s);
        }
    }

    #[test]
    fn shard_from_the_grammar(
        i in small_count(), n in small_count(),
        sep in prop_oneof![3 => Just("/"), 1 => Just("//"), 1 => Just(":"), 1 => Just("")],
    ) {
        let text = format!("{i}{sep}{n}");
        let got = agrees(parse_shard(&text), shard_model(&text), "--shard", &text);
        if let Some(s) = got {
            prop_assert!(s.index < s.count, "{} gave {:?}", text, s);
            let typed = (sep, i.parse().ok(), n.parse().ok());
            prop_assert_eq!(typed, ("/", Some(s.index), Some(s.count)));
        }
    }

    #[test]
    fn shard_from_slurm_variables(
        (id, min, n) in prop_oneof![
            // An array job: MIN, COUNT and an ID about the array's ends.
            3 => (0u32..1000, 0u32..50, -3i64..53).prop_map(|(min, n, k)| {
                let id = (min as i64 + k).max(0);
                (Some(id.to_string()), Some(min.to_string()), Some(n.to_string()))
            }),
            // Any of the three unset or not a whole number.
            1 => (
                prop::option::of(small_count()),
                prop::option::of(small_count()),
                prop::option::of(small_count()),
            ),
        ],
    ) {
        let var = |k: &str| match k {
            "SLURM_ARRAY_TASK_ID" => id.clone(),
            "SLURM_ARRAY_TASK_MIN" => min.clone(),
            "SLURM_ARRAY_TASK_COUNT" => n.clone(),
            _ => None,
        };
        // Each variable read in turn (ID, MIN, COUNT), the first unset or not a whole number
        // named; an ID outside the array names the ID.
        let num = |v: &Option<String>| v.as_ref().and_then(|v| v.trim().parse::<u32>().ok());
        let want = match (id.is_some(), num(&id), num(&min), num(&n)) {
            (false, ..) => Ok(None),
            (true, None, ..) => Err("SLURM_ARRAY_TASK_ID"),
            (true, _, None, _) => Err("SLURM_ARRAY_TASK_MIN"),
            (true, _, _, None) => Err("SLURM_ARRAY_TASK_COUNT"),
            (true, Some(i), Some(m), Some(c)) if i < m || i - m >= c => Err("SLURM_ARRAY_TASK_ID"),
            (true, Some(i), Some(m), Some(c)) => Ok(Some(Shard { index: i - m, count: c })),
        };
        match (shard_from_slurm(var), want) {
            (Ok(got), Ok(want)) => prop_assert_eq!(got, want),
            (Err(Error::InvalidArg { arg, msg }), Err(want)) => {
                prop_assert_eq!(arg, want, "{}", msg);
            }
            (got, want) => panic!("{id:?} {min:?} {n:?} gave {got:?}; the grammar says {want:?}"),
        }
    }

    #[test]
    fn devices_from_any_text(text in "\\PC{0,30}") {
        agrees(parse_devices(&text), devices_model(&text), "--devices", &text);
    }

    #[test]
    fn devices_from_the_grammar(
        list in prop::collection::vec(
            prop_oneof![4 => (0u32..256).prop_map(|v| v.to_string()), 1 => count()],
            0..20,
        ),
        all in prop::bool::weighted(0.1),
    ) {
        let text = if all { "all".to_string() } else { list.join(",") };
        let got = agrees(parse_devices(&text), devices_model(&text), "--devices", &text);
        if let (Some(Devices::List { n, idx }), false) = (got, all) {
            let typed: Vec<u8> = list.iter().map(|t| t.parse().unwrap()).collect();
            prop_assert_eq!(&idx[..n as usize], &typed[..]);
        }
    }
}

// ---- Fixed bugs -------------------------------------------------------------------------------
// Found by the properties above and reported with issue 17; fixed since, and held here as the
// examples that showed them.

/// Ranges of finite ends near f64::MAX (whose LO·(N−1−i) + HI·i, HI − LO or HI/LO overflow) give
/// finite values within [LO, HI], their ends exact: --param linear and log, a grid axis and a box.
#[test]
fn huge_finite_ranges_give_finite_values() {
    let within = |v: &[f64], lo: f64, hi: f64| {
        let last = *v.last().unwrap();
        v.iter().all(|x| x.is_finite() && lo <= *x && *x <= hi) && v[0] == lo && last == hi
    };
    let lin = parse_param("m_p=-1e308..1.7e308:5").unwrap().values;
    let log = parse_param("k=1e-320..1e308:7:log").unwrap().values;
    let grid: Vec<f64> = parse_ics("grid:x_R=-1e308..1e308:5", BASE)
        .unwrap()
        .iter()
        .map(|s| s[0])
        .collect();
    assert!(
        within(&lin, -1e308, 1.7e308)
            && within(&log, 1e-320, 1e308)
            && within(&grid, -1e308, 1e308),
        "{lin:?} {log:?} {grid:?}"
    );
    assert!(lin.windows(2).all(|w| w[0] < w[1]) && log.windows(2).all(|w| w[0] < w[1]));
    assert_eq!(grid[2], 0.0);
    let boxed = parse_ics("random:1000:seed=7:box=x_R=-1e308..1.7e308", BASE).unwrap();
    assert!(
        boxed
            .iter()
            .all(|s| s[0].is_finite() && (-1e308..=1.7e308).contains(&s[0])),
        "a box state outside its range"
    );
}

/// A linear --param range and a grid axis end on LO and HI exactly, and a range of one value
/// gives that value only (interpolating 0.1 with 0.1 in thirds gives 0.10000000000000002).
#[test]
fn range_ends_are_exact() {
    let lin = parse_param("m_p=0.001..7107.079169952041:12")
        .unwrap()
        .values;
    let grid = parse_ics("grid:x_R=-5936.153818305136..0.001:2", BASE).unwrap();
    assert_eq!((lin[11], grid[1][0]), (7107.079169952041, 0.001));
    let one = parse_param("m_p=0.1..0.1:4").unwrap().values;
    let grid: Vec<f64> = parse_ics("grid:x_R=0.1..0.1:4", BASE)
        .unwrap()
        .iter()
        .map(|s| s[0])
        .collect();
    assert_eq!((one, grid), (vec![0.1; 4], vec![0.1; 4]));
}

/// The `InvalidArg` message of `r`, which must be an error of option `arg`.
fn refusal<T: Debug>(r: Result<T>, arg: &str) -> String {
    match r {
        Err(Error::InvalidArg { arg: a, msg }) if a == arg => msg,
        r => panic!("expected an InvalidArg of {arg}, got {r:?}"),
    }
}

/// A range of three dots (`0...5`, once read as 0..0.5) is refused in --param and in an axis of
/// --x/--y or --ics, naming `...`; so is an --ics grid or box naming one coordinate twice (under
/// either of its names), naming the coordinate.
#[test]
fn three_dots_and_a_coordinate_given_twice_are_refused() {
    for msg in [
        refusal(parse_param("m_p=0...5:3"), "--param"),
        refusal(parse_param("k=1...5:3:log"), "--param"),
        refusal(parse_axis("--x", "x_p=0...5:3"), "--x"),
        refusal(parse_axis("--y", "vy_p=-1....5:9"), "--y"),
        refusal(parse_ics("grid:x_p=0...5:3", BASE), "--ics"),
        refusal(parse_ics("random:4:seed=1:box=x_p=0...5", BASE), "--ics"),
    ] {
        assert!(msg.contains("..."), "{msg}");
    }
    for text in [
        "grid:x_p=0..1:2,y_p=0..1:2,x_p=2..3:2",
        "grid:x_p=0..1:2,x_p_m=0..1:3",
        "random:4:seed=1:box=x_p=0..1,x_p_m=2..3",
    ] {
        let msg = refusal(parse_ics(text, BASE), "--ics");
        assert!(
            msg.contains("coordinate x_p is given twice"),
            "`{text}`: {msg}"
        );
    }
    // Two dots with a decimal point on either side are still a range.
    assert_eq!(parse_param("m_p=0.5..1.:2").unwrap().values, vec![0.5, 1.0]);
}
