//! Jumps along a continuation branch: where the response amplitude changes abruptly between
//! neighbouring parameter values, as at the saddle-node ends of a hysteresis band.
//!
//! Criterion: between neighbours i and i+1 the amplitude changes by more than JUMP_REL of the
//! larger of the two, and by more than JUMP_MEDIAN times the median change between neighbours
//! along the branch. The first rejects the smooth growth of a resonance peak, the second makes
//! the criterion scale-free.

use super::summary::Summary;

pub const JUMP_REL: f64 = 0.25;
pub const JUMP_MEDIAN: f64 = 10.0;

/// A jump between two neighbouring parameter values, in the order the branch was followed.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Jump {
    pub from_param: f64,
    pub to_param: f64,
    pub from_amplitude: f64,
    pub to_amplitude: f64,
}

/// Jumps of `amp` along `params` (both in the order of the branch).
pub fn jumps(params: &[f64], amp: &[f64]) -> Vec<Jump> {
    let d: Vec<f64> = amp.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    if d.is_empty() {
        return vec![];
    }
    let mut sorted = d.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    (0..d.len())
        .filter(|&i| {
            d[i] > JUMP_REL * amp[i].abs().max(amp[i + 1].abs()) && d[i] > JUMP_MEDIAN * median
        })
        .map(|i| Jump {
            from_param: params[i],
            to_param: params[i + 1],
            from_amplitude: amp[i],
            to_amplitude: amp[i + 1],
        })
        .collect()
}

/// A jump found along one continuation chain.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainJump {
    /// "up" or "down".
    pub direction: String,
    /// The initial condition the chain started from.
    pub chain: u32,
    pub jump: Jump,
}

/// Jumps of every chain (initial condition) of one direction's summaries. The amplitude is the
/// peak-to-peak x_p over the dense window where there is one, else the Poincaré set's extent.
pub fn chain_jumps(direction: &str, summaries: &[Summary], n_chains: usize) -> Vec<ChainJump> {
    let mut out = Vec::new();
    for chain in 0..n_chains as u32 {
        let rows: Vec<&Summary> = summaries.iter().filter(|r| r.ic == chain).collect();
        let params: Vec<f64> = rows.iter().map(|r| r.omega).collect();
        let amps: Vec<f64> = rows
            .iter()
            .map(|r| {
                if r.xp_pp_dense.is_finite() {
                    r.xp_pp_dense
                } else {
                    r.x_p().size()
                }
            })
            .collect();
        out.extend(jumps(&params, &amps).into_iter().map(|jump| ChainJump {
            direction: direction.to_string(),
            chain,
            jump,
        }));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_step_not_the_slope() {
        let p: Vec<f64> = (0..50).map(|i| i as f64).collect();
        let a: Vec<f64> = p
            .iter()
            .map(|&x| {
                if x < 30.0 {
                    1.0 + 0.05 * x
                } else {
                    0.2 + 0.001 * x
                }
            })
            .collect();
        let j = jumps(&p, &a);
        assert_eq!(j.len(), 1);
        assert_eq!((j[0].from_param, j[0].to_param), (29.0, 30.0));
        assert!(
            jumps(
                &p,
                &p.iter().map(|x| 1.0 + x * x * 1e-3).collect::<Vec<_>>()
            )
            .is_empty()
        );
    }
}
