//! The chunk scheduler: a run's missing instances cut into chunks, and the chunks shared out
//! to one thread per engine.

use crate::engine::backend::Engine;
use crate::error::Result;
use std::ops::Range;

/// What is done with one chunk: (the engine, its index, the chunk's instances).
pub type ChunkWork<'a> = dyn Fn(&mut dyn Engine, usize, Range<u64>) -> Result<()> + Sync + 'a;

/// Runs `work(engine, k, chunk)` over the chunks `todo`: in order on one engine, or on a
/// thread per engine, each taking the next chunk from a shared queue (--devices); the first
/// error stops every engine before its next chunk and is returned.
pub fn run_chunks(
    engines: &mut [&mut dyn Engine],
    todo: Vec<Range<u64>>,
    work: &ChunkWork,
) -> Result<()> {
    if let [engine] = engines {
        return todo.into_iter().try_for_each(|r| work(&mut **engine, 0, r));
    }
    let queue = std::sync::Mutex::new(todo.into_iter());
    let failed = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|sc| {
        let handles: Vec<_> = engines
            .iter_mut()
            .enumerate()
            .map(|(k, engine)| {
                let (queue, failed) = (&queue, &failed);
                sc.spawn(move || -> Result<()> {
                    while !failed.load(std::sync::atomic::Ordering::Relaxed) {
                        let Some(r) = queue.lock().unwrap().next() else {
                            break;
                        };
                        if let Err(e) = work(&mut **engine, k, r) {
                            failed.store(true, std::sync::atomic::Ordering::Relaxed);
                            return Err(e);
                        }
                    }
                    Ok(())
                })
            })
            .collect();
        let mut first = Ok(());
        for h in handles {
            let r = h.join().expect("a device's worker thread panicked");
            if first.is_ok() {
                first = r;
            }
        }
        first
    })
}

/// `missing` cut into chunks of at most `chunk` instances (a multiple of the unit).
pub fn chunks(missing: Vec<Range<u64>>, chunk: u64) -> Vec<Range<u64>> {
    missing
        .into_iter()
        .flat_map(|r| {
            (r.start..r.end)
                .step_by(chunk as usize)
                .map(move |a| a..(a + chunk).min(r.end))
        })
        .collect()
}
