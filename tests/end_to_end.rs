//! The tests that run the binary end to end (`CARGO_BIN_EXE_gpusweep`), gathered in one test
//! binary: one link instead of one per file, and their tests share one harness's threads. Each
//! module is one file of this folder, named in the table of docs/TESTING.md; `cargo test
//! --release --test end_to_end safety::` runs one of them.

mod common;

mod browser;
mod cli;
mod continuation;
mod long_runs;
mod params;
mod safety;
