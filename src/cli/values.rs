//! Parsing of user values into spec values, each error naming its option: speed grids, full
//! initial states, grid axes, initial-condition sets (grid, seeded random, CSV file), shards
//! (also from a Slurm array's variables) and GPU device lists.

use crate::commands::spec::{MAX_INSTANCES, MAX_SPEED_RAD_S, ParamSweep, SpeedGrid};
use crate::engine::backend::{Devices, MAX_DEVICES};
use crate::error::{Error, Result};
use crate::integrate::ensemble::{Axis, grid_value};
use crate::model::config::PARAMS;
use crate::model::equations::{DIM, STATE_COLUMNS, State, coord_index};
use crate::report::parts::Shard;

/// Parses `LO:HI:STEP`. HI is included when it lies on the grid (to 1e-9 of a step).
pub fn parse_speeds(text: &str) -> Result<SpeedGrid> {
    let bad = |m: String| Error::arg("--speeds", m);
    let parts: Vec<&str> = text.split(':').collect();
    if parts.len() != 3 {
        return Err(bad(format!("expected LO:HI:STEP in rad/s, got `{text}`")));
    }
    let num = |name: &str, s: &str| -> Result<f64> {
        let v: f64 = s
            .trim()
            .parse()
            .map_err(|_| bad(format!("{name} `{s}` is not a number")))?;
        if !v.is_finite() {
            return Err(bad(format!("{name} must be finite, got {s}")));
        }
        Ok(v)
    };
    let (lo, hi, step) = (
        num("LO", parts[0])?,
        num("HI", parts[1])?,
        num("STEP", parts[2])?,
    );
    if lo <= 0.0 {
        return Err(bad(format!("LO must be > 0 rad/s, got {lo}")));
    }
    if hi > MAX_SPEED_RAD_S {
        return Err(bad(format!(
            "HI {hi} rad/s is above the fastest shaft speed taken, {MAX_SPEED_RAD_S:e} rad/s"
        )));
    }
    if lo > hi {
        return Err(bad(format!("empty range: LO {lo} > HI {hi}")));
    }
    if step <= 0.0 {
        return Err(bad(format!("STEP must be > 0, got {step}")));
    }
    let n = ((hi - lo) / step + 1e-9).floor() + 1.0;
    if n > MAX_INSTANCES as f64 {
        return Err(bad(format!(
            "{n:.3e} speeds is more than the {MAX_INSTANCES} instances a sweep can hold"
        )));
    }
    Ok(SpeedGrid {
        lo,
        hi,
        step,
        count: n as usize,
    })
}

/// Most values one --param may list.
pub const MAX_PARAM_VALUES: usize = 1 << 20;

