//! The command line: `args` holds the clap types and dispatch, `choices` the option value lists
//! and the library enums they select, `values` the parsers that turn user text (speeds, states,
//! IC sets, axes) into spec values.

pub mod args;
pub mod choices;
pub mod values;
