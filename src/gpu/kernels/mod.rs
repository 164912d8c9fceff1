//! One driver per WGSL kernel: each turns an op's parameters into a [`Dispatch`] (pipeline,
//! bind group with its weights and uniform, workgroup counts). Pipelines come from a
//! [`PipelineCache`] keyed by shader and override constants, so two layers with the same
//! specialisation share one pipeline, and all are made when a model loads.

pub mod conv2d;
pub mod depthwise;
pub mod pointwise;
pub mod resize;
pub mod sigmoid;

use std::collections::HashMap;

use wgpu::util::DeviceExt;

use super::shader::Shader;
use crate::error::{Error, Result};
use crate::graph::Shape;

/// How a kernel uses one binding slot; slot `i` of the list is `@binding(i)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Binding {
    /// `var<uniform>`.
    Uniform,
    /// `var<storage, read>`.
    Read,
    /// `var<storage, read_write>`.
    ReadWrite,
}

type PipelineKey = (Shader, Vec<(String, u64)>);

/// Compiled pipelines keyed by their specialisation.
pub struct PipelineCache {
    device: wgpu::Device,
    modules: HashMap<Shader, wgpu::ShaderModule>,
    layouts: HashMap<Vec<Binding>, (wgpu::BindGroupLayout, wgpu::PipelineLayout)>,
    pipelines: HashMap<PipelineKey, wgpu::ComputePipeline>,
}

impl PipelineCache {
    /// An empty cache on `device`.
    pub fn new(device: &wgpu::Device) -> Self {
        PipelineCache {
            device: device.clone(),
            modules: HashMap::new(),
            layouts: HashMap::new(),
            pipelines: HashMap::new(),
        }
    }

    /// Number of distinct pipelines created so far.
    pub fn len(&self) -> usize {
        self.pipelines.len()
    }

    /// True when no pipeline has been created.
    pub fn is_empty(&self) -> bool {
        self.pipelines.is_empty()
    }

    /// The pipeline for `shader` specialised with `constants`, and its bind group layout.
    pub fn get(
        &mut self,
        shader: Shader,
        constants: &[(&str, f64)],
        bindings: &[Binding],
    ) -> (wgpu::ComputePipeline, wgpu::BindGroupLayout) {
        let device = &self.device;
        let (bgl, pl) = self
            .layouts
            .entry(bindings.to_vec())
            .or_insert_with(|| {
                let entries: Vec<_> = bindings
                    .iter()
                    .enumerate()
                    .map(|(i, b)| wgpu::BindGroupLayoutEntry {
                        binding: i as u32,
                        visibility: wgpu::ShaderStages::COMPUTE,
                        ty: wgpu::BindingType::Buffer {
                            ty: match b {
                                Binding::Uniform => wgpu::BufferBindingType::Uniform,
                                Binding::Read => {
                                    wgpu::BufferBindingType::Storage { read_only: true }
                                }
                                Binding::ReadWrite => {
                                    wgpu::BufferBindingType::Storage { read_only: false }
                                }
                            },
                            has_dynamic_offset: false,
                            min_binding_size: None,
                        },
                        count: None,
                    })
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
            .clone();
        let key: PipelineKey = (
            shader,
            constants
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_bits()))
                .collect(),
        );
        if let Some(p) = self.pipelines.get(&key) {
            return (p.clone(), bgl);
        }
        let module = self.modules.entry(shader).or_insert_with(|| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(shader.file()),
                source: wgpu::ShaderSource::Wgsl(shader.source().into()),
            })
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(shader.file()),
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

/// One recorded kernel launch of a network.
pub struct Dispatch {
    /// Layer name.
    pub name: String,
    /// Op kind, as [`crate::graph::Op::kind`].
    pub op: &'static str,
    /// Specialised pipeline.
    pub pipeline: wgpu::ComputePipeline,
    /// Uniform, weights, inputs and output.
    pub bind_group: wgpu::BindGroup,
    /// Workgroup counts.
    pub workgroups: [u32; 3],
}

impl Dispatch {
    /// Records the launch into an open compute pass.
    pub fn record(&self, pass: &mut wgpu::ComputePass<'_>) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind_group, &[]);
        let [x, y, z] = self.workgroups;
        pass.dispatch_workgroups(x, y, z);
    }
}

/// A tensor living in a GPU buffer.
#[derive(Clone, Copy)]
pub struct TensorRef<'a> {
    /// The buffer (at least `shape.len() * 4` bytes).
    pub buffer: &'a wgpu::Buffer,
    /// Its shape.
    pub shape: Shape,
}

/// What a kernel driver needs to build its dispatch.
pub struct KernelFactory<'a> {
    /// The device.
    pub device: &'a wgpu::Device,
    /// Shared pipelines.
    pub cache: &'a mut PipelineCache,
    /// A tiny buffer bound where a kernel's optional input is absent.
    pub dummy: &'a wgpu::Buffer,
    /// Largest workgroup count per dimension.
    pub max_workgroups: u32,
    /// Subgroup size for the subgroup-cooperative conv weight loads; `None` loads per
    /// invocation (see [`conv2d::ConvWeightLoads`]).
    pub conv_subgroup: Option<u32>,
}

impl KernelFactory<'_> {
    /// A read-only storage buffer holding `data` (at least 16 bytes, never empty).
    pub fn storage(&self, label: &str, data: &[f32]) -> wgpu::Buffer {
        let mut bytes: Vec<u8> = bytemuck::cast_slice(data).to_vec();
        bytes.resize(bytes.len().max(16), 0);
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: &bytes,
                usage: wgpu::BufferUsages::STORAGE,
            })
    }

    /// A uniform buffer holding `params`.
    pub fn uniform<T: bytemuck::Pod>(&self, label: &str, params: &T) -> wgpu::Buffer {
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytemuck::bytes_of(params),
                usage: wgpu::BufferUsages::UNIFORM,
            })
    }

    /// A bind group whose binding `i` is `buffers[i]`, whole.
    pub fn bind_group(
        &self,
        layout: &wgpu::BindGroupLayout,
        buffers: &[&wgpu::Buffer],
    ) -> wgpu::BindGroup {
        let entries: Vec<_> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout,
            entries: &entries,
        })
    }

    /// Workgroup counts for `n` workgroups of a 1D kernel, folded into y past the
    /// per-dimension limit (the shaders rebuild the index from `num_workgroups`).
    pub fn fold(&self, name: &str, n: usize) -> Result<[u32; 3]> {
        let max = self.max_workgroups as usize;
        let y = n.div_ceil(max).max(1);
        if y > max {
            return Err(Error::Gpu(format!(
                "{name}: {n} workgroups exceed this adapter's limits"
            )));
        }
        Ok([n.min(max).max(1) as u32, y as u32, 1])
    }
}
