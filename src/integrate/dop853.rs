//! Dormand–Prince 8(5,3) (DOP853) with error control and 7th-order dense output, the adaptive
//! integrator of the reference every other path is held against.

/// Step statistics of an adaptive run.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepStats {
    pub accepted: u64,
    pub rejected: u64,
    pub evaluations: u64,
}

impl std::ops::AddAssign for StepStats {
    fn add_assign(&mut self, o: Self) {
        self.accepted += o.accepted;
        self.rejected += o.rejected;
        self.evaluations += o.evaluations;
    }
}

/// Why an adaptive integration stopped early.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub enum AdaptiveFailure {
    /// The step size fell below the resolution of t (s) at time t_s.
    StepUnderflow { t_s: f64 },
    /// More than the allowed number of steps in one interval, at time t_s.
    StepLimit { t_s: f64 },
    /// The state became NaN or infinite at time t_s.
    NonFinite { t_s: f64 },
}

/// DOP853 settings.
#[derive(Clone, Copy, Debug)]
pub struct Dop853 {
    pub rtol: f64,
    pub atol: f64,
    /// Largest number of steps (accepted + rejected) in one `integrate` call.
    pub max_steps: u64,
}

/// The state of an accepted step that dense output interpolates: y(t0 + θh) for θ ∈ [0, 1].
pub struct DenseStep<const D: usize> {
    pub t0: f64,
    pub h: f64,
    r: [[f64; D]; 8],
}

impl<const D: usize> DenseStep<D> {
    /// The 7th-order continuous extension at time t ∈ [t0, t0+h].
    pub fn eval(&self, t: f64) -> [f64; D] {
        let s = (t - self.t0) / self.h;
        let s1 = 1.0 - s;
        let r = &self.r;
        std::array::from_fn(|i| {
            r[0][i]
                + s * (r[1][i]
                    + s1 * (r[2][i]
                        + s * (r[3][i]
                            + s1 * (r[4][i] + s * (r[5][i] + s1 * (r[6][i] + s * r[7][i]))))))
        })
    }
}

