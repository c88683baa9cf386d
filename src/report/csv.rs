//! The CSV tables (SI units in every header): summary, attractors, regimes, waterfall, jumps,
//! basin grid and the single-speed dense window and spectrum. Empty fields where a value does
//! not exist.

use super::atomic::AtomicFile;
use crate::analysis::coexistence::AttractorRow;
use crate::analysis::continuation::ChainJump;
use crate::analysis::regimes::Regime;
use crate::analysis::summary::{Line, Summary};
use crate::error::Result;
use crate::integrate::loads::Loads;
use crate::model::equations::{Contact, STATE_COLUMNS, State};
use std::path::{Path, PathBuf};

pub const SUMMARY_HEADER: &str = "omega_rad_s,ic,motion,period,pieces,lyapunov_1_s,\
    lyapunov_std_err_1_s,lyapunov_revs,zero_one_k,indicators_agree,decided_by,psi_cover,\
    psi_roughness,x_p_min_m,x_p_max_m,x_p_mean_m,\
    y_p_min_m,y_p_max_m,y_p_mean_m,x_R_min_m,x_R_max_m,x_R_mean_m,y_R_min_m,y_R_max_m,y_R_mean_m,\
    f1_hz,a1_m,f2_hz,a2_m,strobe_f1_per_rev,strobe_a1_m,strobe_f2_per_rev,strobe_a2_m,attractor,\
    peak_force_R_N,peak_force_L_N,peak_ball_load_R_N,peak_ball_load_L_N,mean_loaded_balls_R,\
    mean_loaded_balls_L,contact_loss_R,contact_loss_L,peak_deflection_m,transient_revs,settled,\
    settling,settle_drift_m,settle_decay_revs";

/// The varied model parameters' columns, placed after `ic` (after ω in attractors.csv): their
/// names with SI units and each parameter cell's values. Empty without --param, so the files
/// are then exactly as before.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParamColumns {
    pub names: Vec<&'static str>,
    /// values[cell][column], SI.
    pub values: Vec<Vec<f64>>,
}

impl ParamColumns {
    /// `,name,name…` for a header (empty without parameters).
    pub fn header(&self) -> String {
        self.names.iter().map(|n| format!(",{n}")).collect()
    }

    /// The values of cell `cell`, SI (empty without parameters).
    pub fn cell_values(&self, cell: u32) -> &[f64] {
        self.values.get(cell as usize).map_or(&[], |v| v.as_slice())
    }

    /// `,v,v…` of cell `cell` (empty without parameters).
    pub fn fields(&self, cell: u32) -> String {
        if self.names.is_empty() {
            return String::new();
        }
        self.values[cell as usize]
            .iter()
            .map(|v| format!(",{v:e}"))
            .collect()
    }

    /// Inserts the header after the first `after` comma-separated columns of `header`.
    fn insert(&self, header: &str, after: usize) -> String {
        let cols: Vec<&str> = header.split(',').collect();
        format!(
            "{}{}{}{}",
            cols[..after].join(","),
            self.header(),
            if cols.len() > after { "," } else { "" },
            cols[after..].join(",")
        )
    }
}

/// A number in shortest round-trip exponent form; empty when it does not exist (NaN).
pub fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:e}")
    } else {
        String::new()
    }
}

/// Writes `dir/name` atomically: the header line, then one line per row.
pub fn write_csv(
    dir: &Path,
    name: &str,
    header: &str,
    rows: impl IntoIterator<Item = String>,
) -> Result<PathBuf> {
    let mut f = AtomicFile::create(dir, name)?;
    f.write_str(header)?;
    f.write_str("\n")?;
    for r in rows {
        f.write_str(&r)?;
        f.write_str("\n")?;
    }
    f.commit()
}

fn summary_line(r: &Summary, cols: &ParamColumns) -> String {
    let (l, le) = r.lyapunov_per_second();
    let revs = r.lyapunov.map(|l| l.revs.to_string()).unwrap_or_default();
    let (m, k, p) = (r.motion.label(), r.motion.period(), r.pieces);
    let mut line = format!(
        "{},{}{},{m},{k},{p},{},{},{revs},{},{},{},{},{}",
        r.omega,
        r.ic,
        cols.fields(r.cell),
        num(l),
        num(le),
        num(r.k01),
        r.indicators_agree,
        r.decided_by.label(),
        r.psi_cover,
        num(r.psi_roughness)
    );
    for e in &r.extents {
        line += &format!(",{},{},{}", num(e.min), num(e.max), num(e.mean));
    }
    for (fr, a) in r.lines_hz.iter().chain(&r.lines) {
        line += &format!(",{},{}", num(*fr), num(*a));
    }
    line += &format!(",{}", r.attractor);
    line += &load_fields(r.loads.as_ref());
    line += &format!(",{}", num(r.peak_deflection_m));
    line + &settle_fields(r)
}

