//! Choosing an adapter and opening a device on it, on real GPUs and on lavapipe alike.

use std::sync::{Arc, Mutex};

use super::pipelines::PipelineCache;
use crate::error::{Error, Result};

/// Environment variable naming an adapter by substring, like `--adapter`.
pub const ADAPTER_ENV: &str = "WGDEPTH_ADAPTER";

/// An open device and what the engine needs to know about it.
pub struct GpuContext {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// The adapter's name, driver and backend.
    pub info: wgpu::AdapterInfo,
    /// Features enabled on the device (timestamp queries when the adapter has them).
    pub features: wgpu::Features,
    /// The device's limits (the adapter's own, so large feature maps fit).
    pub limits: wgpu::Limits,
    /// Errors that escaped every scope, and the device's loss.
    pub health: super::errors::DeviceHealth,
    /// The device's pipelines, shared by every graph made on it.
    pub(super) pipelines: Arc<Mutex<PipelineCache>>,
}

fn instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    // Vulkan/Metal/DX12 only by default: GL compute is limited and would duplicate llvmpipe.
    desc.backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY);
    wgpu::Instance::new(desc)
}

/// Every adapter wgpu can see.
pub fn list_adapters() -> Vec<wgpu::Adapter> {
    pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()))
}

const NO_ADAPTER_HELP: &str = "no GPU adapter found; for software Vulkan (lavapipe) install Mesa's driver, e.g. `apt-get install mesa-vulkan-drivers libvulkan1`";

/// Picks an adapter: the one whose name contains `selector` (case-insensitive), else the one
/// named by `WGDEPTH_ADAPTER`, else the high-performance default.
pub fn select_adapter(selector: Option<&str>) -> Result<wgpu::Adapter> {
    pollster::block_on(select_adapter_async(selector))
}

/// [`select_adapter`] without blocking (for the browser).
pub async fn select_adapter_async(selector: Option<&str>) -> Result<wgpu::Adapter> {
    let env = std::env::var(ADAPTER_ENV).ok().filter(|s| !s.is_empty());
    let wanted = selector.map(str::to_string).or(env);
    let inst = instance();
    match wanted {
        Some(name) => {
            let adapters = inst.enumerate_adapters(wgpu::Backends::all()).await;
            let lower = name.to_lowercase();
            let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
            adapters
                .into_iter()
                .find(|a| a.get_info().name.to_lowercase().contains(&lower))
                .ok_or_else(|| {
                    if names.is_empty() {
                        Error::Gpu(NO_ADAPTER_HELP.to_string())
                    } else {
                        Error::Gpu(format!(
                            "no adapter matches '{name}'; available: {}",
                            names.join(", ")
                        ))
                    }
                })
        }
        None => inst
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                ..Default::default()
            })
            .await
            .map_err(|_| Error::Gpu(NO_ADAPTER_HELP.to_string())),
    }
}

impl GpuContext {
    /// Opens a device on the adapter chosen by [`select_adapter`].
    pub fn new(selector: Option<&str>) -> Result<Self> {
        pollster::block_on(Self::request(selector))
    }

