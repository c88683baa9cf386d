//! Bearing-load statistics of one instance over its record window: peak resultant and peak ball
//! load, mean loaded balls, contact-loss fraction and mean force per bearing, accumulated at every
//! RK4 step point of the record window by each backend (lanes on the CPU, registers on the GPU).
//!
//! The instants are the step ends j·h, j = 1 … N of every recorded revolution except the last
//! sample's (the state after the final revolution ends the run): (record_revs − 1)·N instants,
//! equally spaced, so time fractions are instant fractions.

use crate::model::equations::Contact;
use crate::model::real::{Lanes, Real, Scalar};
use serde::Serialize;

/// Load statistics of one bearing over the record window.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct BearingLoad {
    /// Largest resultant contact force on the journal, N.
    pub peak_force_n: f64,
    /// Largest single-ball load k_b [δ]₊^1.5, N (what contact stress and fatigue life follow).
    pub peak_ball_n: f64,
    /// Time-mean number of balls in contact.
    pub mean_loaded: f64,
    /// Fraction of the time with no ball in contact (the journal rattles in its clearance).
    pub contact_loss: f64,
    /// Time-mean resultant force (f_x, f_y) on the journal, N: over a bounded steady motion the two
    /// bearings together carry the rotor's weight, which the tests use as a balance law.
    pub mean_force_n: (f64, f64),
}

/// Both bearings, right (R) then left (L), over `instants` equally spaced instants.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Loads {
    pub bearings: [BearingLoad; 2],
    pub instants: u64,
}

/// Running totals of one instance in f64: maxima, sums and counts.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LoadTotals {
    /// Largest |f|² (N²) and largest ball load (N) per bearing.
    pub peak_f2: [f64; 2],
    pub peak_q: [f64; 2],
    /// Σ f_x, Σ f_y (N) and Σ loaded balls per bearing.
    pub sum_fx: [f64; 2],
    pub sum_fy: [f64; 2],
    pub loaded: [f64; 2],
    /// Instants with no ball loaded, per bearing.
    pub unloaded: [u64; 2],
    pub instants: u64,
}

impl LoadTotals {
    /// Adds one instant of both bearings.
    pub fn add(&mut self, c: &[Contact<f64>; 2]) {
        for (b, k) in c.iter().enumerate() {
            self.peak_f2[b] = self.peak_f2[b].max(k.fx * k.fx + k.fy * k.fy);
            self.peak_q[b] = self.peak_q[b].max(k.q_max);
            self.sum_fx[b] += k.fx;
            self.sum_fy[b] += k.fy;
            self.loaded[b] += k.loaded;
            self.unloaded[b] += u64::from(k.loaded == 0.0);
        }
        self.instants += 1;
    }

    /// The statistics, or None without instants (a record of one sample has none).
    pub fn finish(&self) -> Option<Loads> {
        if self.instants == 0 {
            return None;
        }
        let n = self.instants as f64;
        let bearing = |b: usize| BearingLoad {
            peak_force_n: self.peak_f2[b].sqrt(),
            peak_ball_n: self.peak_q[b],
            mean_loaded: self.loaded[b] / n,
            contact_loss: self.unloaded[b] as f64 / n,
            mean_force_n: (self.sum_fx[b] / n, self.sum_fy[b] / n),
        };
        Some(Loads {
            bearings: [bearing(0), bearing(1)],
            instants: self.instants,
        })
    }
}

/// The same totals for L lanes in the integrator's precision, over at most one revolution (so
/// that f32 sums of up to a few thousand terms stay accurate and counts exact), then flushed
/// into each lane's f64 totals.
#[derive(Clone, Copy, Debug)]
pub struct LaneLoads<T> {
    peak_f2: [T; 2],
    peak_q: [T; 2],
    sum_fx: [T; 2],
    sum_fy: [T; 2],
    loaded: [T; 2],
    unloaded: [T; 2],
    instants: u64,
}

impl<E: Scalar, const L: usize> Default for LaneLoads<Lanes<E, L>> {
    fn default() -> Self {
        Self::new()
    }
}

impl<E: Scalar, const L: usize> LaneLoads<Lanes<E, L>> {
    pub fn new() -> Self {
        let z = [Lanes::splat(E::zero()); 2];
        LaneLoads {
            peak_f2: z,
            peak_q: z,
            sum_fx: z,
            sum_fy: z,
            loaded: z,
            unloaded: z,
            instants: 0,
        }
    }