// Coefficients of Hairer & Wanner's DOP853 (Solving ODEs I, 2nd ed.; the published dop853.f).
mod c853 {
    #![allow(
        clippy::excessive_precision,
        reason = "Hairer's dop853.f coefficients digit for digit, so they can be checked against \
            the source; each literal rounds to the nearest f64"
    )]
    pub const C: [f64; 16] = [
        0.0,
        0.526001519587677318785587544488e-01,
        0.789002279381515978178381316732e-01,
        0.118350341907227396726757197510e+00,
        0.281649658092772603273242802490e+00,
        0.333333333333333333333333333333e+00,
        0.25e+00,
        0.307692307692307692307692307692e+00,
        0.651282051282051282051282051282e+00,
        0.6e+00,
        0.857142857142857142857142857142e+00,
        1.0,
        1.0,
        0.1e+00,
        0.2e+00,
        0.777777777777777777777777777778e+00,
    ];
    // A[i] are the coefficients of stage i (0-based) on stages 0..i.
    pub const A: [&[f64]; 16] = [
        &[],
        &[5.26001519587677318785587544488e-2],
        &[
            1.97250569845378994544595329183e-2,
            5.91751709536136983633785987549e-2,
        ],
        &[
            2.95875854768068491816892993775e-2,
            0.0,
            8.87627564304205475450678981324e-2,
        ],
        &[
            2.41365134159266685502369798665e-1,
            0.0,
            -8.84549479328286085344864962717e-1,
            9.24834003261792003115737966543e-1,
        ],
        &[
            3.7037037037037037037037037037e-2,
            0.0,
            0.0,
            1.70828608729473871279604482173e-1,
            1.25467687566822425016691814123e-1,
        ],
        &[
            3.7109375e-2,
            0.0,
            0.0,
            1.70252211019544039314978060272e-1,
            6.02165389804559606850219397283e-2,
            -1.7578125e-2,
        ],
        &[
            3.70920001185047927108779319836e-2,
            0.0,
            0.0,
            1.70383925712239993810214054705e-1,
            1.07262030446373284651809199168e-1,
            -1.53194377486244017527936158236e-2,
            8.27378916381402288758473766002e-3,
        ],
        &[
            6.24110958716075717114429577812e-1,
            0.0,
            0.0,
            -3.36089262944694129406857109825e0,
            -8.68219346841726006818189891453e-1,
            2.75920996994467083049415600797e1,
            2.01540675504778934086186788979e1,
            -4.34898841810699588477366255144e1,
        ],
        &[
            4.77662536438264365890433908527e-1,
            0.0,
            0.0,
            -2.48811461997166764192642586468e0,
            -5.90290826836842996371446475743e-1,
            2.12300514481811942347288949897e1,
            1.52792336328824235832596922938e1,
            -3.32882109689848629194453265587e1,
            -2.03312017085086261358222928593e-2,
        ],
        &[
            -9.3714243008598732571704021658e-1,
            0.0,
            0.0,
            5.18637242884406370830023853209e0,
            1.09143734899672957818500254654e0,
            -8.14978701074692612513997267357e0,
            -1.85200656599969598641566180701e1,
            2.27394870993505042818970056734e1,
            2.49360555267965238987089396762e0,
            -3.0467644718982195003823669022e0,
        ],
        &[
            2.27331014751653820792359768449e0,
            0.0,
            0.0,
            -1.05344954667372501984066689879e1,
            -2.00087205822486249909675718444e0,
            -1.79589318631187989172765950534e1,
            2.79488845294199600508499808837e1,
            -2.85899827713502369474065508674e0,
            -8.87285693353062954433549289258e0,
            1.23605671757943030647266201528e1,
            6.43392746015763530355970484046e-1,
        ],
        // Stage 12 is f(t+h, y_new): the first stage of the next step (FSAL for dense output).
        &[],
        &[
            5.61675022830479523392909219681e-2,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            2.53500210216624811088794765333e-1,
            -2.46239037470802489917441475441e-1,
            -1.24191423263816360469010140626e-1,
            1.5329179827876569731206322685e-1,
            8.20105229563468988491666602057e-3,
            7.56789766054569976138603589584e-3,
            -8.298e-3,
        ],
        &[
            3.18346481635021405060768473261e-2,
            0.0,
            0.0,
            0.0,
            0.0,
            2.83009096723667755288322961402e-2,
            5.35419883074385676223797384372e-2,
            -5.49237485713909884646569340306e-2,
            0.0,
            0.0,
            -1.08347328697249322858509316994e-4,
            3.82571090835658412954920192323e-4,
            -3.40465008687404560802977114492e-4,
            1.41312443674632500278074618366e-1,
        ],
        &[
            -4.28896301583791923408573538692e-1,
            0.0,
            0.0,
            0.0,
            0.0,
            -4.69762141536116384314449447206e0,
            7.68342119606259904184240953878e0,
            4.06898981839711007970213554331e0,
            3.56727187455281109270669543021e-1,
            0.0,
            0.0,
            0.0,
            -1.39902416515901462129418009734e-3,
            2.9475147891527723389556272149e0,
            -9.15095847217987001081870187138e0,
        ],
    ];
    /// 8th-order weights on stages 0..=11.
    pub const B: [f64; 12] = [
        5.42937341165687622380535766363e-2,
        0.0,
        0.0,
        0.0,
        0.0,
        4.45031289275240888144113950566e0,
        1.89151789931450038304281599044e0,
        -5.8012039600105847814672114227e0,
        3.1116436695781989440891606237e-1,
        -1.52160949662516078556178806805e-1,
        2.01365400804030348374776537501e-1,
        4.47106157277725905176885569043e-2,
    ];
    /// 3rd-order error estimator: b − (bhh on stages 0, 8, 11).
    pub const BHH: [f64; 3] = [
        0.244094488188976377952755905512e+00,
        0.733846688281611857341361741547e+00,
        0.220588235294117647058823529412e-01,
    ];
    /// 5th-order error estimator on stages 0..=11.
    pub const ER: [f64; 12] = [
        0.1312004499419488073250102996e-01,
        0.0,
        0.0,
        0.0,
        0.0,
        -0.1225156446376204440720569753e+01,
        -0.4957589496572501915214079952e+00,
        0.1664377182454986536961530415e+01,
        -0.3503288487499736816886487290e+00,
        0.3341791187130174790297318841e+00,
        0.8192320648511571246570742613e-01,
        -0.2235530786388629525884427845e-01,
    ];
    /// Dense-output coefficients d_{4..7} on stages 0..=15 (stage 12 = f at the step's end).
    pub const D: [[f64; 16]; 4] = [
        [
            -0.84289382761090128651353491142e+01,
            0.0,
            0.0,
            0.0,
            0.0,
            0.56671495351937776962531783590e+00,
            -0.30689499459498916912797304727e+01,
            0.23846676565120698287728149680e+01,
            0.21170345824450282767155149946e+01,
            -0.87139158377797299206789907490e+00,
            0.22404374302607882758541771650e+01,
            0.63157877876946881815570249290e+00,
            -0.88990336451333310820698117400e-01,
            0.18148505520854727256656404962e+02,
            -0.91946323924783554000451984436e+01,
            -0.44360363875948939664310572000e+01,
        ],
        [
            0.10427508642579134603413151009e+02,
            0.0,
            0.0,
            0.0,
            0.0,
            0.24228349177525818288430175319e+03,
            0.16520045171727028198505394887e+03,
            -0.37454675472269020279518312152e+03,
            -0.22113666853125306036270938578e+02,
            0.77334326684722638389603898808e+01,
            -0.30674084731089398182061213626e+02,
            -0.93321305264302278729567221706e+01,
            0.15697238121770843886131091075e+02,
            -0.31139403219565177677282850411e+02,
            -0.93529243588444783865713862664e+01,
            0.35816841486394083752465898540e+02,
        ],
        [
            0.19985053242002433820987653617e+02,
            0.0,
            0.0,
            0.0,
            0.0,
            -0.38703730874935176555105901742e+03,
            -0.18917813819516756882830838328e+03,
            0.52780815920542364900561016686e+03,
            -0.11573902539959630126141871134e+02,
            0.68812326946963000169666922661e+01,
            -0.10006050966910838403183860980e+01,
            0.77771377980534432092869265740e+00,
            -0.27782057523535084065932004339e+01,
            -0.60196695231264120758267380846e+02,
            0.84320405506677161018159903784e+02,
            0.11992291136182789328035130030e+02,
        ],
        [
            -0.25693933462703749003312586129e+02,
            0.0,
            0.0,
            0.0,
            0.0,
            -0.15418974869023643374053993627e+03,
            -0.23152937917604549567536039109e+03,
            0.35763911791061412378285349910e+03,
            0.93405324183624310003907691704e+02,
            -0.37458323136451633156875139351e+02,
            0.10409964950896230045147246184e+03,
            0.29840293426660503123344363579e+02,
            -0.43533456590011143754432175058e+02,
            0.96324553959188282948394950600e+02,
            -0.39177261675615439165231486172e+02,
            -0.14972683625798562581422125276e+03,
        ],
    ];
}

