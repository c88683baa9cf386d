//! Opening a GPU adapter through wgpu (Vulkan, Metal, DX12 or GL) and the device-side plumbing
//! every kernel run needs: pipelines, storage buffers, read-back and the workgroup grid.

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

/// The graphics APIs adapters are taken from (--gpu-backend): one, or every one wgpu reaches on
/// this platform (`Auto`, which wgpu's own WGPU_BACKEND variable narrows where it is set).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GpuApi {
    #[default]
    Auto,
    Vulkan,
    Metal,
    Dx12,
    Gl,
}

impl GpuApi {
    /// The wgpu backends this choice enumerates.
    pub fn backends(self) -> wgpu::Backends {
        use wgpu::Backends as B;
        match self {
            GpuApi::Auto => B::from_env().unwrap_or(B::VULKAN | B::METAL | B::DX12 | B::GL),
            GpuApi::Vulkan => B::VULKAN,
            GpuApi::Metal => B::METAL,
            GpuApi::Dx12 => B::DX12,
            GpuApi::Gl => B::GL,
        }
    }

    /// The backends as the user names them ("vulkan, gl"), for messages.
    pub fn names(self) -> String {
        let b = self.backends();
        let names: Vec<&str> = wgpu::Backend::ALL
            .iter()
            .filter(|k| b.contains(wgpu::Backends::from(**k)))
            .map(|k| k.to_str())
            .collect();
        names.join(", ")
    }
}

/// Why no GPU could be opened. The first two mean there is nothing to open (a test may skip on
/// them); `Device` is a failure of an adapter that exists, `Unfit` one the kernel cannot run on.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum OpenError {
    #[error(
        "no GPU adapter found through {apis} (install a GPU driver, or mesa-vulkan-drivers for \
            lavapipe)"
    )]
    NoAdapter { apis: String },
    #[error(
        "no GPU adapter through {apis} supports SHADER_F64 (the GL and Metal backends offer \
            none; use --precision f32)"
    )]
    NoF64Adapter { apis: String },
    #[error("adapter {adapter}: request_device failed: {msg}")]
    Device { adapter: String, msg: String },
    #[error("adapter {adapter}: {why}; the kernel cannot run on it")]
    Unfit { adapter: String, why: String },
}

impl OpenError {
    /// Whether the error says that no (suitable) adapter exists, as opposed to one failing.
    pub fn is_missing_adapter(&self) -> bool {
        matches!(
            self,
            OpenError::NoAdapter { .. } | OpenError::NoF64Adapter { .. }
        )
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

/// Within a device type, the API the kernel is taken through first: the native compute APIs,
/// then GL (no f64, and a translation to GLSL).
fn api_rank(b: wgpu::Backend) -> u32 {
    match b {
        wgpu::Backend::Vulkan => 0,
        wgpu::Backend::Metal => 1,
        wgpu::Backend::Dx12 => 2,
        wgpu::Backend::Gl => 3,
        _ => 4,
    }
}

/// Where an adapter comes in the list: by device type, then by API.
fn rank(a: &wgpu::AdapterInfo) -> (u32, u32) {
    (type_rank(a.device_type), api_rank(a.backend))
}

/// Storage buffers the kernel binds at once (shaders/rk4.wgsl, bindings 1 to 9).
pub const KERNEL_STORAGE_BUFFERS: u32 = 9;

/// What `adapter` lacks for the kernel to run at all (binding and workgroup limits, compute
/// shaders), if anything: checked per adapter, since GL and mobile adapters may offer less
/// than wgpu's defaults.
pub fn unfit(adapter: &wgpu::Adapter) -> Option<String> {
    let l = adapter.limits();
    if l.max_storage_buffers_per_shader_stage < KERNEL_STORAGE_BUFFERS {
        return Some(format!(
            "{} storage buffers per shader stage, the kernel binds {KERNEL_STORAGE_BUFFERS}",
            l.max_storage_buffers_per_shader_stage
        ));
    }
    let group = l
        .max_compute_workgroup_size_x
        .min(l.max_compute_invocations_per_workgroup);
    if group < WORKGROUP {
        return Some(format!(
            "workgroups of at most {group} invocations, the kernel's are {WORKGROUP}"
        ));
    }
    if !adapter
        .get_downlevel_capabilities()
        .flags
        .contains(wgpu::DownlevelFlags::COMPUTE_SHADERS)
    {
        return Some("no compute shaders".into());
    }
    None
}

/// The adapters reached through `api`, one line each in the order --devices indexes them:
/// "N: name (type, api): f64, timestamps" or what the adapter lacks.
pub fn adapter_list(api: GpuApi) -> Vec<String> {
    Gpu::adapters_on(api)
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let f = a.features();
            let what = match unfit(a) {
                Some(why) => format!("the kernel cannot run on it: {why}"),
                None => [
                    if f.contains(wgpu::Features::SHADER_F64) {
                        "f64 and f32"
                    } else {
                        "f32 only (no SHADER_F64)"
                    },
                    if f.contains(wgpu::Features::TIMESTAMP_QUERY) {
                        "timestamp queries"
                    } else {
                        "no timestamp queries"
                    },
                ]
                .join(", "),
            };
            format!("{i}: {}: {what}", adapter_label(&a.get_info()))
        })
        .collect()
}