/// Parses `NAME=SPEC` of `--param`: NAME a numeric config key (PARAMS), SPEC one of `V`,
/// `V1,V2,…`, `LO..HI:N` (N evenly spaced, both ends included) or `LO..HI:N:log` (N evenly
/// spaced in log, LO > 0). The values' physical ranges are checked against the config later.
pub fn parse_param(text: &str) -> Result<ParamSweep> {
    let bad = |m: String| Error::arg("--param", m);
    let (key, spec) = text
        .split_once('=')
        .ok_or_else(|| bad(format!("expected NAME=SPEC, got `{text}`")))?;
    let key = key.trim();
    if !PARAMS.iter().any(|p| p.0 == key) {
        let known: Vec<&str> = PARAMS.iter().map(|p| p.0).collect();
        return Err(bad(format!(
            "unknown parameter `{key}` (one of {})",
            known.join(", ")
        )));
    }
    let num = |s: &str| -> Result<f64> {
        let v: f64 = s
            .trim()
            .parse()
            .map_err(|_| bad(format!("{key}: `{s}` is not a number")))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(bad(format!("{key}: `{s}` must be finite")))
        }
    };
    let values = match spec.split_once("..") {
        None => spec.split(',').map(num).collect::<Result<Vec<f64>>>()?,
        Some((_, rest)) if rest.starts_with('.') => {
            return Err(bad(format!(
                "{key}: `{spec}` has `...`; a range is LO..HI:N"
            )));
        }
        Some((lo, rest)) => {
            let parts: Vec<&str> = rest.split(':').collect();
            let log = match parts.get(2) {
                None => false,
                Some(&"log") => true,
                Some(other) => {
                    return Err(bad(format!(
                        "{key}: expected `log` after the count, got `{other}`"
                    )));
                }
            };
            if parts.len() < 2 || parts.len() > 3 {
                return Err(bad(format!(
                    "{key}: expected LO..HI:N or LO..HI:N:log, got `{spec}`"
                )));
            }
            let (lo, hi) = (num(lo)?, num(parts[0])?);
            let n: usize = parts[1]
                .trim()
                .parse()
                .map_err(|_| bad(format!("{key}: `{}` is not a count", parts[1])))?;
            if n == 0 || n > MAX_PARAM_VALUES {
                return Err(bad(format!(
                    "{key}: count must be 1..={MAX_PARAM_VALUES}, got {n}"
                )));
            }
            if lo > hi {
                return Err(bad(format!("{key}: empty range {lo}..{hi}")));
            }
            if log && lo <= 0.0 {
                return Err(bad(format!("{key}: a log range needs LO > 0, got {lo}")));
            }
            let m = (n.max(2) - 1) as f64;
            let geo = |i: usize| {
                if n == 1 || i == 0 || i == n - 1 {
                    return grid_value(lo, hi, i, n);
                }
                let t = i as f64 / m;
                let v = lo * (hi / lo).powf(t);
                // HI/LO overflows for ends far apart (1e-320..1): interpolate the logarithms.
                let v = if v.is_finite() {
                    v
                } else {
                    (lo.ln() + (hi.ln() - lo.ln()) * t).exp()
                };
                v.clamp(lo, hi)
            };
            (0..n)
                .map(|i| {
                    if log {
                        geo(i)
                    } else {
                        grid_value(lo, hi, i, n)
                    }
                })
                .collect()
        }
    };
    Ok(ParamSweep {
        key: key.to_string(),
        values,
    })
}

/// Parses every `--param`, refusing a parameter given twice.
pub fn parse_params(texts: &[String]) -> Result<Vec<ParamSweep>> {
    let params: Vec<ParamSweep> = texts
        .iter()
        .map(|t| parse_param(t))
        .collect::<Result<_>>()?;
    for (i, p) in params.iter().enumerate() {
        if params[..i].iter().any(|q| q.key == p.key) {
            return Err(Error::arg("--param", format!("{} is given twice", p.key)));
        }
    }
    Ok(params)
}

/// Parses a full initial state `x_R,y_R,x_p,y_p,x_L,y_L,vx_R,vy_R,vx_p,vy_p,vx_L,vy_L` (SI).
pub fn parse_ic(text: &str) -> Result<State<f64>> {
    let vals: Vec<&str> = text.split(',').collect();
    if vals.len() != DIM {
        return Err(Error::arg(
            "--ic",
            format!(
                "expected {DIM} comma-separated values (m, m/s), got {}",
                vals.len()
            ),
        ));
    }
    let mut s = [0.0f64; DIM];
    for (i, v) in vals.iter().enumerate() {
        let name = STATE_COLUMNS[i];
        s[i] = v
            .trim()
            .parse()
            .map_err(|_| Error::arg("--ic", format!("{name} `{v}` is not a number")))?;
        if !s[i].is_finite() {
            return Err(Error::arg(
                "--ic",
                format!("{name} must be finite, got {v}"),
            ));
        }
    }
    Ok(s)
}