/// The settling columns of summary.csv (analysis::settle): revolutions before the record,
/// whether it settled, the reason where not, the halves' largest difference (m) and the
/// revolutions λ1's contraction needs; empty where no settling ran.
fn settle_fields(r: &Summary) -> String {
    let Some(s) = &r.settling else {
        return ",".repeat(5);
    };
    let e = &s.evidence;
    format!(
        ",{},{},{},{},{}",
        s.transient_revs,
        s.settled(),
        e.verdict.label(),
        num(s.drift_m),
        num(e.decay_revs)
    )
}

/// The bearing-load columns of summary.csv (empty fields without loads): peak resultant force
/// (N), peak ball load (N), mean loaded balls and contact-loss fraction, each R then L.
fn load_fields(loads: Option<&Loads>) -> String {
    let Some(l) = loads else {
        return ",".repeat(8);
    };
    let [r, b] = &l.bearings;
    let pairs = [
        (r.peak_force_n, b.peak_force_n),
        (r.peak_ball_n, b.peak_ball_n),
        (r.mean_loaded, b.mean_loaded),
        (r.contact_loss, b.contact_loss),
    ];
    pairs
        .iter()
        .map(|(x, y)| format!(",{},{}", num(*x), num(*y)))
        .collect()
}

/// summary.csv's header and rows (report::columnar writes them as CSV or Parquet).
pub fn summary_table<'a>(
    rows: &'a [Summary],
    cols: &'a ParamColumns,
) -> (String, impl Iterator<Item = String> + 'a) {
    (
        cols.insert(SUMMARY_HEADER, 2),
        rows.iter().map(|r| summary_line(r, cols)),
    )
}

/// One attractor's row; `omega` adds its speed and parameter values in front (attractors.csv,
/// many speeds and cells).
fn attractor_line(a: &AttractorRow, omega: Option<&ParamColumns>) -> String {
    let speed = match omega {
        Some(cols) => format!("{}{},", a.omega_rad_s, cols.fields(a.cell)),
        None => String::new(),
    };
    let (id, m, k, mean, ext) = (
        a.attractor,
        &a.motion,
        a.period,
        a.x_p_mean_m,
        a.x_p_extent_m,
    );
    format!(
        "{speed}{id},{m},{k},{mean:e},{ext:e},{},{},{}",
        num(a.lyapunov_1_s),
        a.ics,
        a.share
    )
}

/// attractors.csv: every attractor at every speed, with the initial conditions reaching it.
pub fn write_attractors(dir: &Path, rows: &[AttractorRow], cols: &ParamColumns) -> Result<PathBuf> {
    let header = cols.insert(
        "omega_rad_s,attractor,motion,period,x_p_mean_m,x_p_extent_m,lyapunov_1_s,ics,share",
        1,
    );
    write_csv(
        dir,
        "attractors.csv",
        &header,
        rows.iter().map(|a| attractor_line(a, Some(cols))),
    )
}

/// basin_attractors.csv: the attractors of one basin map (its speed is in basin.json), with the
/// grid points reaching each.
pub fn write_basin_attractors(dir: &Path, rows: &[AttractorRow]) -> Result<PathBuf> {
    let header = "attractor,motion,period,x_p_mean_m,x_p_extent_m,lyapunov_1_s,points,share";
    write_csv(
        dir,
        "basin_attractors.csv",
        header,
        rows.iter().map(|a| attractor_line(a, None)),
    )
}

/// basin.csv: the label of every grid point, with its two coordinates (SI).
pub fn write_basin_grid(
    dir: &Path,
    coords: (usize, usize),
    labels: &[usize],
    nx: usize,
    value: impl Fn(usize) -> (f64, f64),
) -> Result<PathBuf> {
    let header = format!(
        "i,j,{},{},attractor",
        STATE_COLUMNS[coords.0], STATE_COLUMNS[coords.1]
    );
    let line = |(k, l): (usize, &usize)| {
        let (x, y) = value(k);
        format!("{},{},{x:e},{y:e},{l}", k % nx, k / nx)
    };
    write_csv(
        dir,
        "basin.csv",
        &header,
        labels.iter().enumerate().map(line),
    )
}

