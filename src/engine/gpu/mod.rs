//! The GPU backend's host side: the device, the kernel's struct mirrors and source, and the
//! engine that runs shaders/rk4.wgsl over chunks of an ensemble, and (with the `fault-injection`
//! feature) a fault hook for tests.

pub mod device;
pub mod engine;
#[cfg(feature = "fault-injection")]
pub mod fault;
pub mod kernel;
pub mod pool;
