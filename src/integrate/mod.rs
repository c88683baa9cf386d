//! Integrators and what they integrate: the RK4 tableau and the fixed-step SIMD ensemble (also the
//! arithmetic twin of the WGSL kernel), DOP853 and the adaptive reference driver, the
//! backend-independent description of an ensemble and its results, the bearing-load
//! statistics every backend accumulates, the Benettin pairs a Lyapunov round advances, the
//! twin of the kernel's tangent-vector (spectrum) mode, and the request to stop that every
//! integrator reads.

pub mod cancel;
pub mod dop853;
pub mod ensemble;
pub mod fixed;
pub mod loads;
pub mod pairs;
pub mod reference;
pub mod rk4;
pub mod tangent;