fn regime_line(r: &Regime) -> String {
    let (a, b, m, k, n, lo, hi) = (
        r.start_rad_s,
        r.end_rad_s,
        &r.motion,
        r.period,
        r.speeds,
        r.xp_extent_min_m,
        r.xp_extent_max_m,
    );
    format!(
        "{a},{b},{m},{k},{n},{lo:e},{hi:e},{},{},{}",
        num(r.lyapunov_min_1_s),
        num(r.lyapunov_max_1_s),
        r.unsettled
    )
}

pub fn write_regimes(dir: &Path, regimes: &[Regime]) -> Result<PathBuf> {
    let header = "start_rad_s,end_rad_s,motion,period,speeds,x_p_extent_min_m,x_p_extent_max_m,\
        lyapunov_min_1_s,lyapunov_max_1_s,unsettled_speeds";
    write_csv(dir, "regimes.csv", header, regimes.iter().map(regime_line))
}

/// waterfall.csv in long format: one row per (speed, frequency).
pub fn write_waterfall(dir: &Path, spectra: &[(f64, Vec<Line>)]) -> Result<PathBuf> {
    let rows = spectra
        .iter()
        .flat_map(|(w, sp)| sp.iter().map(move |(f, a)| format!("{w},{f},{a:e}")));
    write_csv(
        dir,
        "waterfall.csv",
        "omega_rad_s,f_per_rev,amplitude_m",
        rows,
    )
}

fn jump_line(c: &ChainJump) -> String {
    let j = &c.jump;
    format!(
        "{},{},{},{},{:e},{:e}",
        c.direction, c.chain, j.from_param, j.to_param, j.from_amplitude, j.to_amplitude
    )
}

pub fn write_jumps(dir: &Path, jumps: &[ChainJump]) -> Result<PathBuf> {
    write_csv(
        dir,
        "jumps.csv",
        "direction,chain,from_rad_s,to_rad_s,from_amplitude_m,to_amplitude_m",
        jumps.iter().map(jump_line),
    )
}

/// orbit.csv: every step of the dense window, with its time (s).
pub fn write_dense_window(
    dir: &Path,
    dense: &[State<f64>],
    t_of: impl Fn(usize) -> f64,
) -> Result<PathBuf> {
    let rows = dense.iter().enumerate().map(|(k, s)| {
        let vals: Vec<String> = s.iter().map(|v| format!("{v:e}")).collect();
        format!("{},{}", t_of(k), vals.join(","))
    });
    write_csv(
        dir,
        "orbit.csv",
        &format!("t_s,{}", STATE_COLUMNS.join(",")),
        rows,
    )
}

/// contact_force.csv: the bearing contacts at every step end of the dense window (`contacts[k]`
/// at time `t_of(k + 1)`, s): resultant force components, largest ball load (N) and loaded balls.
pub fn write_contact_trace(
    dir: &Path,
    contacts: &[[Contact<f64>; 2]],
    t_of: impl Fn(usize) -> f64,
) -> Result<PathBuf> {
    let header = "t_s,f_x_R_N,f_y_R_N,f_x_L_N,f_y_L_N,peak_ball_load_R_N,peak_ball_load_L_N,\
        loaded_balls_R,loaded_balls_L";
    let rows = contacts.iter().enumerate().map(|(k, [r, l])| {
        format!(
            "{},{:e},{:e},{:e},{:e},{:e},{:e},{},{}",
            t_of(k + 1),
            r.fx,
            r.fy,
            l.fx,
            l.fy,
            r.q_max,
            l.q_max,
            r.loaded,
            l.loaded
        )
    });
    write_csv(dir, "contact_force.csv", header, rows)
}

/// spectrum.csv: frequency in Hz and in multiples of the shaft frequency `f_rev` (Hz).
pub fn write_spectrum(dir: &Path, freqs: &[f64], amps: &[f64], f_rev: f64) -> Result<PathBuf> {
    let rows = freqs
        .iter()
        .zip(amps)
        .map(|(a, b)| format!("{a},{},{b:e}", a / f_rev));
    write_csv(dir, "spectrum.csv", "f_hz,f_per_rev,amplitude_m", rows)
}
