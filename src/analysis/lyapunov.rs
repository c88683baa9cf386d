//! Largest Lyapunov exponent by Benettin's two-trajectory method: a reference and a perturbed
//! copy advanced by the same integrator, the separation measured in scaled coordinates and
//! renormalised to d0 after every forcing period.
//!
//! The standard error comes from BLOCKS consecutive block means of the log-stretches: successive
//! stretch factors are correlated, so single periods are not independent samples, but blocks
//! much longer than the correlation time are. A run can be extended (`Benettin::extend`): the
//! blocks are merged pairwise and the new stretch of equal length fills the other half, so the
//! estimate always rests on BLOCKS equal blocks.

use crate::integrate::pairs::{PairEnd, Pairs, Round, perturbed};
use crate::model::equations::{DIM, State};

/// Estimate for one instance.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LyapunovEstimate {
    /// Largest exponent per forcing period (revolution), dimensionless.
    pub per_rev: f64,
    /// Standard error of `per_rev` from the spread of BLOCKS consecutive block means.
    pub std_err: f64,
    /// Forcing periods the estimate rests on.
    pub revs: u32,
}

impl LyapunovEstimate {
    /// The exponent in 1/s for a forcing period of `period_s`.
    pub fn per_second(&self, period_s: f64) -> f64 {
        self.per_rev / period_s
    }
}

pub use crate::integrate::pairs::BLOCKS;

/// A Benettin run over many instances at once, resumable.
pub struct Benettin<const D: usize> {
    /// Reference states first, then their perturbed copies, in the same order.
    batch: Vec<[f64; D]>,
    scales: Vec<[f64; D]>,
    d0: f64,
    /// Sums of ln(d/d0) over each block, per instance.
    blocks: Vec<[f64; BLOCKS]>,
    ok: Vec<bool>,
    /// Periods integrated so far.
    periods: u32,
}

/// Turns a one-period `advance(batch, k)` (k: periods since the start of the run) into a round
/// runner for `Benettin::run` and `Benettin::extend`, renormalising on the host after each period.
pub fn by_period<const D: usize, E>(
    mut advance: impl FnMut(&mut [[f64; D]], u32) -> Result<(), E>,
) -> impl FnMut(&mut Pairs<D>, Round) -> Result<(), E> {
    move |p, r| p.by_period(r, &mut advance)
}

impl<const D: usize> Benettin<D> {
    /// `states` are the reference states (on the attractor already), `scales` the per-component
    /// scale that makes distances dimensionless, `d0` the scaled separation kept after each
    /// renormalisation; the perturbation starts along the diagonal.
    pub fn new(states: &[[f64; D]], scales: &[[f64; D]], d0: f64) -> Self {
        let mut batch: Vec<[f64; D]> = states.to_vec();
        batch.extend(
            states
                .iter()
                .zip(scales)
                .map(|(s, sc)| perturbed(s, sc, d0)),
        );
        let n = states.len();
        Benettin {
            batch,
            scales: scales.to_vec(),
            d0,
            blocks: vec![[0.0; BLOCKS]; n],
            ok: vec![true; n],
            periods: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.scales.len()
    }

    pub fn is_empty(&self) -> bool {
        self.scales.is_empty()
    }

    fn pairs(&mut self) -> Pairs<'_, D> {
        Pairs {
            batch: &mut self.batch,
            scales: &self.scales,
            d0: self.d0,
            blocks: &mut self.blocks,
            ok: &mut self.ok,
        }
    }

    /// Runs `periods` periods from the start as one round, in BLOCKS blocks (the last one takes
    /// any remainder). `round(pairs, r)` must advance every pair through round `r`, renormalising
    /// after each period and adding the log-stretches to the round's blocks (`by_period` does it
    /// on the host from a one-period advance; the GPU engine does it in its kernel).
    pub fn run<E>(
        &mut self,
        periods: u32,
        mut round: impl FnMut(&mut Pairs<D>, Round) -> Result<(), E>,
    ) -> Result<(), E> {
        debug_assert_eq!(self.periods, 0);
        round(&mut self.pairs(), Round::whole(periods))?;
        self.periods = periods;
        Ok(())
    }

    /// Doubles the run: the blocks so far are merged pairwise into the first half and as many
    /// periods again fill the second half. Needs a run whose length is a multiple of BLOCKS.
    pub fn extend<E>(
        &mut self,
        mut round: impl FnMut(&mut Pairs<D>, Round) -> Result<(), E>,
    ) -> Result<(), E> {
        assert!(
            (self.periods as usize).is_multiple_of(BLOCKS) && self.periods > 0,
            "extend needs a run of a multiple of {BLOCKS} periods"
        );
        let half = BLOCKS / 2;
        for b in &mut self.blocks {
            let merged: [f64; BLOCKS] = std::array::from_fn(|j| {
                if j < half {
                    b[2 * j] + b[2 * j + 1]
                } else {
                    0.0
                }
            });
            *b = merged;
        }
        let r = Round {
            first: self.periods,
            periods: self.periods,
            per_block: 2 * self.periods / BLOCKS as u32,
            block0: half as u32,
            n_blocks: half as u32,
        };
        round(&mut self.pairs(), r)?;
        self.periods *= 2;
        Ok(())
    }