    /// [`GpuContext::new`] without blocking: what the browser build calls. Features are only
    /// requested where the adapter grants them, so the web's (no subgroups) gets kernels
    /// without subgroup operations.
    pub async fn request(selector: Option<&str>) -> Result<Self> {
        let adapter = select_adapter_async(selector).await?;
        let info = adapter.get_info();
        let wanted = wgpu::Features::TIMESTAMP_QUERY
            | wgpu::Features::TIMESTAMP_QUERY_INSIDE_PASSES
            | wgpu::Features::SUBGROUP
            | wgpu::Features::SHADER_F16;
        let features = adapter.features() & wanted;
        let limits = adapter.limits();
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("wgdepth"),
                required_features: features,
                required_limits: limits.clone(),
                ..Default::default()
            })
            .await
            .map_err(|e| Error::Gpu(format!("cannot open a device on '{}': {e}", info.name)))?;
        let health = super::errors::DeviceHealth::watch(&device);
        Ok(GpuContext {
            pipelines: PipelineCache::shared(&device),
            device,
            queue,
            info,
            features,
            limits,
            health,
        })
    }

    /// "name (backend, driver)" for one-line reports.
    pub fn describe(&self) -> String {
        describe(&self.info)
    }

    /// The subgroup size when the device has subgroup operations and the adapter's subgroups
    /// always have one size (so kernels can be specialised to it).
    pub fn fixed_subgroup_size(&self) -> Option<u32> {
        let (lo, hi) = (self.info.subgroup_min_size, self.info.subgroup_max_size);
        (self.features.contains(wgpu::Features::SUBGROUP) && lo == hi && lo > 0).then_some(lo)
    }

    /// What the kernel plans know of this adapter.
    pub fn caps(&self) -> super::plan::Caps {
        super::plan::Caps {
            cpu: self.info.device_type == wgpu::DeviceType::Cpu,
            fixed_subgroup: self.fixed_subgroup_size(),
            f16: self.features.contains(wgpu::Features::SHADER_F16),
            adapter: self.describe(),
        }
    }

    /// True when GPU timestamps can be written.
    pub fn has_timestamps(&self) -> bool {
        self.features.contains(wgpu::Features::TIMESTAMP_QUERY)
    }
}

/// "name (backend, driver)" of an adapter.
pub fn describe(info: &wgpu::AdapterInfo) -> String {
    let driver = if info.driver.is_empty() {
        String::new()
    } else {
        format!(", {}", info.driver)
    };
    // Browsers may withhold the adapter's name.
    let name = if info.name.is_empty() {
        "unnamed adapter"
    } else {
        &info.name
    };
    format!("{name} ({:?}{driver})", info.backend)
}

/// The `wgdepth info` report: every adapter, the chosen one, and the features and limits that
/// matter to the engine.
pub fn info_report(selector: Option<&str>) -> Result<String> {
    use std::fmt::Write;
    let mut s = String::new();
    let adapters = list_adapters();
    writeln!(s, "adapters ({}):", adapters.len()).unwrap();
    for a in &adapters {
        let i = a.get_info();
        writeln!(s, "  - {} [{:?}]", describe(&i), i.device_type).unwrap();
    }
    let chosen = select_adapter(selector)?;
    let i = chosen.get_info();
    let f = chosen.features();
    let l = chosen.limits();
    let yes = |b: bool| if b { "yes" } else { "no" };
    writeln!(s, "chosen: {}", describe(&i)).unwrap();
    writeln!(
        s,
        "  timestamp queries:        {}",
        yes(f.contains(wgpu::Features::TIMESTAMP_QUERY))
    )
    .unwrap();
    writeln!(
        s,
        "  timestamps inside passes: {}",
        yes(f.contains(wgpu::Features::TIMESTAMP_QUERY_INSIDE_PASSES))
    )
    .unwrap();
    writeln!(
        s,
        "  shader f16:               {}",
        yes(f.contains(wgpu::Features::SHADER_F16))
    )
    .unwrap();
    writeln!(
        s,
        "  subgroups:                {} (size {}..{})",
        yes(f.contains(wgpu::Features::SUBGROUP)),
        i.subgroup_min_size,
        i.subgroup_max_size
    )
    .unwrap();
    writeln!(
        s,
        "  max storage binding:      {} MiB",
        l.max_storage_buffer_binding_size >> 20
    )
    .unwrap();
    writeln!(
        s,
        "  workgroup memory:         {} KiB",
        l.max_compute_workgroup_storage_size >> 10
    )
    .unwrap();
    writeln!(
        s,
        "  max workgroups per dim:   {}",
        l.max_compute_workgroups_per_dimension
    )
    .unwrap();
    Ok(s)
}
