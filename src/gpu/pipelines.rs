//! Compiled pipelines, keyed by kernel and override constants, so layers with the same
//! specialisation share one pipeline; and the bind group layouts, keyed by binding list.
//! One cache per device ([`super::GpuContext`] holds it), so every graph made on a device
//! shares its pipelines: on llvmpipe each pipeline compiles on its first dispatch and its
//! creation alone parses and lowers the WGSL (4 s for the largest Winograd kernel, Mesa's
//! shader cache warm or not), which a second graph on the same device no longer pays.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use super::shader::{Binding, Kernel, Precision};

/// A kernel, its storage precision and its override constants.
pub(super) type PipelineKey = (&'static str, Precision, Vec<(String, u64)>);

/// The pipelines, shader modules and layouts made so far on one device.
pub(super) struct PipelineCache {
    device: wgpu::Device,
    modules: HashMap<(&'static str, Precision), wgpu::ShaderModule>,
    layouts: HashMap<Vec<Binding>, (wgpu::BindGroupLayout, wgpu::PipelineLayout)>,
    pipelines: HashMap<PipelineKey, wgpu::ComputePipeline>,
}

impl PipelineCache {
    pub fn new(device: &wgpu::Device) -> Self {
        PipelineCache {
            device: device.clone(),
            modules: HashMap::new(),
            layouts: HashMap::new(),
            pipelines: HashMap::new(),
        }
    }

    fn layout(&mut self, bindings: &[Binding]) -> (wgpu::BindGroupLayout, wgpu::PipelineLayout) {
        let device = &self.device;
        self.layouts
            .entry(bindings.to_vec())
            .or_insert_with(|| {
                let entries: Vec<_> = bindings
                    .iter()
                    .enumerate()
                    .map(|(i, b)| layout_entry(i, *b))
                    .collect();
                let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label: None,
                    entries: &entries,
                });
                let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                    label: None,
                    bind_group_layouts: &[Some(&bgl)],
                    immediate_size: 0,
                });
                (bgl, pl)
            })
            .clone()
    }

    /// A new cache for `device`, to share between launchers.
    // On the web wgpu's types are neither Send nor Sync, and there is one thread.
    #[cfg_attr(target_arch = "wasm32", allow(clippy::arc_with_non_send_sync))]
    pub fn shared(device: &wgpu::Device) -> Arc<Mutex<Self>> {
        Arc::new(Mutex::new(Self::new(device)))
    }

    /// The key of `kernel` at `precision` specialised with `constants`.
    pub fn key(
        kernel: &'static Kernel,
        constants: &[(&str, f64)],
        precision: Precision,
    ) -> PipelineKey {
        let constants = constants
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_bits()))
            .collect();
        (kernel.name, precision, constants)
    }

    /// The pipeline for `kernel` specialised with `constants`, and its bind group layout.
    pub fn get(
        &mut self,
        kernel: &'static Kernel,
        constants: &[(&str, f64)],
        precision: Precision,
    ) -> (wgpu::ComputePipeline, wgpu::BindGroupLayout) {
        let (bgl, pl) = self.layout(kernel.bindings);
        let key = Self::key(kernel, constants, precision);
        if let Some(p) = self.pipelines.get(&key) {
            return (p.clone(), bgl);
        }
        let device = &self.device;
        // A generated kernel is generated here, once per device, kernel and precision.
        let module = self
            .modules
            .entry((kernel.name, precision))
            .or_insert_with(|| {
                device.create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(kernel.file()),
                    source: wgpu::ShaderSource::Wgsl(kernel.source_for(precision).into()),
                })
            });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(kernel.file()),
            layout: Some(&pl),
            module,
            entry_point: Some("main"),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants,
                zero_initialize_workgroup_memory: false,
            },
            cache: None,
        });
        self.pipelines.insert(key, pipeline.clone());
        (pipeline, bgl)
    }
}

/// The layout entry of slot `i`.
fn layout_entry(i: usize, b: Binding) -> wgpu::BindGroupLayoutEntry {
    let ty = match b {
        Binding::Uniform => wgpu::BufferBindingType::Uniform,
        Binding::Read => wgpu::BufferBindingType::Storage { read_only: true },
        Binding::ReadWrite => wgpu::BufferBindingType::Storage { read_only: false },
    };
    wgpu::BindGroupLayoutEntry {
        binding: i as u32,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}