    /// Keeps only the instances where `keep` is true (in order).
    pub fn retain(&mut self, keep: &[bool]) {
        let n = self.len();
        let idx: Vec<usize> = (0..n).filter(|&i| keep[i]).collect();
        let refs: Vec<[f64; D]> = idx.iter().map(|&i| self.batch[i]).collect();
        let perturbed: Vec<[f64; D]> = idx.iter().map(|&i| self.batch[n + i]).collect();
        self.batch = refs.into_iter().chain(perturbed).collect();
        self.scales = idx.iter().map(|&i| self.scales[i]).collect();
        self.blocks = idx.iter().map(|&i| self.blocks[i]).collect();
        self.ok = idx.iter().map(|&i| self.ok[i]).collect();
    }

    /// The estimates so far; None for an instance whose separation became non-finite.
    pub fn estimates(&self) -> Vec<Option<LyapunovEstimate>> {
        let periods = self.periods as usize;
        let per_block = (periods / BLOCKS).max(1);
        let counted = periods.div_ceil(per_block).min(BLOCKS);
        // The last block may be longer; weight blocks by their period counts.
        let sizes: Vec<f64> = (0..counted)
            .map(|b| {
                if b + 1 < counted {
                    per_block as f64
                } else {
                    (periods - b * per_block) as f64
                }
            })
            .collect();
        (0..self.len())
            .map(|i| {
                if !self.ok[i] {
                    return None;
                }
                let total: f64 = self.blocks[i][..counted].iter().sum();
                let per_rev = total / periods as f64;
                let means: Vec<f64> = (0..counted).map(|b| self.blocks[i][b] / sizes[b]).collect();
                let var = if counted > 1 {
                    means.iter().map(|m| (m - per_rev).powi(2)).sum::<f64>() / (counted - 1) as f64
                } else {
                    0.0
                };
                Some(LyapunovEstimate {
                    per_rev,
                    std_err: (var / counted as f64).sqrt(),
                    revs: self.periods,
                })
            })
            .collect()
    }
}

impl Benettin<DIM> {
    /// The runs whose first round was done alongside the integration that ended at `states` (the
    /// references' final states), where the copies ended as `ends` say; they go on with
    /// `extend`. Every end holds the same number of periods.
    pub fn resumed(
        states: &[State<f64>],
        ends: &[PairEnd],
        scales: &[State<f64>],
        d0: f64,
    ) -> Self {
        let periods = ends.first().map_or(0, |e| e.periods);
        assert!(
            ends.iter().all(|e| e.periods == periods),
            "resumed runs share their length"
        );
        let mut batch = states.to_vec();
        batch.extend(ends.iter().map(|e| e.partner));
        Benettin {
            batch,
            scales: scales.to_vec(),
            d0,
            blocks: ends.iter().map(|e| e.blocks).collect(),
            ok: ends.iter().map(|e| e.ok).collect(),
            periods,
        }
    }
}

/// Runs Benettin's method for every instance at once over `periods` periods (see
/// `Benettin::run`); returns None for an instance whose separation became non-finite.
pub fn benettin<const D: usize, E>(
    states: &[[f64; D]],
    scales: &[[f64; D]],
    d0: f64,
    periods: u32,
    advance: impl FnMut(&mut [[f64; D]], u32) -> Result<(), E>,
) -> Result<Vec<Option<LyapunovEstimate>>, E> {
    let mut b = Benettin::new(states, scales, d0);
    b.run(periods, by_period(advance))?;
    Ok(b.estimates())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (x, y) → (2x, y/2) about its fixed point 0: λ1 = ln 2 per step, exactly.
    fn doubling(b: &mut [[f64; 2]]) {
        for s in b.iter_mut() {
            *s = [2.0 * s[0], 0.5 * s[1]];
        }
    }

    #[test]
    fn extended_run_equals_one_run_of_the_doubled_length() {
        let (s, sc) = ([[0.0, 0.0]], [[1.0, 1.0]]);
        let mut a = Benettin::<2>::new(&s, &sc, 1e-6);
        a.run(
            40,
            by_period(|b, _| -> Result<(), ()> {
                doubling(b);
                Ok(())
            }),
        )
        .unwrap();
        a.extend(by_period(|b, _| -> Result<(), ()> {
            doubling(b);
            Ok(())
        }))
        .unwrap();
        let mut b = Benettin::<2>::new(&s, &sc, 1e-6);
        b.run(
            80,
            by_period(|b, _| -> Result<(), ()> {
                doubling(b);
                Ok(())
            }),
        )
        .unwrap();
        let (ea, eb) = (a.estimates()[0].unwrap(), b.estimates()[0].unwrap());
        assert_eq!(ea.revs, 80);
        // The first period aligns the diagonal start with the stretching direction: −0.0043
        // over 80.
        assert!(
            (ea.per_rev - std::f64::consts::LN_2).abs() < 0.006,
            "{ea:?}"
        );
        assert!(
            (ea.per_rev - eb.per_rev).abs() < 1e-12 && (ea.std_err - eb.std_err).abs() < 1e-12,
            "{ea:?} vs {eb:?}"
        );
    }

    #[test]
    fn retain_keeps_the_chosen_instances_and_their_sums() {
        let s = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]];
        let mut a = Benettin::<2>::new(&s, &[[1.0, 1.0], [1.0, 2.0], [1.0, 4.0]], 1e-6);
        a.run(
            20,
            by_period(|b, _| -> Result<(), ()> {
                doubling(b);
                Ok(())
            }),
        )
        .unwrap();
        let before = a.estimates();
        a.retain(&[true, false, true]);
        assert_eq!(a.len(), 2);
        assert_eq!(a.estimates(), vec![before[0], before[2]]);
    }
}