/// One adapter as --devices and the messages list it: "name (type, api)".
pub fn adapter_label(a: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {})", a.name, a.device_type, a.backend)
}

/// The backends whose drivers have been loaded to list adapters (wgpu::Backends bits): they
/// stay in memory, which the memory estimate counts even for a run that then chose the CPU.
static PROBED: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);

/// Whether this process has loaded a Vulkan driver.
pub fn probed_vulkan() -> bool {
    wgpu::Backends::from_bits_truncate(PROBED.load(std::sync::atomic::Ordering::Relaxed))
        .contains(wgpu::Backends::VULKAN)
}

/// Whether this process has loaded the GL drivers (EGL and a GL driver come on top of Vulkan's).
pub fn probed_gl() -> bool {
    wgpu::Backends::from_bits_truncate(PROBED.load(std::sync::atomic::Ordering::Relaxed))
        .contains(wgpu::Backends::GL)
}

impl Gpu {
    /// The adapters of every API `GpuApi::Auto` reaches (see `adapters_on`).
    pub fn adapters() -> Vec<wgpu::Adapter> {
        Gpu::adapters_on(GpuApi::Auto)
    }

    /// The adapters reached through `api`, GPUs first (discrete, integrated, virtual), CPU
    /// drivers last, and within a type by API (Vulkan, Metal, DX12, GL): the order --devices
    /// indexes.
    pub fn adapters_on(api: GpuApi) -> Vec<wgpu::Adapter> {
        let backends = api.backends();
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = backends;
        let instance = wgpu::Instance::new(desc);
        let mut adapters = pollster::block_on(instance.enumerate_adapters(backends));
        adapters.sort_by_key(|a| rank(&a.get_info()));
        // A backend that found an adapter has loaded its drivers.
        let found = adapters.iter().fold(wgpu::Backends::empty(), |b, a| {
            b | wgpu::Backends::from(a.get_info().backend)
        });
        PROBED.fetch_or(found.bits(), std::sync::atomic::Ordering::Relaxed);
        adapters
    }

    /// Opens the best adapter of every API: a discrete or integrated GPU first, a CPU driver
    /// (lavapipe) otherwise. Err says why none could be used.
    pub fn open(need_f64: bool) -> std::result::Result<Gpu, OpenError> {
        Gpu::open_on(GpuApi::Auto, need_f64)
    }

    /// `open` through `api` only.
    pub fn open_on(api: GpuApi, need_f64: bool) -> std::result::Result<Gpu, OpenError> {
        Gpu::open_adapter(Gpu::best(api, need_f64)?)
    }