/// Parses one axis `COORD=LO..HI:N` of option `arg`.
pub fn parse_axis(arg: &str, text: &str) -> Result<Axis> {
    let bad = |m: String| Error::arg(arg, m);
    let (name, rest) = text
        .split_once('=')
        .ok_or_else(|| bad(format!("expected COORD=LO..HI:N, got `{text}`")))?;
    let coord = coord_index(name).ok_or_else(|| {
        bad(format!(
            "unknown coordinate `{name}` (one of x_R, y_R, x_p, y_p, x_L, y_L, vx_R, …)"
        ))
    })?;
    let (range, n) = rest
        .rsplit_once(':')
        .ok_or_else(|| bad(format!("`{text}`: missing :N")))?;
    let (lo, hi) = range
        .split_once("..")
        .ok_or_else(|| bad(format!("`{text}`: expected LO..HI")))?;
    if hi.starts_with('.') {
        return Err(bad(format!(
            "`{text}` has `...`; an axis is COORD=LO..HI:N"
        )));
    }
    let num = |s: &str| -> Result<f64> {
        let v: f64 = s
            .trim()
            .parse()
            .map_err(|_| bad(format!("`{s}` is not a number")))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(bad(format!("`{s}` must be finite")))
        }
    };
    let n: usize = n
        .trim()
        .parse()
        .map_err(|_| bad(format!("`{n}` is not a count")))?;
    if n == 0 || n > 1 << 16 {
        return Err(bad(format!("count must be 1..=65536, got {n}")));
    }
    let (lo, hi) = (num(lo)?, num(hi)?);
    if lo > hi {
        return Err(bad(format!("empty range {lo}..{hi}")));
    }
    Ok(Axis { coord, lo, hi, n })
}

/// SplitMix64: a tiny, fully specified generator, so that `seed=7` gives the same initial
/// conditions in every version of this program (a general-purpose RNG crate may change streams).
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1) with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Most initial conditions one spec may produce.
pub const MAX_ICS: usize = 1 << 22;

fn bad_ics(m: String) -> Error {
    Error::arg("--ics", m)
}

/// Parses `grid:AXIS,AXIS…`, `random:N:seed=S:box=AXIS,AXIS…` (AXIS = COORD=LO..HI, the count
/// ignored if given) or `file:PATH` (CSV with a header of coordinate names) on top of `base`.
pub fn parse_ics(text: &str, base: State<f64>) -> Result<Vec<State<f64>>> {
    if let Some(rest) = text.strip_prefix("grid:") {
        return grid_ics(rest, base);
    }
    if let Some(rest) = text.strip_prefix("random:") {
        return random_ics(text, rest, base);
    }
    if let Some(path) = text.strip_prefix("file:") {
        return file_ics(path, base);
    }
    Err(bad_ics(format!(
        "expected grid:…, random:… or file:…, got `{text}`"
    )))
}

/// Every combination of the axes' values; the last axis varies fastest.
fn grid_ics(axes: &str, base: State<f64>) -> Result<Vec<State<f64>>> {
    let axes: Vec<Axis> = axes
        .split(',')
        .map(|a| parse_axis("--ics", a))
        .collect::<Result<_>>()?;
    distinct_coords(&axes)?;
    let total: usize = axes
        .iter()
        .try_fold(1usize, |acc, a| acc.checked_mul(a.n))
        .filter(|t| *t <= MAX_ICS)
        .ok_or_else(|| bad_ics(format!("more than {MAX_ICS} initial conditions")))?;
    let mut out = Vec::with_capacity(total);
    for k in 0..total {
        let mut s = base;
        let mut r = k;
        for a in axes.iter().rev() {
            s[a.coord] = a.value(r % a.n);
            r /= a.n;
        }
        out.push(s);
    }
    Ok(out)
}

