//! gpusweep: ensemble integration of a rolling bearing–rotor model over speed, initial condition
//! and parameters, on the GPU (WGSL through wgpu) and on the CPU, with an adaptive reference.
//!
//! Layers, each using only those listed before it (tests/layers.rs enforces this; the design is
//! in docs/ARCHITECTURE.md): error, files, model, integrate, engine, analysis, report, commands,
//! cli.

pub mod analysis;
pub mod cli;
pub mod commands;
pub mod engine;
pub mod error;
pub mod files;
pub mod integrate;
pub mod model;
pub mod report;
