//! Everything that writes files: atomic output, the checkpoint's parts, the sample stream (CSV or
//! Parquet), CSV and JSON, tables rendered to Markdown and HTML, plots, and the pages (index.html,
//! regimes.md, continuation.md).

pub mod atomic;
pub mod columnar;
pub mod csv;
pub mod figures;
pub mod maps;
pub mod names;
pub mod pages;
pub mod palette;
pub mod parts;
pub mod plot;
pub mod samples;
pub mod table;
pub mod units;
