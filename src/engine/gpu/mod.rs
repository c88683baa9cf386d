//! The GPU backend's host side: the device, the kernel's struct mirrors and source, and the
//! engine that runs shaders/rk4.wgsl over chunks of an ensemble, and a fault hook for tests
//! (`GPUSWEEP_FAULT`, read at run time).
//!
//! The engine is split by job, each file using only those listed before it: `mode` (what a
//! kernel run does), `engine` (`GpuEngine`, its sizes and pipelines), `window` (steps per
//! dispatch and each window's steps), `buffers` (one run's device buffers), `readback` (what the
//! host reads back), `dispatch` (one run recorded and submitted window by window), `resident`
//! (the record window kept on the device, read back batch by batch), `rounds` (Benettin rounds
//! and spectra) and `backend` (the `Engine` trait over them).

mod backend;
mod buffers;
pub mod device;
mod dispatch;
pub mod engine;
pub mod fault;
pub mod kernel;
mod mode;
pub mod pool;
mod readback;
mod resident;
mod rounds;
pub mod window;