/// Linear combination y + h Σ_j a_j k_j over the stages a names.
#[inline]
fn combine<const D: usize>(y: &[f64; D], h: f64, a: &[f64], k: &[[f64; D]; 16]) -> [f64; D] {
    std::array::from_fn(|i| {
        let mut s = 0.0;
        for (j, aj) in a.iter().enumerate() {
            if *aj != 0.0 {
                s += aj * k[j][i];
            }
        }
        y[i] + h * s
    })
}

impl Dop853 {
    /// Integrates y' = f(t, y) from (t0, y0) to exactly t1 (the last step lands on t1).
    /// `h` is the first trial step (≤ 0: chosen automatically); on success it returns y(t1) and
    /// the step size to try next. `on_step` sees every accepted step's dense output when given.
    #[allow(
        clippy::too_many_arguments,
        reason = "the problem (f, t0, y0, t1), the first step, and what the caller collects"
    )]
    pub fn integrate<const D: usize>(
        &self,
        mut f: impl FnMut(f64, &[f64; D]) -> [f64; D],
        t0: f64,
        y0: [f64; D],
        t1: f64,
        h: f64,
        stats: &mut StepStats,
        mut on_step: Option<&mut dyn FnMut(&DenseStep<D>)>,
    ) -> Result<([f64; D], f64), AdaptiveFailure> {
        let dir = if t1 >= t0 { 1.0 } else { -1.0 };
        let mut t = t0;
        let mut y = y0;
        let mut k = [[0.0; D]; 16];
        k[0] = f(t, &y);
        stats.evaluations += 1;
        let mut h = if h > 0.0 {
            h * dir
        } else {
            self.initial_step(&mut f, t, &y, &k[0], t1, stats) * dir
        };
        let mut reject = false;
        let mut steps = 0u64;
        const SAFE: f64 = 0.9;
        const FAC_MIN: f64 = 0.333;
        const FAC_MAX: f64 = 6.0;
        while (t1 - t) * dir > 0.0 {
            if steps >= self.max_steps {
                return Err(AdaptiveFailure::StepLimit { t_s: t });
            }
            steps += 1;
            // Land exactly on t1; avoid leaving a sliver step behind.
            let last = (t + 1.01 * h - t1) * dir >= 0.0;
            if last {
                h = t1 - t;
            }
            if h.abs() <= 10.0 * f64::EPSILON * t.abs().max(t1.abs()).max(1e-300) {
                return Err(AdaptiveFailure::StepUnderflow { t_s: t });
            }
            for s in 1..12 {
                let ys = combine(&y, h, c853::A[s], &k);
                k[s] = f(t + c853::C[s] * h, &ys);
            }
            stats.evaluations += 11;
            let ynew = combine(&y, h, &c853::B, &k);
            let mut err5 = 0.0;
            let mut err3 = 0.0;
            for i in 0..D {
                let sk = self.atol + self.rtol * y[i].abs().max(ynew[i].abs());
                let mut bsum = 0.0;
                let mut esum = 0.0;
                for j in 0..12 {
                    bsum += c853::B[j] * k[j][i];
                    esum += c853::ER[j] * k[j][i];
                }
                let e3 = bsum
                    - c853::BHH[0] * k[0][i]
                    - c853::BHH[1] * k[8][i]
                    - c853::BHH[2] * k[11][i];
                err3 += (e3 / sk) * (e3 / sk);
                err5 += (esum / sk) * (esum / sk);
            }
            let mut deno = err5 + 0.01 * err3;
            if deno <= 0.0 {
                deno = 1.0;
            }
            let err = h.abs() * err5 * (1.0 / (D as f64 * deno)).sqrt();
            if err <= 1.0 {
                if !ynew.iter().all(|v| v.is_finite()) {
                    return Err(AdaptiveFailure::NonFinite { t_s: t });
                }
                stats.accepted += 1;
                let tnew = if last { t1 } else { t + h };
                k[12] = f(tnew, &ynew);
                stats.evaluations += 1;
                if let Some(cb) = on_step.as_mut() {
                    let dense = self.dense(&mut f, t, h, &y, &ynew, &mut k, stats);
                    cb(&dense);
                }
                let fac = if err == 0.0 {
                    FAC_MAX
                } else {
                    (SAFE * err.powf(-1.0 / 8.0)).clamp(FAC_MIN, FAC_MAX)
                };
                let fac = if reject { fac.min(1.0) } else { fac };
                reject = false;
                let hdone = h;
                t = tnew;
                y = ynew;
                k[0] = k[12];
                h = if last {
                    hdone.abs().max(h.abs() * fac) * dir
                } else {
                    h * fac
                };
            } else {
                stats.rejected += 1;
                let fac = if err.is_finite() {
                    (SAFE * err.powf(-1.0 / 8.0)).max(FAC_MIN)
                } else {
                    FAC_MIN
                };
                h *= fac;
                reject = true;
            }
        }
        Ok((y, h.abs()))
    }

    #[allow(
        clippy::too_many_arguments,
        reason = "the step's inputs and its stage buffer, as Hairer's dense-output routine takes them"
    )]
    fn dense<const D: usize>(
        &self,
        f: &mut impl FnMut(f64, &[f64; D]) -> [f64; D],
        t: f64,
        h: f64,
        y: &[f64; D],
        ynew: &[f64; D],
        k: &mut [[f64; D]; 16],
        stats: &mut StepStats,
    ) -> DenseStep<D> {
        for s in 13..16 {
            let ys = combine(y, h, c853::A[s], k);
            k[s] = f(t + c853::C[s] * h, &ys);
        }
        stats.evaluations += 3;
        let mut r = [[0.0; D]; 8];
        for i in 0..D {
            let ydiff = ynew[i] - y[i];
            let bspl = h * k[0][i] - ydiff;
            r[0][i] = y[i];
            r[1][i] = ydiff;
            r[2][i] = bspl;
            r[3][i] = ydiff - h * k[12][i] - bspl;
            for (row, d) in c853::D.iter().enumerate() {
                let mut s = 0.0;
                for j in 0..16 {
                    s += d[j] * k[j][i];
                }
                r[4 + row][i] = h * s;
            }
        }
        DenseStep { t0: t, h, r }
    }

    /// Hairer's starting-step heuristic (HINIT of dop853.f).
    fn initial_step<const D: usize>(
        &self,
        f: &mut impl FnMut(f64, &[f64; D]) -> [f64; D],
        t: f64,
        y: &[f64; D],
        f0: &[f64; D],
        t1: f64,
        stats: &mut StepStats,
    ) -> f64 {
        let sk: [f64; D] = std::array::from_fn(|i| self.atol + self.rtol * y[i].abs());
        let norm = |v: &[f64; D]| {
            (v.iter()
                .zip(&sk)
                .map(|(a, s)| (a / s) * (a / s))
                .sum::<f64>()
                / D as f64)
                .sqrt()
        };
        let (dny, dnf) = (norm(y), norm(f0));
        let span = (t1 - t).abs();
        let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
            1e-6
        } else {
            0.01 * dny / dnf
        };
        h = h.min(span);
        let dir = if t1 >= t { 1.0 } else { -1.0 };
        let y1: [f64; D] = std::array::from_fn(|i| y[i] + h * dir * f0[i]);
        let f1 = f(t + h * dir, &y1);
        stats.evaluations += 1;
        let df: [f64; D] = std::array::from_fn(|i| f1[i] - f0[i]);
        let der2 = norm(&df) / h;
        let der12 = der2.max(dnf);
        let h1 = if der12 <= 1e-15 {
            (1e-6f64).max(h * 1e-3)
        } else {
            (0.01 / der12).powf(1.0 / 8.0)
        };
        (100.0 * h).min(h1).min(span)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn dop853_tableau_is_consistent() {
        for s in 1..16 {
            if s == 12 {
                continue;
            }
            let row: f64 = c853::A[s].iter().sum();
            assert!(
                (row - c853::C[s]).abs() < 1e-12,
                "row {s}: {row} vs {}",
                c853::C[s]
            );
        }
        assert!((c853::B.iter().sum::<f64>() - 1.0).abs() < 1e-13);
        // The 5th-order estimator is a difference of two consistent weight sets.
        assert!(c853::ER.iter().sum::<f64>().abs() < 1e-13);
        assert!((c853::BHH.iter().sum::<f64>() - 1.0).abs() < 1e-13);
    }

    /// x'' + 2ζx' + x = cos(Ωt), x(0) = 1, x'(0) = 0: exact solution in closed form.
    pub(crate) fn oscillator_exact(t: f64) -> [f64; 2] {
        let (z, om) = (0.1f64, 1.3f64);
        // Particular solution A cos Ωt + B sin Ωt.
        let den = (1.0 - om * om).powi(2) + (2.0 * z * om).powi(2);
        let (a, b) = ((1.0 - om * om) / den, 2.0 * z * om / den);
        let wd = (1.0 - z * z).sqrt();
        // Homogeneous part e^{-ζt}(C cos ω_d t + E sin ω_d t) fitted to x(0)=1, x'(0)=0.
        let c = 1.0 - a;
        let e = (z * c - b * om) / wd;
        let ex = (-z * t).exp();
        let (s, co) = (wd * t).sin_cos();
        let x = ex * (c * co + e * s) + a * (om * t).cos() + b * (om * t).sin();
        let v = ex * (-z * (c * co + e * s) + wd * (-c * s + e * co)) - a * om * (om * t).sin()
            + b * om * (om * t).cos();
        [x, v]
    }

    pub(crate) fn oscillator(t: f64, y: &[f64; 2]) -> [f64; 2] {
        [y[1], (1.3 * t).cos() - 0.2 * y[1] - y[0]]
    }

    #[test]
    fn oscillator_exact_solution_is_right() {
        let y0 = oscillator_exact(0.0);
        assert!((y0[0] - 1.0).abs() < 1e-14 && y0[1].abs() < 1e-14);
        let (t, h) = (3.0, 1e-5);
        let (p, m) = (oscillator_exact(t + h), oscillator_exact(t - h));
        let acc = (p[1] - m[1]) / (2.0 * h);
        let want = oscillator(t, &oscillator_exact(t))[1];
        assert!((acc - want).abs() < 1e-8);
    }

    #[test]
    fn dop853_error_tracks_tolerance_and_dense_output_is_accurate() {
        let mut last = f64::INFINITY;
        for tol in [1e-4, 1e-6, 1e-8, 1e-10, 1e-12] {
            let d = Dop853 {
                rtol: tol,
                atol: tol,
                max_steps: 100_000,
            };
            let mut st = StepStats::default();
            let mut dense_err: f64 = 0.0;
            let mut cb = |ds: &DenseStep<2>| {
                let tm = ds.t0 + 0.37 * ds.h;
                let v = ds.eval(tm);
                dense_err = dense_err.max((v[0] - oscillator_exact(tm)[0]).abs());
            };
            let (y, _) = d
                .integrate(
                    oscillator,
                    0.0,
                    [1.0, 0.0],
                    20.0,
                    0.0,
                    &mut st,
                    Some(&mut cb),
                )
                .unwrap();
            let err = (y[0] - oscillator_exact(20.0)[0]).abs();
            // Global error within two decades of the local tolerance, and falling with it.
            assert!(err < 100.0 * tol, "tol {tol}: err {err}");
            assert!(
                err < last || err < 1e-13,
                "tol {tol}: err {err} did not fall (previous {last})"
            );
            assert!(
                dense_err < 1000.0 * tol.max(1e-13),
                "tol {tol}: dense err {dense_err}"
            );
            assert!(st.accepted > 0 && st.evaluations >= 12 * st.accepted);
            last = err;
        }
    }

    #[test]
    fn dop853_reports_step_limit() {
        let d = Dop853 {
            rtol: 1e-12,
            atol: 1e-12,
            max_steps: 5,
        };
        let mut st = StepStats::default();
        let r = d.integrate(oscillator, 0.0, [1.0, 0.0], 100.0, 0.0, &mut st, None);
        assert!(matches!(r, Err(AdaptiveFailure::StepLimit { .. })));
    }
}
