//! Launching kernels: [`Launcher::launch`] makes a kernel's uniform, uploads its weights,
//! fetches its pipeline from the cache and binds its tensors, giving a [`Dispatch`] that a
//! compute pass records. Drivers describe a launch (kernel, constants, binds, workgroups);
//! everything wgpu-shaped about it is here.

use std::collections::HashSet;
use std::sync::{Arc, Mutex};

use wgpu::util::DeviceExt;

use super::context::GpuContext;
use super::pipelines::{PipelineCache, PipelineKey};
use super::shader::{Binding, Kernel, Precision, UniformParams};
use crate::error::{Error, Result};
use crate::tensor::Shape;

/// One recorded kernel launch (cloning shares its pipeline and bind group).
#[derive(Clone)]
pub struct Dispatch {
    /// Layer name.
    pub name: String,
    /// The kernel's name (its shader, e.g. `conv2d_px8c16_k3s1`).
    pub kernel: &'static str,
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

/// Records `dispatches`, in order, into one compute pass of `encoder`.
pub fn record_pass(encoder: &mut wgpu::CommandEncoder, label: &str, dispatches: &[Dispatch]) {
    let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
        label: Some(label),
        timestamp_writes: None,
    });
    for d in dispatches {
        d.record(&mut pass);
    }
}

/// A tensor living in a GPU buffer: the whole buffer, or a range of it where the executor
/// placed two tensors side by side (the inputs of a channel concat).
#[derive(Clone, Copy)]
pub struct TensorRef<'a> {
    /// The buffer.
    pub buffer: &'a wgpu::Buffer,
    /// Byte offset of the tensor's first element (a multiple of the adapter's storage offset
    /// alignment).
    pub offset: u64,
    /// Bytes of its binding: the elements at the run's precision, in whole vec4s.
    pub size: u64,
    /// Its shape.
    pub shape: Shape,
}

impl<'a> TensorRef<'a> {
    /// The tensor bound alone.
    pub fn bind(&self) -> Bind<'a> {
        Bind::Range(self.buffer, self.offset, self.size)
    }

    /// Where `next` starts in vec4s of `elem`-byte elements from this tensor's start, if it
    /// lies after it in the same buffer (so one binding from here covers both).
    pub fn vec4s_to(&self, next: &TensorRef, elem: u64) -> Option<u32> {
        let gap = next.offset.checked_sub(self.offset)?;
        (self.buffer == next.buffer && gap >= self.size && gap.is_multiple_of(4 * elem))
            .then(|| u32::try_from(gap / (4 * elem)).ok())
            .flatten()
    }
}

/// One node's tensors on the GPU, as an op's driver receives them.
#[derive(Clone, Copy)]
pub struct NodeIo<'a> {
    /// Layer name (labels and errors).
    pub layer: &'a str,
    /// The input tensors.
    pub inputs: &'a [TensorRef<'a>],
    /// The output tensor.
    pub output: TensorRef<'a>,
}

