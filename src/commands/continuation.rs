//! `--continuation up|down|both`: each speed starts from the previous speed's final state (one
//! chain per initial condition), a complete sweep per direction, then the jumps along every
//! chain (jumps.csv, continuation.md) and the up/down overlay.

use super::assemble::SweepOutcome;
use super::driver::run_pass;
use super::spec::{Continuation, Direction, SweepSpec};
use crate::analysis::continuation::chain_jumps;
use crate::engine::backend::Engine;
use crate::error::Result;
use crate::model::config::Config;
use crate::report::csv::write_jumps;
use crate::report::figures::write_continuation_plot;
use crate::report::pages::write_continuation_md;

/// Runs the directions `c` asks for into `spec.out/up` and `spec.out/down`; returns the last
/// direction's outcome with every file of the run.
pub fn run_continuation(
    cfg: &Config,
    spec: &SweepSpec,
    c: Continuation,
    command: Vec<String>,
    engine: &mut dyn Engine,
) -> Result<SweepOutcome> {
    let dirs = match c {
        Continuation::Up => vec![Direction::Up],
        Continuation::Down => vec![Direction::Down],
        Continuation::Both => vec![Direction::Up, Direction::Down],
    };
    let mut outcomes = Vec::new();
    for d in dirs {
        let sub = SweepSpec {
            out: spec.out.join(d.name()),
            ..spec.clone()
        };
        outcomes.push((
            d,
            run_pass(cfg, &sub, command.clone(), Some(d), &mut [&mut *engine])?,
        ));
    }
    let jumps: Vec<_> = outcomes
        .iter()
        .flat_map(|(d, o)| chain_jumps(d.name(), &o.summaries, spec.ics.len()))
        .collect();
    let mut files = vec![write_jumps(&spec.out, &jumps)?];
    let passes: Vec<(&str, &[_])> = outcomes
        .iter()
        .map(|(d, o)| (d.name(), &o.diagram[..]))
        .collect();
    files.extend(write_continuation_plot(&spec.out, &passes)?);
    files.push(write_continuation_md(&spec.out, &jumps)?);
    let (_, mut last) = outcomes.pop().expect("at least one direction");
    last.files.extend(files);
    for (_, o) in outcomes {
        last.files.extend(o.files);
    }
    Ok(last)
}
