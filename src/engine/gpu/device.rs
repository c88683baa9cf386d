//! Opening a Vulkan adapter through wgpu and the device-side plumbing every kernel run needs:
//! pipelines, storage buffers, read-back and the workgroup grid.

use super::kernel::WORKGROUP;
use super::pool::Pool;
use crate::error::{Error, Result};
use std::sync::{Arc, Mutex};

/// An opened GPU: adapter description, device and queue.
pub struct Gpu {
    pub info: wgpu::AdapterInfo,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub has_f64: bool,
    /// Whether the device was opened with TIMESTAMP_QUERY (device-busy time in run.json).
    pub has_timestamps: bool,
    pub limits: wgpu::Limits,
    /// Free device buffers, reused by the next kernel run that needs one of the same kind.
    pub pool: Pool,
    errors: Arc<Mutex<Vec<String>>>,
}

/// Most bytes of free buffers a device's pool keeps: about one kernel run's worth (on a CPU
/// driver, whose device memory is host memory, a small share, within the memory estimate).
const POOL_LIMIT: u64 = 3 << 30;
const CPU_DRIVER_POOL_LIMIT: u64 = 16 << 20;

/// Why no GPU could be opened. The first two mean there is nothing to open (a test may skip on
/// them); `Device` is a failure of an adapter that exists.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum OpenError {
    #[error("no Vulkan adapter found (install a GPU driver, or mesa-vulkan-drivers for lavapipe)")]
    NoAdapter,
    #[error("no Vulkan adapter supports SHADER_F64 (use --precision f32)")]
    NoF64Adapter,
    #[error("adapter {adapter}: request_device failed: {msg}")]
    Device { adapter: String, msg: String },
}

impl OpenError {
    /// Whether the error says that no (suitable) adapter exists, as opposed to one failing.
    pub fn is_missing_adapter(&self) -> bool {
        matches!(self, OpenError::NoAdapter | OpenError::NoF64Adapter)
    }
}

fn type_rank(t: wgpu::DeviceType) -> u32 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    }
}

/// Set once the Vulkan drivers have been loaded (to list the adapters): they stay in memory,
/// which the memory estimate counts even for a run that then chose the CPU.
static PROBED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether this process has loaded the Vulkan drivers.
pub fn probed() -> bool {
    PROBED.load(std::sync::atomic::Ordering::Relaxed)
}