/// `N:seed=S:box=AXIS,…`: N states uniform in the box, from SplitMix64 seeded with S.
fn random_ics(text: &str, rest: &str, base: State<f64>) -> Result<Vec<State<f64>>> {
    let mut parts = rest.splitn(3, ':');
    let n: usize = parts
        .next()
        .unwrap_or("")
        .parse()
        .map_err(|_| bad_ics(format!("`{text}`: expected random:N:seed=S:box=…")))?;
    if n == 0 || n > MAX_ICS {
        return Err(bad_ics(format!("count must be 1..={MAX_ICS}, got {n}")));
    }
    let seed: u64 = parts
        .next()
        .and_then(|p| p.strip_prefix("seed="))
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| bad_ics(format!("`{text}`: expected seed=S after the count")))?;
    let boxed = parts
        .next()
        .and_then(|p| p.strip_prefix("box="))
        .ok_or_else(|| bad_ics(format!("`{text}`: expected box=COORD=LO..HI,…")))?;
    let axes: Vec<Axis> = boxed
        .split(',')
        .map(|a| {
            parse_axis(
                "--ics",
                &if a.contains(':') {
                    a.to_string()
                } else {
                    format!("{a}:2")
                },
            )
        })
        .collect::<Result<_>>()?;
    distinct_coords(&axes)?;
    let mut rng = SplitMix64(seed);
    Ok((0..n)
        .map(|_| {
            let mut s = base;
            for a in &axes {
                let u = rng.next_f64();
                // LO + (HI − LO)·u is the stream every version gives a seed; only where HI − LO
                // overflows (ends near ±1e308) is it taken apart.
                let v = a.lo + (a.hi - a.lo) * u;
                let v = if v.is_finite() {
                    v
                } else {
                    a.lo * (1.0 - u) + a.hi * u
                };
                s[a.coord] = v.clamp(a.lo, a.hi);
            }
            s
        })
        .collect())
}

/// Refuses a set of axes that names one coordinate twice (which of the two would win?).
fn distinct_coords(axes: &[Axis]) -> Result<()> {
    for (i, a) in axes.iter().enumerate() {
        if axes[..i].iter().any(|b| b.coord == a.coord) {
            return Err(bad_ics(format!(
                "coordinate {} is given twice",
                STATE_COLUMNS[a.coord]
                    .trim_end_matches("_m_s")
                    .trim_end_matches("_m")
            )));
        }
    }
    Ok(())
}

/// A CSV file whose header names state coordinates; the others come from `base`.
/// Largest `--ics file:` read (4·2²⁰ rows of twelve coordinates fit in it), and its longest
/// header line: a file, pipe or device without end is refused when the limit is reached, not
/// read into memory.
pub const MAX_ICS_FILE_BYTES: u64 = 1 << 30;
const MAX_ICS_HEADER_BYTES: u64 = 1 << 16;

/// At most `n` characters of `text`, for echoing a value from a user's file.
fn clip(text: &str, n: usize) -> String {
    match text.char_indices().nth(n) {
        Some((i, _)) => format!("{}… ({} bytes)", &text[..i], text.len()),
        None => text.to_string(),
    }
}