    /// The adapter `open_on` opens, not yet opened: a device costs memory (lavapipe's takes 67
    /// MB at creation, heaptrack), which a caller that only needs to know the adapter's type
    /// saves. Adapters the kernel cannot run on (`unfit`) are passed over; if every one is,
    /// the first one's reason is the error.
    pub fn best(api: GpuApi, need_f64: bool) -> std::result::Result<wgpu::Adapter, OpenError> {
        let adapters = Gpu::adapters_on(api);
        let apis = api.names();
        if adapters.is_empty() {
            return Err(OpenError::NoAdapter { apis });
        }
        let first_unfit = adapters.iter().find_map(|a| {
            unfit(a).map(|why| OpenError::Unfit {
                adapter: adapter_label(&a.get_info()),
                why,
            })
        });
        let fit: Vec<wgpu::Adapter> = adapters
            .into_iter()
            .filter(|a| unfit(a).is_none())
            .collect();
        if fit.is_empty() {
            return Err(first_unfit.expect("an adapter was unfit"));
        }
        if need_f64 {
            fit.into_iter()
                .find(|a| a.features().contains(wgpu::Features::SHADER_F64))
                .ok_or(OpenError::NoF64Adapter { apis })
        } else {
            Ok(fit.into_iter().next().expect("non-empty"))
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

    /// The adapter, its type and API, its driver, and what it lacks that the kernel can use
    /// (f64, timestamps), in one line.
    pub fn describe(&self) -> String {
        let mut lacks = Vec::new();
        if !self.has_f64 {
            lacks.push("no SHADER_F64: f32 only");
        }
        if !self.has_timestamps {
            lacks.push("no timestamp queries: no device-busy time");
        }
        let lacks = if lacks.is_empty() {
            String::new()
        } else {
            format!("; {}", lacks.join(", "))
        };
        format!(
            "{} ({:?}, {}, driver {} {}{lacks})",
            self.info.name,
            self.info.device_type,
            self.info.backend,
            self.info.driver,
            self.info.driver_info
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

#[cfg(test)]
mod tests {
    use super::*;

    fn info(device_type: wgpu::DeviceType, backend: wgpu::Backend) -> wgpu::AdapterInfo {
        wgpu::AdapterInfo {
            name: format!("{device_type:?} {backend}"),
            vendor: 0,
            device: 0,
            device_type,
            device_pci_bus_id: String::new(),
            driver: String::new(),
            driver_info: String::new(),
            backend,
            subgroup_min_size: 0,
            subgroup_max_size: 0,
            transient_saves_memory: None,
            limit_bucket: None,
        }
    }

    #[test]
    fn adapters_rank_by_type_then_by_api() {
        use wgpu::Backend as A;
        use wgpu::DeviceType as T;
        let mut v = [
            info(T::Cpu, A::Vulkan),
            info(T::IntegratedGpu, A::Gl),
            info(T::Cpu, A::Gl),
            info(T::DiscreteGpu, A::Gl),
            info(T::IntegratedGpu, A::Metal),
            info(T::DiscreteGpu, A::Vulkan),
            info(T::DiscreteGpu, A::Dx12),
        ];
        v.sort_by_key(rank);
        let names: Vec<String> = v.iter().map(|a| a.name.clone()).collect();
        assert_eq!(
            names,
            [
                "DiscreteGpu vulkan",
                "DiscreteGpu dx12",
                "DiscreteGpu gl",
                "IntegratedGpu metal",
                "IntegratedGpu gl",
                "Cpu vulkan",
                "Cpu gl",
            ]
        );
    }

    #[test]
    fn each_api_choice_enumerates_its_own_backend() {
        for (api, b, name) in [
            (GpuApi::Vulkan, wgpu::Backends::VULKAN, "vulkan"),
            (GpuApi::Metal, wgpu::Backends::METAL, "metal"),
            (GpuApi::Dx12, wgpu::Backends::DX12, "dx12"),
            (GpuApi::Gl, wgpu::Backends::GL, "gl"),
        ] {
            assert_eq!(api.backends(), b);
            assert_eq!(api.names(), name);
        }
    }
}
