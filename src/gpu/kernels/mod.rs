//! One driver per WGSL kernel: each turns an op's parameters into a [`Dispatch`] through
//! [`KernelFactory::launch`], which makes the uniform, the weight buffers and the bind group,
//! and fetches the pipeline from a cache keyed by kernel and override constants (so layers
//! with the same specialisation share one pipeline, all made when a model loads). A driver
//! keeps only its maths: workgroup shape, constants, parameters, weight layout.

pub mod conv2d;
pub mod conv2d_px4;
pub mod conv2d_winograd;
pub mod depthwise;
pub mod depthwise_px4;
pub mod image;
pub mod pointwise;
pub mod resize;
pub mod transposed_conv;

use std::collections::HashMap;

use wgpu::util::DeviceExt;

use self::conv2d::ConvWeightLoads;
use self::pointwise::PointwiseVariant;
use super::context::GpuContext;
use super::shader::{Binding, Kernel, Precision, UniformParams};
use crate::error::{Error, Result};
use crate::tensor::Shape;

type PipelineKey = (&'static str, Vec<(String, u64)>);

/// Compiled pipelines keyed by their specialisation.
struct PipelineCache {
    device: wgpu::Device,
    modules: HashMap<&'static str, wgpu::ShaderModule>,
    layouts: HashMap<Vec<Binding>, (wgpu::BindGroupLayout, wgpu::PipelineLayout)>,
    pipelines: HashMap<PipelineKey, wgpu::ComputePipeline>,
}

impl PipelineCache {
    fn new(device: &wgpu::Device) -> Self {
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
            .clone()
    }

    /// The pipeline for `kernel` specialised with `constants`, and its bind group layout.
    fn get(
        &mut self,
        kernel: &'static Kernel,
        constants: &[(&str, f64)],
        precision: Precision,
    ) -> (wgpu::ComputePipeline, wgpu::BindGroupLayout) {
        let (bgl, pl) = self.layout(kernel.bindings);
        let key: PipelineKey = (
            kernel.name,
            constants
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_bits()))
                .collect(),
        );
        if let Some(p) = self.pipelines.get(&key) {
            return (p.clone(), bgl);
        }
        let device = &self.device;
        let module = self.modules.entry(kernel.name).or_insert_with(|| {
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
/// placed two tensors side by side (the inputs of a channel concat, see
/// `executor::plan_buffers`).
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

/// Kernel choices that are normally made from the adapter, forced (for tests and benchmarks).
#[derive(Clone, Copy, Debug, Default)]
pub struct GpuOptions {
    /// Run every 1x1 conv with this kernel instead of choosing per adapter and layer.
    pub pointwise: Option<PointwiseVariant>,
    /// Load conv weights this way instead of choosing per adapter.
    pub conv_weights: Option<ConvWeightLoads>,
    /// Run 3x3 (and direct 1x1) convs, depthwise convs and resizes with the kernels of this
    /// family where they fit, instead of choosing per adapter.
    pub conv_kernel: Option<ConvKernel>,
    /// Run the px convs on this tile wherever it has a variant for the layer's kernel size
    /// and stride, instead of choosing per layer (for comparing tiles).
    pub conv_tile: Option<conv2d_px4::Tile>,
    /// Run the 3x3 stride-1 px convs that fit it as Winograd F(4x4,3x3) everywhere (`true`)
    /// or nowhere (`false`) instead of choosing per layer.
    pub winograd: Option<bool>,
    /// Run the px depthwise convs with this many pixels per invocation (8 or 16) instead of
    /// choosing per layer.
    pub depthwise_pixels: Option<usize>,
    /// How activations, weights and biases are stored (f16 needs the adapter's SHADER_F16
    /// and covers the network ops).
    pub precision: Precision,
    /// What the graph will run, so kernel choices can weigh compile time against frame time.
    pub workload: Workload,
}

crate::named_enum! {
    /// What a graph is loaded for: a hint for the kernel choices, not a forcing knob.
    #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
    pub enum Workload {
        /// Frame after frame (bench, stream, folders): the kernels fastest per frame.
        #[default]
        Frames = "frames",
        /// One image: no Winograd unless forced, as its large kernel takes longer to compile
        /// on llvmpipe (PyDNet 640x384: load 0.7 -> 3.2 s, about 35 s more where Mesa's shader
        /// cache lacks it) than it saves in a frame (377-395 -> 222-250 ms): `run` on one
        /// pydnet-v1 image totals 1.31-1.37 s without, 3.82-3.83 s with (cache warm).
        OneImage = "one-image",
    }
}

crate::named_enum! {
    /// Which family of kernels runs a 3x3 conv (and a 1x1 conv on the direct path), a depthwise
    /// conv and a resize.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum ConvKernel {
        /// `conv2d.wgsl`, one pixel and up to 16 channels per invocation; `depthwise_conv.wgsl`
        /// and `resize.wgsl`, one channel per invocation (any adapter).
        Generic = "generic",
        /// The kernels for CPU adapters, built around loads per FMA: `conv2d_px*.wgsl`, a tile
        /// of pixels x output channels per invocation (by layer width and outputs), its weights
        /// broadcast where the adapter has 8-lane subgroups, else the plain twins;
        /// `depthwise_px{8,16}r2_*.wgsl`, 8 or 16 pixels x 2 rows x 4 channels of vec4 loads;
        /// `resize_vec4.wgsl`. The last two need channels in multiples of 4.
        Px4 = "px4",
        /// The px4 kernels with the plain px convs (each lane loads its own weights, no subgroup
        /// operations) on any adapter: what CPU adapters without 8-lane subgroups (the browser's
        /// SwiftShader) run, forced here for tests and comparisons.
        Px4Plain = "px4-plain",
    }
}

/// What kernel drivers build their dispatches with: the device, the pipeline cache, the
/// kernel choices for this adapter, and a count of the choices made, for reports.
pub struct KernelFactory {
    device: wgpu::Device,
    cache: PipelineCache,
    absent: wgpu::Buffer,
    max_workgroups: u32,
    /// The adapter's largest storage binding, bytes.
    max_binding: u64,
    device_type: wgpu::DeviceType,
    options: GpuOptions,
    conv_subgroup: Option<u32>,
    /// The px conv family: `Some(true)` broadcast weights (8-lane subgroups), `Some(false)`
    /// the plain twins, `None` none (8-lane subgroups whose weight loads were forced per
    /// invocation: the generic conv, as before the twins).
    px_convs: Option<bool>,
    /// 1x1 convs built with each variant: (tiled, direct).
    pointwise_counts: (usize, usize),
    /// Convs built with the px kernels.
    px4_count: usize,
    /// Of those, the convs run as Winograd F(4x4,3x3).
    winograd_count: usize,
    /// Depthwise convs built with the px vec4 kernels.
    depthwise_px4_count: usize,
    /// Resizes built with vec4 loads.
    resize_vec4_count: usize,
    /// Transposed convs built with vec4 loads.
    transposed_vec4_count: usize,
    /// Set when a kernel without f16 storage was launched at [`Precision::F16`].
    precision_error: Option<Error>,
}

impl KernelFactory {
    /// A factory for `ctx`, with the choices `options` forces. Fails when a forced variant
    /// cannot run on the adapter.
    pub fn new(ctx: &GpuContext, options: GpuOptions) -> Result<Self> {
        if options.precision == Precision::F16 && !ctx.features.contains(wgpu::Features::SHADER_F16)
        {
            return Err(Error::argument(
                "--precision",
                format!(
                    "--precision f16 needs SHADER_F16, which {} does not offer",
                    ctx.describe()
                ),
            ));
        }
        let fixed = ctx.fixed_subgroup_size();
        let loads = options
            .conv_weights
            .unwrap_or(ConvWeightLoads::choose(ctx.info.device_type, fixed));
        let conv_subgroup = match loads {
            ConvWeightLoads::PerInvocation => None,
            ConvWeightLoads::Subgroup => match fixed {
                Some(s) if ConvWeightLoads::supports(s) => Some(s),
                _ => {
                    return Err(Error::Gpu(format!(
                        "{} has no fixed subgroup size of 4 to 64 for subgroup weight loads",
                        ctx.describe()
                    )));
                }
            },
        };
        let lanes = Some(conv2d_px4::LANES);
        let px_convs = match options.conv_kernel {
            Some(ConvKernel::Px4Plain) => Some(false),
            _ if conv_subgroup == lanes => Some(true),
            _ if fixed == lanes => None,
            _ => Some(false),
        };
        let absent = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("absent input"),
            size: 16,
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        });
        Ok(KernelFactory {
            device: ctx.device.clone(),
            cache: PipelineCache::new(&ctx.device),
            absent,
            max_workgroups: ctx.limits.max_compute_workgroups_per_dimension,
            max_binding: ctx.limits.max_storage_buffer_binding_size,
            device_type: ctx.info.device_type,
            options,
            conv_subgroup,
            px_convs,
            pointwise_counts: (0, 0),
            px4_count: 0,
            winograd_count: 0,
            depthwise_px4_count: 0,
            resize_vec4_count: 0,
            transposed_vec4_count: 0,
            precision_error: None,
        })
    }

    /// The px conv tile forced by [`GpuOptions::conv_tile`], if any.
    pub fn conv_tile(&self) -> Option<conv2d_px4::Tile> {
        self.options.conv_tile
    }

    /// Where the second of a concat's `inputs` starts, in vec4s from the first, if the
    /// executor placed them side by side so that one binding of at most the adapter's
    /// storage binding size covers both.
    pub fn one_binding(&self, inputs: &[TensorRef]) -> Option<u32> {
        let [a, b] = inputs else { return None };
        let vec4s = a.vec4s_to(b, self.options.precision.bytes() as u64)?;
        (b.offset + b.size - a.offset <= self.max_binding).then_some(vec4s)
    }

    /// Winograd forced on or off by [`GpuOptions::winograd`], if it is.
    pub fn winograd(&self) -> Option<bool> {
        self.options.winograd
    }

    /// The workload hint of [`GpuOptions::workload`].
    pub fn workload(&self) -> Workload {
        self.options.workload
    }

    /// Counts a conv built as Winograd, for [`Self::variants`].
    pub fn count_winograd(&mut self) {
        self.winograd_count += 1;
    }

    /// Subgroup size for the subgroup-cooperative conv weight loads; `None` loads per
    /// invocation (see [`ConvWeightLoads`]).
    pub fn conv_subgroup(&self) -> Option<u32> {
        self.conv_subgroup
    }

    /// The 1x1 kernel for a layer of `cout` outputs (forced, or chosen for the adapter),
    /// counted for [`KernelFactory::variants`].
    pub fn pointwise_variant(&mut self, cout: usize) -> PointwiseVariant {
        let v = self
            .options
            .pointwise
            .unwrap_or(PointwiseVariant::choose(self.device_type, cout));
        match v {
            PointwiseVariant::Tiled => self.pointwise_counts.0 += 1,
            PointwiseVariant::Direct => self.pointwise_counts.1 += 1,
        }
        v
    }

    /// True when the conv `p` (3x3, or 1x1 on the direct path) over inputs of `c0` and `c1` channels runs on the px
    /// kernel (chosen on CPU adapters with 8-lane subgroups, or forced); counted for reports.
    pub fn conv_px4(&mut self, p: &crate::ops::Conv2d, channels: (usize, usize)) -> bool {
        let wanted = self.cpu_kernels();
        let px4 = wanted
            && self
                .px_convs
                .is_some_and(|subgroups| conv2d_px4::fits(p, channels, subgroups));
        self.px4_count += px4 as usize;
        px4
    }

    /// The px vec4 kernel (and its pixels per invocation) for the depthwise conv `p`, where it runs: on CPU adapters
    /// (or forced with [`ConvKernel::Px4`]) and where it fits; counted for reports.
    pub fn depthwise_px4(
        &mut self,
        p: &crate::ops::Depthwise,
        out_w: usize,
    ) -> Option<(&'static Kernel, usize, usize)> {
        let wanted = self.cpu_kernels();
        let kernel = depthwise_px4::variant(p, out_w, self.options.depthwise_pixels)
            .filter(|_| wanted && depthwise_px4::fits(p));
        self.depthwise_px4_count += kernel.is_some() as usize;
        kernel
    }

    /// True when a resize of `c` channels reads and writes vec4 (`resize_vec4.wgsl`): on CPU
    /// adapters (or forced with [`ConvKernel::Px4`]) for channels in multiples of 4.
    pub fn resize_vec4(&mut self, c: usize) -> bool {
        let vec4 = self.cpu_kernels() && c.is_multiple_of(4);
        self.resize_vec4_count += vec4 as usize;
        vec4
    }

    /// True when a transposed conv of `cin` to `cout` channels reads vec4s
    /// (`transposed_conv_vec4.wgsl`): on CPU adapters (or forced with [`ConvKernel::Px4`]) for
    /// channels in multiples of 4.
    pub fn transposed_conv_vec4(&mut self, cin: usize, cout: usize) -> bool {
        let vec4 = self.cpu_kernels() && cin.is_multiple_of(4) && cout.is_multiple_of(4);
        self.transposed_vec4_count += vec4 as usize;
        vec4
    }

    /// Whether the px convs that run broadcast their weights by subgroups (else they are the
    /// plain twins).
    pub fn px_subgroups(&self) -> bool {
        self.px_convs == Some(true)
    }

    /// Whether the kernels built for CPU adapters (the px4 convs and depthwise, vec4 resizes)
    /// are wanted: forced by [`GpuOptions::conv_kernel`], else on CPU adapters.
    fn cpu_kernels(&self) -> bool {
        match self.options.conv_kernel {
            Some(c) => c != ConvKernel::Generic,
            None => self.device_type == wgpu::DeviceType::Cpu,
        }
    }

    /// Which kernel variants were built, for reports.
    pub fn variants(&self) -> String {
        let loads = match self.conv_subgroup {
            Some(s) => format!("Subgroup ({s} lanes)"),
            None => "PerInvocation".to_string(),
        };
        let (tiled, direct) = self.pointwise_counts;
        format!(
            "conv2d weight loads {loads}, {} convs on Px4 ({} as Winograd), {} depthwise on Px4, {} resizes and {} transposed convs on vec4, 1x1 convs {tiled} Tiled / {direct} Direct",
            self.px4_count,
            self.winograd_count,
            self.depthwise_px4_count,
            self.resize_vec4_count,
            self.transposed_vec4_count
        )
    }

    /// Number of distinct pipelines created so far.
    pub fn pipeline_count(&self) -> usize {
        self.cache.pipelines.len()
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
        // Each binding's buffer and, for a range, its offset and size.
        let buffers: Vec<(wgpu::Buffer, Option<(u64, u64)>)> = binds
            .iter()
            .zip(kernel.bindings)
            .map(|(b, slot)| match (b, slot) {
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
                    let mut bytes = to_storage(d, self.options.precision).into_owned();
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
            })
            .collect();
        if self.options.precision == Precision::F16
            && !kernel.has_precisions()
            && self.precision_error.is_none()
        {
            self.precision_error = Some(Error::argument(
                "--precision",
                format!(
                    "--precision f16 covers the network ops; {layer} runs {}, which stores f32 only",
                    kernel.name
                ),
            ));
        }
        let (pipeline, layout) = self.cache.get(kernel, constants, self.options.precision);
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

    /// Fails when a kernel was launched that cannot store at the requested precision.
    pub fn check_precision(&mut self) -> Result<()> {
        self.precision_error.take().map_or(Ok(()), Err)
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