impl Gpu {
    /// The Vulkan adapters, GPUs first (discrete, integrated, virtual), CPU drivers last: the
    /// order --devices indexes.
    pub fn adapters() -> Vec<wgpu::Adapter> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::VULKAN;
        let instance = wgpu::Instance::new(desc);
        let mut adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::VULKAN));
        adapters.sort_by_key(|a| type_rank(a.get_info().device_type));
        if !adapters.is_empty() {
            PROBED.store(true, std::sync::atomic::Ordering::Relaxed);
        }
        adapters
    }

    /// Opens the best Vulkan adapter: a discrete or integrated GPU first, a CPU driver (lavapipe)
    /// otherwise. Err says why none could be used.
    pub fn open(need_f64: bool) -> std::result::Result<Gpu, OpenError> {
        Gpu::open_adapter(Gpu::best(need_f64)?)
    }

    /// The adapter `open` opens, not yet opened: a device costs memory (lavapipe's takes 67 MB
    /// at creation, heaptrack), which a caller that only needs to know the adapter's type saves.
    pub fn best(need_f64: bool) -> std::result::Result<wgpu::Adapter, OpenError> {
        let adapters = Gpu::adapters();
        if adapters.is_empty() {
            return Err(OpenError::NoAdapter);
        }
        if need_f64 {
            adapters
                .into_iter()
                .find(|a| a.features().contains(wgpu::Features::SHADER_F64))
                .ok_or(OpenError::NoF64Adapter)
        } else {
            Ok(adapters.into_iter().next().expect("non-empty"))
        }
    }

    /// Opens `adapter` as a device of its own (with SHADER_F64 and TIMESTAMP_QUERY where it
    /// offers them); one adapter may be opened several times.
    pub fn open_adapter(adapter: wgpu::Adapter) -> std::result::Result<Gpu, OpenError> {
        let info = adapter.get_info();
        let has_f64 = adapter.features().contains(wgpu::Features::SHADER_F64);
        let has_timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let limits = adapter.limits();
        let mut features = if has_f64 {
            wgpu::Features::SHADER_F64
        } else {
            wgpu::Features::empty()
        };
        if has_timestamps {
            features |= wgpu::Features::TIMESTAMP_QUERY;
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("gpusweep"),
            required_features: features,
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| OpenError::Device {
            adapter: info.name.clone(),
            msg: e.to_string(),
        })?;
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            sink.lock().unwrap().push(e.to_string())
        }));
        let lost = errors.clone();
        device.set_device_lost_callback(move |reason, msg| {
            lost.lock()
                .unwrap()
                .push(format!("device lost ({reason:?}): {msg}"))
        });
        let pool = Pool::new(if info.device_type == wgpu::DeviceType::Cpu {
            CPU_DRIVER_POOL_LIMIT
        } else {
            POOL_LIMIT
        });
        Ok(Gpu {
            info,
            device,
            queue,
            has_f64,
            has_timestamps,
            limits,
            pool,
            errors,
        })
    }

    pub fn check_errors(&self) -> Result<()> {
        let errs = std::mem::take(&mut *self.errors.lock().unwrap());
        if errs.is_empty() {
            Ok(())
        } else {
            Err(Error::Gpu(errs.join("; ")))
        }
    }

    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, driver {} {})",
            self.info.name, self.info.device_type, self.info.driver, self.info.driver_info
        )
    }

    /// Builds a compute pipeline from WGSL source with values for its pipeline-overridable
    /// constants, reporting compile errors as Err.
    pub fn pipeline(
        &self,
        label: &str,
        source: &str,
        constants: &[(&str, f64)],
    ) -> Result<wgpu::ComputePipeline> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let desc = wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        };
        let module = self.device.create_shader_module(desc);
        let pipeline = self
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(label),
                layout: None,
                module: &module,
                entry_point: Some("main"),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants,
                    ..Default::default()
                },
                cache: None,
            });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::Gpu(format!("{label}: {e}")));
        }
        Ok(pipeline)
    }

    /// A storage buffer from the pool holding `contents` (written before the next submission;
    /// bytes past them are whatever the buffer last held, and no kernel reads them).
    pub fn storage(&self, label: &str, contents: &[u8], extra: wgpu::BufferUsages) -> wgpu::Buffer {
        let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | extra;
        let b = self.buffer(label, contents.len() as u64, usage);
        if !contents.is_empty() {
            self.queue.write_buffer(&b, 0, contents);
        }
        b
    }

    /// Zeroes `b` (which needs COPY_DST) before the next submission's work.
    pub fn clear(&self, b: &wgpu::Buffer) {
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.clear_buffer(b, 0, None);
        self.queue.submit([enc.finish()]);
    }

    /// A buffer of at least `size` bytes with `usage` from the pool, its contents undefined.
    pub fn buffer(&self, label: &str, size: u64, usage: wgpu::BufferUsages) -> wgpu::Buffer {
        self.pool.take(&self.device, label, size, usage)
    }

    /// Copies the first `size` bytes of `src` back to the host through a staging buffer of the
    /// pool.
    pub fn read_back(&self, src: &wgpu::Buffer, size: u64) -> Result<Vec<u8>> {
        self.read_back_at(src, 0, size)
    }

    /// Copies `size` bytes of `src` from byte `offset` on (both multiples of 4) back to the
    /// host through a staging buffer of the pool.
    pub fn read_back_at(&self, src: &wgpu::Buffer, offset: u64, size: u64) -> Result<Vec<u8>> {
        let staging = self.staging(size);
        let data = self.read_back_via(src, offset, &staging, size)?;
        // Unmapped again by a read that completed: safe to hand out.
        self.pool.give(staging);
        Ok(data)
    }

    /// A MAP_READ staging buffer of at least `size` bytes from the pool, to be reused across
    /// read-backs.
    pub fn staging(&self, size: u64) -> wgpu::Buffer {
        self.buffer(
            "staging",
            size,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        )
    }

    /// Copies `size` bytes of `src` from byte `offset` on back to the host through `staging` (at
    /// least `size` bytes, MAP_READ | COPY_DST), which is unmapped again afterwards.
    pub fn read_back_via(
        &self,
        src: &wgpu::Buffer,
        offset: u64,
        staging: &wgpu::Buffer,
        size: u64,
    ) -> Result<Vec<u8>> {
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(src, offset, staging, 0, size);
        self.queue.submit([enc.finish()]);
        let slice = staging.slice(..size);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: None,
            })
            .map_err(|e| Error::Gpu(format!("poll: {e}")))?;
        rx.recv()
            .map_err(|e| Error::Gpu(format!("map: {e}")))?
            .map_err(|e| Error::Gpu(format!("map: {e}")))?;
        let data = slice
            .get_mapped_range()
            .map_err(|e| Error::Gpu(format!("mapped range: {e}")))?
            .to_vec();
        staging.unmap();
        self.check_errors()?;
        Ok(data)
    }

    /// Runs `copies` (source, source offset, destination, destination offset, bytes) in one
    /// submission, then maps the first bytes of each of `staging` (MAP_READ buffers) and returns
    /// their contents; one wait in all.
    pub fn copy_and_map(
        &self,
        copies: &[(&wgpu::Buffer, u64, &wgpu::Buffer, u64, u64)],
        staging: &[(&wgpu::Buffer, u64)],
    ) -> Result<Vec<Vec<u8>>> {
        let mut enc = self.device.create_command_encoder(&Default::default());
        for (src, so, dst, d_off, size) in copies {
            enc.copy_buffer_to_buffer(src, *so, dst, *d_off, *size);
        }
        let index = self.queue.submit([enc.finish()]);
        self.map_after(index, staging)
    }

    /// Waits for submission `index` only (later ones keep the device busy), then maps the first
    /// bytes of each of `staging` (MAP_READ buffers written by it) and returns their contents.
    pub fn map_after(
        &self,
        index: wgpu::SubmissionIndex,
        staging: &[(&wgpu::Buffer, u64)],
    ) -> Result<Vec<Vec<u8>>> {
        #[cfg(feature = "fault-injection")]
        super::fault::check(super::fault::Site::Map)?;
        let (tx, rx) = std::sync::mpsc::channel();
        for (k, (buf, size)) in staging.iter().enumerate() {
            let tx = tx.clone();
            buf.slice(..*size).map_async(wgpu::MapMode::Read, move |r| {
                let _ = tx.send((k, r));
            });
        }
        drop(tx);
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(index),
                timeout: None,
            })
            .map_err(|e| Error::Gpu(format!("poll: {e}")))?;
        for (_, r) in rx.iter() {
            r.map_err(|e| Error::Gpu(format!("map: {e}")))?;
        }
        let mut out = Vec::with_capacity(staging.len());
        for (buf, size) in staging {
            out.push(
                buf.slice(..*size)
                    .get_mapped_range()
                    .map_err(|e| Error::Gpu(format!("mapped range: {e}")))?
                    .to_vec(),
            );
            buf.unmap();
        }
        self.check_errors()?;
        Ok(out)
    }

    /// Workgroup grid covering `n` invocations within the per-dimension limit.
    pub fn grid(&self, n: u32) -> (u32, u32) {
        let groups = n.div_ceil(WORKGROUP).max(1);
        let maxd = self.limits.max_compute_workgroups_per_dimension.max(1);
        let x = groups.min(maxd);
        (x, groups.div_ceil(x))
    }
}
