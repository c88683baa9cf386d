//! A test hook that makes the GPU engine fail mid-run as a real device can:
//! `GPUSWEEP_FAULT=device-lost:N` fails its N-th chunk (from 1) and `GPUSWEEP_FAULT=map-error:N`
//! its N-th read-back, with the error a lost device or a failed map gives. The tests use it to
//! show that a failure keeps the checkpoint and that `--resume --backend cpu` finishes the run.
//!
//! The hook is in every build, read at run time: one look at an unset variable per chunk and
//! per read-back costs nothing measurable (a 41-speed f32 sweep on lavapipe: 3.62 s with the
//! hook compiled in, 3.57 s without, medians of 7 alternated runs, ratio 1.03 within a pair
//! spread of 0.83 to 1.29), and with it the tests, the binary and the Python module share one
//! compiled library instead of two. An injected error says that GPUSWEEP_FAULT injected it.

use crate::error::{Error, Result};
use std::sync::atomic::{AtomicU64, Ordering};

/// Where a fault can be injected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Site {
    /// The start of a chunk's integration (`device-lost`).
    Chunk,
    /// A buffer read-back (`map-error`).
    Map,
}

static SEEN: [AtomicU64; 2] = [AtomicU64::new(0), AtomicU64::new(0)];

/// Fails when GPUSWEEP_FAULT asks for a fault at this occurrence of `site`.
pub fn check(site: Site) -> Result<()> {
    let Ok(spec) = std::env::var("GPUSWEEP_FAULT") else {
        return Ok(());
    };
    let (kind, n) = match spec.split_once(':') {
        Some((k, n)) => (k, n.parse::<u64>().ok()),
        None => (spec.as_str(), Some(1)),
    };
    let (want, message) = match kind {
        "device-lost" => (Site::Chunk, "device lost: the device was removed or reset"),
        "map-error" => (
            Site::Map,
            "buffer map failed: the device was lost while mapping",
        ),
        _ => {
            return Err(Error::arg(
                "GPUSWEEP_FAULT",
                format!("expected device-lost:N or map-error:N, got `{spec}`"),
            ));
        }
    };
    let Some(n) = n.filter(|n| *n >= 1) else {
        return Err(Error::arg(
            "GPUSWEEP_FAULT",
            format!("N must be a whole number >= 1, got `{spec}`"),
        ));
    };
    if site != want {
        return Ok(());
    }
    let seen = SEEN[site as usize].fetch_add(1, Ordering::Relaxed) + 1;
    if seen == n {
        Err(Error::Gpu(format!(
            "{message} (injected by GPUSWEEP_FAULT={spec})"
        )))
    } else {
        Ok(())
    }
}