/// What one binding slot of a launch holds.
pub enum Bind<'a> {
    /// The kernel's uniform parameters.
    Params(&'a dyn ParamsBytes),
    /// An existing buffer, whole.
    Buffer(&'a wgpu::Buffer),
    /// `size` bytes of an existing buffer from byte `offset` (an activation tensor).
    Range(&'a wgpu::Buffer, u64, u64),
    /// Constant data (weights, biases) to upload once into a read-only storage buffer.
    Data(&'a [f32]),
    /// Constant 32-bit words uploaded as they are, at every precision (index tables).
    Words(&'a [u32]),
    /// An optional input that is absent: a tiny placeholder buffer the kernel never reads.
    Absent,
}

/// A uniform parameter struct seen through its bytes and declared layout.
pub trait ParamsBytes {
    /// The struct's bytes.
    fn bytes(&self) -> &[u8];
    /// The name of its Rust type (matched against the kernel's declared `Params`).
    fn layout_name(&self) -> &'static str;
}

impl<P: UniformParams> ParamsBytes for P {
    fn bytes(&self) -> &[u8] {
        bytemuck::bytes_of(self)
    }
    fn layout_name(&self) -> &'static str {
        P::LAYOUT.name
    }
}

/// A buffer to bind, whole or as `(offset, size)`.
type Bound = (wgpu::Buffer, Option<(u64, u64)>);

/// What drivers launch kernels with: the device, the pipeline cache, the adapter's limits
/// and the storage precision.
pub struct Launcher {
    device: wgpu::Device,
    cache: Arc<Mutex<PipelineCache>>,
    /// The pipelines this launcher's launches use (the cache is the device's).
    used: HashSet<PipelineKey>,
    absent: wgpu::Buffer,
    max_workgroups: u32,
    /// The adapter's largest storage binding, bytes.
    max_binding: u64,
    precision: Precision,
}

impl Launcher {
    /// A launcher on `ctx` storing floats at `precision`, sharing the device's pipelines.
    pub fn new(ctx: &GpuContext, precision: Precision) -> Self {
        Self::with_cache(ctx, precision, ctx.pipelines.clone())
    }

    /// A launcher with a pipeline cache of its own, so that every pipeline it launches is
    /// made afresh (for timing compiles).
    pub fn isolated(ctx: &GpuContext, precision: Precision) -> Self {
        let cache = PipelineCache::shared(&ctx.device);
        Self::with_cache(ctx, precision, cache)
    }

    fn with_cache(
        ctx: &GpuContext,
        precision: Precision,
        cache: Arc<Mutex<PipelineCache>>,
    ) -> Self {
        let absent = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("absent input"),
            size: 16,
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        });
        Launcher {
            device: ctx.device.clone(),
            cache,
            used: HashSet::new(),
            absent,
            max_workgroups: ctx.limits.max_compute_workgroups_per_dimension,
            max_binding: ctx.limits.max_storage_buffer_binding_size,
            precision,
        }
    }

    /// Where the second of a concat's `inputs` starts, in vec4s from the first, if the
    /// executor placed them side by side so that one binding of at most the adapter's
    /// storage binding size covers both.
    pub fn one_binding(&self, inputs: &[TensorRef]) -> Option<u32> {
        let [a, b] = inputs else { return None };
        let vec4s = a.vec4s_to(b, self.precision.bytes() as u64)?;
        (b.offset + b.size - a.offset <= self.max_binding).then_some(vec4s)
    }

    /// Number of distinct pipelines launched so far.
    pub fn pipeline_count(&self) -> usize {
        self.used.len()
    }

    /// Builds one launch of `kernel` specialised with `constants`, binding slot `i` to
    /// `binds[i]`, over `workgroups`. The binds must match the kernel's declared slots (a
    /// driver bug otherwise, so it panics).
    pub fn launch(
        &mut self,
        layer: &str,
        kernel: &'static Kernel,
        constants: &[(&str, f64)],
        binds: &[Bind],
        workgroups: [u32; 3],
    ) -> Dispatch {
        assert_eq!(
            binds.len(),
            kernel.bindings.len(),
            "{layer}: {} has {} bindings",
            kernel.name,
            kernel.bindings.len()
        );
        let buffers: Vec<Bound> = binds
            .iter()
            .zip(kernel.bindings)
            .map(|(b, slot)| self.bound(layer, kernel, b, *slot))
            .collect();
        self.used
            .insert(PipelineCache::key(kernel, constants, self.precision));
        let (pipeline, layout) = self.cache.lock().unwrap_or_else(|e| e.into_inner()).get(
            kernel,
            constants,
            self.precision,
        );
        let entries: Vec<_> = buffers
            .iter()
            .enumerate()
            .map(|(i, (b, range))| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: match *range {
                    None => b.as_entire_binding(),
                    Some((offset, size)) => wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: b,
                        offset,
                        size: wgpu::BufferSize::new(size),
                    }),
                },
            })
            .collect();
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(layer),
            layout: &layout,
            entries: &entries,
        });
        Dispatch {
            name: layer.to_string(),
            kernel: kernel.name,
            pipeline,
            bind_group,
            workgroups,
        }
    }

    /// The buffer (and range) that `bind` puts in a `slot` of `kernel`, uploading its
    /// uniform or data.
    fn bound(&self, layer: &str, kernel: &Kernel, bind: &Bind, slot: Binding) -> Bound {
        match (bind, slot) {
            (Bind::Params(p), Binding::Uniform) => {
                let declared = kernel.params.map(|l| l.name);
                assert_eq!(
                    Some(p.layout_name()),
                    declared,
                    "{layer}: {} params",
                    kernel.name
                );
                (
                    self.upload(layer, p.bytes(), wgpu::BufferUsages::UNIFORM),
                    None,
                )
            }
            (Bind::Buffer(buf), _) => ((*buf).clone(), None),
            (Bind::Range(buf, offset, size), _) => ((*buf).clone(), Some((*offset, *size))),
            (Bind::Data(d), Binding::Read) => {
                // Never empty, and whole vec4s for kernels that read weights as vec4.
                let mut bytes = to_storage(d, self.precision).into_owned();
                bytes.resize(bytes.len().max(16), 0);
                (
                    self.upload(layer, &bytes, wgpu::BufferUsages::STORAGE),
                    None,
                )
            }
            (Bind::Words(w), Binding::Read) => {
                let mut bytes = bytemuck::cast_slice::<u32, u8>(w).to_vec();
                bytes.resize(bytes.len().max(16), 0);
                (
                    self.upload(layer, &bytes, wgpu::BufferUsages::STORAGE),
                    None,
                )
            }
            (Bind::Absent, Binding::Read) => (self.absent.clone(), None),
            (_, slot) => panic!(
                "{layer}: {} cannot bind that to a {slot:?} slot",
                kernel.name
            ),
        }
    }

    fn upload(&self, label: &str, bytes: &[u8], usage: wgpu::BufferUsages) -> wgpu::Buffer {
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytes,
                usage,
            })
    }

    /// Largest workgroup count per dimension.
    pub fn max_workgroups(&self) -> u32 {
        self.max_workgroups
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

/// The bytes of `data` stored at `precision` (f16: rounded to nearest even); f32 borrows, so
/// a frame's upload copies nothing more than it did before f16.
pub fn to_storage(data: &[f32], precision: Precision) -> std::borrow::Cow<'_, [u8]> {
    match precision {
        Precision::F32 => std::borrow::Cow::Borrowed(bytemuck::cast_slice(data)),
        Precision::F16 => data
            .iter()
            .flat_map(|&x| half::f16::from_f32(x).to_le_bytes())
            .collect(),
    }
}