fn file_ics(path: &str, base: State<f64>) -> Result<Vec<State<f64>>> {
    use std::io::{BufRead, Read};
    let bad = |e: &dyn std::fmt::Display| bad_ics(format!("{path}: {e}"));
    let file = crate::files::open_regular(std::path::Path::new(path), crate::files::Links::Follow)
        .map_err(|e| bad(&e))?;
    let mut input = std::io::BufReader::new(file.take(MAX_ICS_FILE_BYTES + 1));
    let mut head = Vec::new();
    (&mut input)
        .take(MAX_ICS_HEADER_BYTES)
        .read_until(b'\n', &mut head)
        .map_err(|e| bad(&e))?;
    if head.last() != Some(&b'\n') && head.len() as u64 >= MAX_ICS_HEADER_BYTES {
        return Err(bad(&format!(
            "its first line (the header) is longer than {MAX_ICS_HEADER_BYTES} bytes"
        )));
    }
    let header = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(head.as_slice())
        .records()
        .next()
        .transpose()
        .map_err(|e| bad(&e))?
        .ok_or_else(|| bad(&"it is empty (a header of coordinate names comes first)"))?;
    let mut cols: Vec<usize> = Vec::new();
    for h in header.iter() {
        let c = coord_index(h).ok_or_else(|| bad(&format!("unknown column `{}`", clip(h, 40))))?;
        if cols.contains(&c) {
            return Err(bad(&format!("column `{h}` appears twice")));
        }
        cols.push(c);
    }
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(input);
    let mut out = Vec::new();
    for (line, rec) in rdr.records().enumerate() {
        let rec = rec.map_err(|e| bad(&e))?;
        if rec
            .position()
            .is_some_and(|p| p.byte() + head.len() as u64 > MAX_ICS_FILE_BYTES)
        {
            break;
        }
        if rec.len() != cols.len() {
            return Err(bad_ics(format!(
                "{path} line {}: {} fields, the header names {}",
                line + 2,
                rec.len(),
                cols.len()
            )));
        }
        let mut s = base;
        for (c, v) in cols.iter().zip(rec.iter()) {
            let not_finite = || {
                bad_ics(format!(
                    "{path} line {}: `{}` is not a finite number",
                    line + 2,
                    clip(v, 40)
                ))
            };
            s[*c] = v
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(not_finite)?;
        }
        out.push(s);
        if out.len() > MAX_ICS {
            return Err(bad(&format!("more than {MAX_ICS} initial conditions")));
        }
    }
    if rdr.position().byte() + head.len() as u64 > MAX_ICS_FILE_BYTES {
        return Err(bad(&format!(
            "larger than the limit of {MAX_ICS_FILE_BYTES} bytes"
        )));
    }
    if out.is_empty() {
        return Err(bad(&"no initial conditions"));
    }
    Ok(out)
}

/// Parses `--shard I/N`: shard I (from 0) of N.
pub fn parse_shard(text: &str) -> Result<Shard> {
    let bad = |m: String| Error::arg("--shard", m);
    let (i, n) = text.split_once('/').ok_or_else(|| {
        bad(format!(
            "expected I/N (shard I of N, I from 0), got `{text}`"
        ))
    })?;
    let i: u32 = i
        .trim()
        .parse()
        .map_err(|_| bad(format!("I `{i}` is not a whole number")))?;
    let n: u32 = n
        .trim()
        .parse()
        .map_err(|_| bad(format!("N `{n}` is not a whole number")))?;
    if n == 0 || i >= n {
        return Err(bad(format!("needs 0 <= I < N, got {i}/{n}")));
    }
    Ok(Shard { index: i, count: n })
}

/// The shard of a Slurm array task: SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN of
/// SLURM_ARRAY_TASK_COUNT, read through `var`; None outside an array job.
pub fn shard_from_slurm(var: impl Fn(&str) -> Option<String>) -> Result<Option<Shard>> {
    let Some(id) = var("SLURM_ARRAY_TASK_ID") else {
        return Ok(None);
    };
    let num = |name: &str, v: Option<String>| -> Result<u32> {
        let v = v.ok_or_else(|| {
            Error::arg(
                name,
                "unset while SLURM_ARRAY_TASK_ID is set (an array job sets both)",
            )
        })?;
        v.trim()
            .parse()
            .map_err(|_| Error::arg(name, format!("`{v}` is not a whole number")))
    };
    let id = num("SLURM_ARRAY_TASK_ID", Some(id))?;
    let min = num("SLURM_ARRAY_TASK_MIN", var("SLURM_ARRAY_TASK_MIN"))?;
    let count = num("SLURM_ARRAY_TASK_COUNT", var("SLURM_ARRAY_TASK_COUNT"))?;
    if id < min || id - min >= count {
        return Err(Error::arg(
            "SLURM_ARRAY_TASK_ID",
            format!(
                "{id} is outside the array's {count} tasks from {min} (gpusweep's shards need a \
                    contiguous array, e.g. --array=0-{})",
                count.saturating_sub(1)
            ),
        ));
    }
    Ok(Some(Shard {
        index: id - min,
        count,
    }))
}