    /// Adds one instant of both bearings, in the kernel's operation order.
    #[inline(always)]
    pub fn add(&mut self, c: &[Contact<Lanes<E, L>>; 2]) {
        let one = Lanes::splat(E::from_f64(1.0));
        for (b, k) in c.iter().enumerate() {
            self.peak_f2[b] = self.peak_f2[b].max(k.fx * k.fx + k.fy * k.fy);
            self.peak_q[b] = self.peak_q[b].max(k.q_max);
            self.sum_fx[b] += k.fx;
            self.sum_fy[b] += k.fy;
            self.loaded[b] += k.loaded;
            self.unloaded[b] += one - k.loaded.indicator();
        }
        self.instants += 1;
    }

    /// Moves the lanes' partial totals into `totals` (one per lane; extra lanes are dropped) and
    /// starts over.
    pub fn flush(&mut self, totals: &mut [LoadTotals]) {
        for (l, t) in totals.iter_mut().enumerate() {
            for b in 0..2 {
                t.peak_f2[b] = t.peak_f2[b].max(self.peak_f2[b].0[l].to_f64());
                t.peak_q[b] = t.peak_q[b].max(self.peak_q[b].0[l].to_f64());
                t.sum_fx[b] += self.sum_fx[b].0[l].to_f64();
                t.sum_fy[b] += self.sum_fy[b].0[l].to_f64();
                t.loaded[b] += self.loaded[b].0[l].to_f64();
                t.unloaded[b] += self.unloaded[b].0[l].to_f64() as u64;
            }
            t.instants += self.instants;
        }
        *self = Self::new();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contact(fx: f64, fy: f64, q: f64, n: f64) -> Contact<f64> {
        Contact {
            fx,
            fy,
            q_max: q,
            loaded: n,
        }
    }

    #[test]
    fn totals_give_peaks_means_and_loss_fraction() {
        let mut t = LoadTotals::default();
        t.add(&[contact(3.0, 4.0, 2.0, 2.0), contact(0.0, 0.0, 0.0, 0.0)]);
        t.add(&[contact(0.0, 1.0, 1.0, 1.0), contact(0.0, 2.0, 2.0, 1.0)]);
        t.add(&[contact(0.0, 0.0, 0.0, 0.0), contact(0.0, 4.0, 3.0, 3.0)]);
        t.add(&[contact(-3.0, 3.0, 4.0, 1.0), contact(0.0, 2.0, 2.0, 1.0)]);
        let l = t.finish().unwrap();
        let [r, lft] = l.bearings;
        assert_eq!(l.instants, 4);
        assert_eq!(
            (r.peak_force_n, r.peak_ball_n, r.mean_loaded, r.contact_loss),
            (5.0, 4.0, 1.0, 0.25)
        );
        assert_eq!(r.mean_force_n, (0.0, 2.0));
        assert_eq!(
            (
                lft.peak_force_n,
                lft.peak_ball_n,
                lft.mean_loaded,
                lft.contact_loss
            ),
            (4.0, 3.0, 1.25, 0.25)
        );
        assert_eq!(LoadTotals::default().finish(), None);
    }

    #[test]
    fn lanes_accumulate_like_the_f64_totals() {
        let seq = [
            [contact(3.0, 4.0, 2.0, 2.0), contact(0.0, 0.0, 0.0, 0.0)],
            [contact(-1.0, 0.5, 1.0, 1.0), contact(0.0, 2.0, 2.0, 1.0)],
        ];
        let mut want = LoadTotals::default();
        let mut lanes = LaneLoads::<Lanes<f64, 2>>::new();
        for c in &seq {
            want.add(c);
            // Lane 0 carries the sequence, lane 1 twice the forces.
            let lane = |k: &Contact<f64>| Contact {
                fx: Lanes([k.fx, 2.0 * k.fx]),
                fy: Lanes([k.fy, 2.0 * k.fy]),
                q_max: Lanes([k.q_max, 2.0 * k.q_max]),
                loaded: Lanes([k.loaded, k.loaded]),
            };
            lanes.add(&[lane(&c[0]), lane(&c[1])]);
        }
        let mut got = [LoadTotals::default(); 2];
        lanes.flush(&mut got);
        assert_eq!(got[0], want);
        assert_eq!(got[1].peak_f2[0], 4.0 * want.peak_f2[0]);
        assert_eq!(got[1].unloaded, want.unloaded);
        assert_eq!(lanes.instants, 0, "flush starts over");
    }
}
