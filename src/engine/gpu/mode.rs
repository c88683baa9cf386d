//! `Mode`: what one kernel run does besides integrating, which picks its pipeline, its buffers
//! and what is read back.

use crate::integrate::pairs::Round;
use crate::model::equations::State;

/// What a run of the kernel does besides integrating: nothing (advance by a revolution), record
/// the samples and loads of its whole record window on the device (read later in host batches),
/// stream x_p at every step out window by window (the dense spectral window), or advance
/// Benettin pairs through one round, streaming the references' samples out window by window
/// (and keeping the references' dense window on the device, where asked).
#[derive(Clone, Copy)]
pub(super) enum Mode<'a> {
    Advance,
    Resident,
    /// x_p at every step, streamed out window by window.
    Dense,
    Pairs {
        round: Round,
        rev0: u64,
        scales: &'a [State<f64>],
        d0: f64,
        /// Steps from the round's start whose reference x_p is kept (the dense window): 0 or
        /// DENSE_REVS × steps per revolution.
        dense_steps: u32,
    },
    /// The state and `k` tangent vectors from revolution `rev0` on (the spectrum), the vectors
    /// made dimensionless by `scales`, `per_block` periods per block.
    Tangent {
        k: u32,
        rev0: u64,
        per_block: u32,
        scales: &'a [State<f64>],
    },
}