/// Parses `--devices all` or `--devices N,M,…` (adapter indices from 0, GPUs before CPU
/// drivers; an index given twice opens that adapter as two devices).
pub fn parse_devices(text: &str) -> Result<Devices> {
    if text.trim() == "all" {
        return Ok(Devices::All);
    }
    let mut v = Vec::new();
    for t in text.split(',') {
        let i: u8 = t.trim().parse().map_err(|_| {
            Error::arg(
                "--devices",
                format!("expected all or adapter indices N,M,… (0..255), got `{t}` in `{text}`"),
            )
        })?;
        v.push(i);
    }
    if v.len() > MAX_DEVICES {
        return Err(Error::arg(
            "--devices",
            format!("at most {MAX_DEVICES} devices, got {}", v.len()),
        ));
    }
    Ok(Devices::list(&v))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::equations::DIM;

    #[test]
    fn grid_random_and_errors() {
        let g = parse_ics("grid:x_p=-60e-6..60e-6:3,y_p=0..1e-5:2", [0.0; DIM]).unwrap();
        assert_eq!(g.len(), 6);
        assert_eq!((g[0][2], g[0][3]), (-60e-6, 0.0));
        assert_eq!((g[1][2], g[1][3]), (-60e-6, 1e-5));
        assert_eq!(g[5][2], 60e-6);
        let a = parse_ics(
            "random:5:seed=7:box=x_p=-1e-5..1e-5,vy_p=0..0.1",
            [0.0; DIM],
        )
        .unwrap();
        let b = parse_ics(
            "random:5:seed=7:box=x_p=-1e-5..1e-5,vy_p=0..0.1",
            [0.0; DIM],
        )
        .unwrap();
        assert_eq!(a, b);
        assert!(
            a.iter()
                .all(|s| s[2].abs() <= 1e-5 && (0.0..0.1).contains(&s[9]))
        );
        assert_ne!(a[0], a[1]);
        assert_eq!(coord_index("vy_L"), Some(11));
        assert_eq!(coord_index("x_p_m"), Some(2));
        for (t, want) in [
            ("grid:q=0..1:2", "unknown coordinate"),
            ("grid:x_p=1..0:2", "empty range"),
            ("grid:x_p=0..1:0", "count"),
            ("nope", "expected grid"),
        ] {
            let e = parse_ics(t, [0.0; DIM]).unwrap_err().to_string();
            assert!(e.contains("--ics") && e.contains(want), "{t}: {e}");
        }
    }

    #[test]
    fn speed_grid_is_inclusive_and_validated() {
        let g = parse_speeds("1700:2500:0.5").unwrap();
        assert_eq!(g.count, 1601);
        assert_eq!(g.speed(1600), 2500.0);
        assert_eq!(parse_speeds("1:2:0.3").unwrap().count, 4);
        assert_eq!(parse_speeds("2000:2000:1").unwrap().count, 1);
        for (t, want) in [
            ("2500:1700:0.5", "empty range"),
            ("1700:2500:0", "STEP must be > 0"),
            ("1700:2500:-1", "STEP must be > 0"),
            ("0:2500:1", "LO must be > 0"),
            ("1700:2500", "LO:HI:STEP"),
            ("a:2:1", "LO `a`"),
            ("1:inf:1", "HI must be finite"),
            ("1:1e6:1e-5", "instances a sweep can hold"),
            ("1e300:1e301:1e299", "fastest shaft speed"),
        ] {
            let e = parse_speeds(t).unwrap_err().to_string();
            assert!(e.contains("--speeds") && e.contains(want), "{t}: {e}");
        }
    }

    #[test]
    fn param_specs_give_their_values_and_errors_name_the_parameter() {
        assert_eq!(
            parse_param("gamma=20e-6").unwrap(),
            ParamSweep {
                key: "gamma".into(),
                values: vec![20e-6]
            }
        );
        assert_eq!(
            parse_param("c_b=500,1050,2000").unwrap().values,
            [500.0, 1050.0, 2000.0]
        );
        assert_eq!(
            parse_param("e=1e-5..3e-5:3").unwrap().values,
            [1e-5, 2e-5, 3e-5]
        );
        let log = parse_param("k=1e6..1e8:3:log").unwrap().values;
        assert!(
            (log[1] - 1e7).abs() < 1e-6 && log[0] == 1e6 && (log[2] - 1e8).abs() < 1e-4,
            "{log:?}"
        );
        assert_eq!(parse_param("N_b=7..9:3").unwrap().values, [7.0, 8.0, 9.0]);
        for (t, want) in [
            ("mass=1", "unknown parameter `mass`"),
            ("gamma", "NAME=SPEC"),
            ("gamma=x", "gamma: `x` is not a number"),
            ("gamma=2..1:3", "empty range"),
            ("gamma=1..2:0", "count must be"),
            ("k=0..1e8:3:log", "LO > 0"),
            ("k=1..2:3:lin", "expected `log`"),
            ("e=inf", "must be finite"),
        ] {
            let e = parse_param(t).unwrap_err().to_string();
            assert!(e.contains("--param") && e.contains(want), "{t}: {e}");
        }
        let twice = parse_params(&["e=1e-5".into(), "e=2e-5".into()])
            .unwrap_err()
            .to_string();
        assert!(twice.contains("e is given twice"), "{twice}");
    }

    #[test]
    fn ic_parsing_names_the_component() {
        assert_eq!(parse_ic("0,0,1e-6,0,0,0,0,0,0,0,0,0.5").unwrap()[2], 1e-6);
        assert!(
            parse_ic("0,0")
                .unwrap_err()
                .to_string()
                .contains("12 comma-separated")
        );
        assert!(
            parse_ic("0,0,x,0,0,0,0,0,0,0,0,0")
                .unwrap_err()
                .to_string()
                .contains("x_p_m")
        );
        assert!(
            parse_ic("0,0,0,0,0,0,0,0,0,0,0,nan")
                .unwrap_err()
                .to_string()
                .contains("vy_L_m_s")
        );
    }

    #[test]
    fn shards_from_the_option_and_from_a_slurm_array() {
        assert_eq!(parse_shard("2/3").unwrap(), Shard { index: 2, count: 3 });
        for bad in ["3/3", "0/0", "1", "a/2", "-1/2"] {
            assert!(
                parse_shard(bad)
                    .unwrap_err()
                    .to_string()
                    .contains("--shard"),
                "{bad}"
            );
        }
        let env = |id: &'static str, min: &'static str, n: &'static str| {
            move |k: &str| match k {
                "SLURM_ARRAY_TASK_ID" => Some(id.to_string()),
                "SLURM_ARRAY_TASK_MIN" => Some(min.to_string()),
                "SLURM_ARRAY_TASK_COUNT" => Some(n.to_string()),
                _ => None,
            }
        };
        assert_eq!(
            shard_from_slurm(env("12", "10", "3")).unwrap(),
            Some(Shard { index: 2, count: 3 })
        );
        assert_eq!(shard_from_slurm(|_| None).unwrap(), None);
        let e = shard_from_slurm(env("13", "10", "3"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("SLURM_ARRAY_TASK_ID") && e.contains("contiguous"),
            "{e}"
        );
        let e = shard_from_slurm(|k| (k == "SLURM_ARRAY_TASK_ID").then(|| "1".to_string()))
            .unwrap_err()
            .to_string();
        assert!(e.contains("SLURM_ARRAY_TASK_MIN"), "{e}");
    }

    #[test]
    fn devices_lists() {
        assert_eq!(parse_devices("all").unwrap(), Devices::All);
        assert_eq!(parse_devices("0,0,2").unwrap(), Devices::list(&[0, 0, 2]));
        for bad in ["", "x", "1,,2", "256", "-1"] {
            assert!(
                parse_devices(bad)
                    .unwrap_err()
                    .to_string()
                    .contains("--devices"),
                "{bad}"
            );
        }
    }
}
