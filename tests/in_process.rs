//! The tests that call the library in this process (analysis, integrators, parsers, the source's
//! layering), gathered in one test binary: one link instead of one per file, and their tests
//! share one harness's threads. Each module is one file of this folder, named in the table of
//! docs/TESTING.md; `cargo test --release --test in_process physics::` runs one of them.

mod analysis;
mod basin_early_stop;
mod fuzz;
mod layers;
mod paper_like;
mod physics;
mod reference_independent;
mod settling;
mod settling_check;
mod spectrum;
