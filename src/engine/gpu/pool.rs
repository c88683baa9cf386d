//! Device buffers kept for reuse: a kernel run takes its buffers from the device's pool and
//! gives them back when it ends, so that a sweep allocates each size of buffer once, not once
//! per chunk, Benettin round, dense window and read-back.

use std::sync::Mutex;

/// What the pool has done so far (tests, and run.json's backend counts).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct PoolCounts {
    /// Buffers allocated on the device.
    pub created: u64,
    /// Buffers handed out again instead.
    pub reused: u64,
}

/// Free buffers of one device, and its counts.
pub struct Pool {
    inner: Mutex<Inner>,
    /// Most bytes of free buffers kept; past it the oldest are released to the driver.
    limit: u64,
}

#[derive(Default)]
struct Inner {
    /// Oldest first.
    free: Vec<wgpu::Buffer>,
    held: u64,
    counts: PoolCounts,
}

/// Sizes are rounded up to a multiple of this, so that windows of nearly the same size share
/// buffers (and every size is a valid binding size).
const GRAIN: u64 = 256;

impl Pool {
    /// A pool that keeps at most `limit` bytes of free buffers.
    pub fn new(limit: u64) -> Pool {
        Pool {
            inner: Mutex::new(Inner::default()),
            limit,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A buffer of at least `size` bytes with exactly `usage`: the smallest free one of at most
    /// twice the size, or a new one. Its contents are whatever it last held: the caller writes
    /// or clears what the kernel reads before writing it.
    pub fn take(
        &self,
        device: &wgpu::Device,
        label: &str,
        size: u64,
        usage: wgpu::BufferUsages,
    ) -> wgpu::Buffer {
        let size = size.max(16).div_ceil(GRAIN) * GRAIN;
        let mut p = self.lock();
        let best = p
            .free
            .iter()
            .enumerate()
            .filter(|(_, b)| b.usage() == usage && b.size() >= size && b.size() <= 2 * size)
            .min_by_key(|(_, b)| b.size())
            .map(|(i, _)| i);
        if let Some(i) = best {
            let b = p.free.remove(i);
            p.held -= b.size();
            p.counts.reused += 1;
            return b;
        }
        p.counts.created += 1;
        drop(p);
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        })
    }

    /// Takes `b` back for reuse. It must be unmapped (a read-back that completed).
    pub fn give(&self, b: wgpu::Buffer) {
        let mut p = self.lock();
        p.held += b.size();
        p.free.push(b);
        while p.held > self.limit && !p.free.is_empty() {
            let old = p.free.remove(0);
            p.held -= old.size();
        }
    }

    pub fn counts(&self) -> PoolCounts {
        self.lock().counts
    }

    /// Bytes of free buffers held.
    pub fn held(&self) -> u64 {
        self.lock().held
    }
}
