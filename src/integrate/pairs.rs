//! Benettin pairs: what one round of a largest-Lyapunov-exponent run advances (reference states,
//! their perturbed copies, the per-block log-stretch sums), so that an engine can run a whole
//! round at once (on the GPU: in the kernel, with no host round trip per revolution).

/// Blocks a Benettin run is split into for its standard error.
pub const BLOCKS: usize = 10;

/// One stretch of a Benettin run: `periods` forcing periods, the first of them `first` periods
/// after the start of the whole run, period k of the round adding its log-stretch to block
/// `block(k)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Round {
    pub first: u32,
    pub periods: u32,
    /// Periods per block; the last block of the round takes any remainder.
    pub per_block: u32,
    /// The round's first block, and how many blocks it fills.
    pub block0: u32,
    pub n_blocks: u32,
}

impl Round {
    /// The first round of a run of `periods` periods: BLOCKS blocks, the last taking any
    /// remainder.
    pub fn whole(periods: u32) -> Round {
        Round {
            first: 0,
            periods,
            per_block: (periods / BLOCKS as u32).max(1),
            block0: 0,
            n_blocks: BLOCKS as u32,
        }
    }

    /// The block period k of the round (0-based) adds to.
    pub fn block(&self, k: u32) -> usize {
        (self.block0 + (k / self.per_block).min(self.n_blocks - 1)) as usize
    }
}

/// Where a perturbed copy integrated alongside its reference's own run ended (the tracked
/// partner of integrate::ensemble::Tracking): the first round of a Benettin run,
/// `Round::whole(periods)`, done inside the integration, from which `Benettin::resumed` goes on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairEnd {
    /// The copy's state when the run ended, SI.
    pub partner: crate::model::equations::State<f64>,
    /// Σ ln(d/d0) over each block.
    pub blocks: [f64; BLOCKS],
    /// False once the separation was not a positive finite number.
    pub ok: bool,
    /// Periods the copy was carried.
    pub periods: u32,
}

/// The pairs of a Benettin run: `batch` holds the reference states first, then their perturbed
/// copies in the same order; separations are measured in units of `scales` and renormalised to
/// `d0` after every period.
pub struct Pairs<'a, const D: usize> {
    pub batch: &'a mut [[f64; D]],
    pub scales: &'a [[f64; D]],
    pub d0: f64,
    /// Σ ln(d/d0) over each block, per instance.
    pub blocks: &'a mut [[f64; BLOCKS]],
    /// False once an instance's separation was not a positive finite number (or a state failed).
    pub ok: &'a mut [bool],
}

impl<const D: usize> Pairs<'_, D> {
    pub fn len(&self) -> usize {
        self.scales.len()
    }

    pub fn is_empty(&self) -> bool {
        self.scales.is_empty()
    }

    /// Measures and renormalises the separation of every instance after one period, adding its
    /// log-stretch to block `b` (the host's step; the GPU kernel does the same in its precision).
    pub fn renormalise(&mut self, b: usize) {
        let n = self.len();
        for i in 0..n {
            let r = self.batch[i];
            match renormalise(&r, &mut self.batch[n + i], &self.scales[i], self.d0) {
                Some(ln) if self.ok[i] => self.blocks[i][b] += ln,
                _ => self.ok[i] = false,
            }
        }
    }

    /// Runs `round` one period at a time: `advance(batch, k)` advances every state of the batch
    /// by the k-th period since the start of the whole run.
    pub fn by_period<E>(
        &mut self,
        round: Round,
        mut advance: impl FnMut(&mut [[f64; D]], u32) -> Result<(), E>,
    ) -> Result<(), E> {
        for k in 0..round.periods {
            advance(self.batch, round.first + k)?;
            self.renormalise(round.block(k));
        }
        Ok(())
    }
}

/// Renormalises the perturbed copy `p` of reference `r` to the scaled separation `d0` and
/// returns ln(d/d0), d the separation before; None (and `p` untouched) where d is not a positive
/// finite number. The one copy of the host's arithmetic: `Pairs` and the CPU kernel's tracked
/// partner (integrate::fixed) both call it.
pub fn renormalise<const D: usize>(
    r: &[f64; D],
    p: &mut [f64; D],
    scale: &[f64; D],
    d0: f64,
) -> Option<f64> {
    let d = (0..D)
        .map(|c| ((p[c] - r[c]) / scale[c]).powi(2))
        .sum::<f64>()
        .sqrt();
    if !(d.is_finite() && d > 0.0) {
        return None;
    }
    *p = std::array::from_fn(|c| r[c] + (p[c] - r[c]) * (d0 / d));
    Some((d / d0).ln())
}

/// The perturbed copy of `state` a Benettin run starts from: `d0` (scaled) along the diagonal.
pub fn perturbed<const D: usize>(state: &[f64; D], scale: &[f64; D], d0: f64) -> [f64; D] {
    let dir = 1.0 / (D as f64).sqrt();
    std::array::from_fn(|c| state[c] + d0 * dir * scale[c])
}

/// A block's log-stretch kept as a product m·2^(32·e) on a device without a logarithm: each
/// period multiplies m by d/d0 and rescales by 2^±32 (exact) when it leaves [2^-32, 2^32].
/// ln of the product, for the host.
pub fn log_of_product(m: f64, e: f64) -> f64 {
    m.ln() + e * 32.0 * std::f64::consts::LN_2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounds_put_periods_in_their_blocks_and_the_last_block_takes_the_rest() {
        let r = Round {
            first: 0,
            periods: 25,
            per_block: 2,
            block0: 0,
            n_blocks: 10,
        };
        assert_eq!(
            (0..25).map(|k| r.block(k)).collect::<Vec<_>>()[18..],
            [9, 9, 9, 9, 9, 9, 9]
        );
        let ext = Round {
            first: 40,
            periods: 40,
            per_block: 8,
            block0: 5,
            n_blocks: 5,
        };
        assert_eq!(
            (ext.block(0), ext.block(7), ext.block(8), ext.block(39)),
            (5, 5, 6, 9)
        );
    }

    #[test]
    fn a_rescaled_product_gives_the_sum_of_logs() {
        // Stretches whose product overflows f32 many times over: the 2^±32 bookkeeping keeps it.
        let ratios = [3.7e5f32, 2.1e-3, 9.9e7, 1.5e4, 4.4e6, 8.0e-9, 7.7e8, 1.01];
        let (mut m, mut e) = (1.0f32, 0.0f32);
        for r in ratios {
            m *= r;
            if m > 4294967296.0 {
                m *= 1.0 / 4294967296.0;
                e += 1.0;
            } else if m < 1.0 / 4294967296.0 {
                m *= 4294967296.0;
                e -= 1.0;
            }
        }
        let want: f64 = ratios.iter().map(|r| (*r as f64).ln()).sum();
        let got = log_of_product(m as f64, e as f64);
        assert!((got - want).abs() < 1e-5, "{got} vs {want}");
    }
}
