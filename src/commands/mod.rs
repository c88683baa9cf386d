//! The commands: what each subcommand does end to end, from a spec to written files. `spec` holds
//! the value types they share, `pass` the chunked run over an ensemble that sweep, continuation
//! and (via analysis) basin build on.

pub mod assemble;
pub mod basin;
pub mod basin_points;
pub mod checkpointed;
pub mod chunks;
pub mod continuation;
pub mod driver;
pub mod estimate;
pub mod key;
pub mod map;
pub mod merge;
pub mod orbit;
pub mod pass;
pub mod phases;
pub mod progress;
pub mod record;
pub mod resume;
pub mod settling;
pub mod spec;
pub mod stop;
pub mod sweep;
