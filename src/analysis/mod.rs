//! What the motion is: Lyapunov exponents, classification of Poincaré sets, spectra, attractors,
//! and regime tables, computed from the samples any backend produced (engines are
//! reached only through the `Engine` trait, for the Benettin runs).

pub mod attractors;
pub mod classify;
pub mod coexistence;
pub mod continuation;
pub mod indicators;
pub mod lyapunov;
pub mod lyapunov_spectrum;
pub mod recurrence;
pub mod regimes;
pub mod settle;
pub mod spectrum;
pub mod summary;
pub mod torus;
