//! Runs a [`Graph`] on the GPU. Everything is made once, at load: the pipelines, one weight
//! and uniform buffer per layer, the activation buffers (shared between tensors whose
//! lifetimes do not overlap) and every bind group. A frame is then one upload, one command
//! buffer holding every dispatch, and one readback of the output.

use super::context::GpuContext;
use super::kernels::{
    Dispatch, GpuOptions, KernelFactory, NodeIo, TensorRef, record_pass, to_storage,
};
use super::profiler::{FrameTiming, Profiler, TimingMode};
use super::shader::Precision;
use crate::error::{Error, Result};
use crate::graph::{Graph, TensorId};
use crate::tensor::{Shape, Tensor};

/// A network loaded onto a device, ready to run frame after frame.
pub struct GpuGraph {
    device: wgpu::Device,
    queue: wgpu::Queue,
    dispatches: Vec<Dispatch>,
    /// The input buffers and shapes, in [`Graph::inputs`] order.
    inputs: Vec<(wgpu::Buffer, Shape)>,
    /// Held through a frame's upload, submit and readback: frames from several threads take
    /// turns instead of sharing the input and readback buffers.
    frame: std::sync::Mutex<()>,
    /// The device's recorded failures.
    health: super::errors::DeviceHealth,
    output: wgpu::Buffer,
    readback: wgpu::Buffer,
    output_shape: Shape,
    pipelines: usize,
    activation_bytes: u64,
    variants: String,
    precision: Precision,
}

/// Assigns every tensor to a buffer slot so that tensors whose lifetimes do not overlap share
/// memory. Returns the slot of each tensor and each slot's size in elements.
fn plan_buffers(graph: &Graph) -> (Vec<usize>, Vec<usize>) {
    let last = graph.last_uses();
    let mut slot_of = vec![usize::MAX; graph.tensors.len()];
    let mut sizes: Vec<usize> = Vec::new();
    let mut free: Vec<usize> = Vec::new();
    let take = |len: usize, free: &mut Vec<usize>, sizes: &mut Vec<usize>| -> usize {
        // Best fit among free slots: the smallest that holds it, else the largest, grown.
        let pick = free
            .iter()
            .enumerate()
            .filter(|&(_, &s)| sizes[s] >= len)
            .min_by_key(|&(_, &s)| sizes[s])
            .or_else(|| free.iter().enumerate().max_by_key(|&(_, &s)| sizes[s]))
            .map(|(i, _)| i);
        match pick {
            Some(i) => {
                let s = free.swap_remove(i);
                sizes[s] = sizes[s].max(len);
                s
            }
            None => {
                sizes.push(len);
                sizes.len() - 1
            }
        }
    };
    for &t in &graph.inputs {
        slot_of[t] = take(graph.shape(t).len(), &mut free, &mut sizes);
    }
    for (i, node) in graph.nodes.iter().enumerate() {
        // The output is placed before the inputs are released, so it never aliases them.
        slot_of[node.output] = take(graph.shape(node.output).len(), &mut free, &mut sizes);
        for &t in node.inputs.iter().chain([&node.output]) {
            if last[t] == i && t != graph.output && !free.contains(&slot_of[t]) {
                free.push(slot_of[t]);
            }
        }
    }
    (slot_of, sizes)
}

/// Activation buffers of a graph: one per slot of [`plan_buffers`], shared by tensors whose
/// lifetimes do not overlap.
struct Activations {
    buffers: Vec<wgpu::Buffer>,
    slot_of: Vec<usize>,
    bytes: u64,
}

impl Activations {
    fn new(device: &wgpu::Device, graph: &Graph, precision: Precision) -> Self {
        let elem = precision.bytes();
        let (slot_of, sizes) = plan_buffers(graph);
        let buffers = sizes
            .iter()
            .enumerate()
            .map(|(i, &len)| {
                device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(&format!("activations {i}")),
                    // Whole vec4s: kernels bind activations as vec4 arrays.
                    size: (len * elem).next_multiple_of(16).max(16) as u64,
                    usage: wgpu::BufferUsages::STORAGE
                        | wgpu::BufferUsages::COPY_DST
                        | wgpu::BufferUsages::COPY_SRC,
                    mapped_at_creation: false,
                })
            })
            .collect();
        Activations {
            buffers,
            slot_of,
            bytes: sizes.iter().map(|&s| (s * elem) as u64).sum(),
        }
    }

    fn buffer(&self, t: TensorId) -> &wgpu::Buffer {
        &self.buffers[self.slot_of[t]]
    }
}

/// Fails, naming the tensor, when one exceeds the adapter's storage binding limit.
fn check_binding_limits(ctx: &GpuContext, graph: &Graph, precision: Precision) -> Result<()> {
    let max_binding = ctx.limits.max_storage_buffer_binding_size;
    let elem = precision.bytes();
    for (t, s) in graph.tensors.iter().enumerate() {
        if (s.len() * elem) as u64 > max_binding {
            let what = graph
                .nodes
                .iter()
                .find(|n| n.output == t)
                .map_or("the input".to_string(), |n| {
                    format!("the output of {}", n.name)
                });
            return Err(Error::Gpu(format!(
                "{what} ({}x{}x{}, {} MiB) exceeds the adapter's {} MiB storage binding limit; use a smaller --size",
                s.h,
                s.w,
                s.c,
                (s.len() * elem) >> 20,
                max_binding >> 20
            )));
        }
    }
    Ok(())
}

impl GpuGraph {
    /// Creates every GPU resource the graph needs, choosing kernels for the adapter. Fails,
    /// before any GPU work, when a tensor exceeds the adapter's storage binding limit.
    pub fn new(ctx: &GpuContext, graph: &Graph) -> Result<Self> {
        Self::with_options(ctx, graph, GpuOptions::default())
    }

    /// As [`GpuGraph::new`], with kernel choices forced by `options`.
    pub fn with_options(ctx: &GpuContext, graph: &Graph, options: GpuOptions) -> Result<Self> {
        pollster::block_on(Self::create_async(ctx, graph, options))
    }

    /// [`GpuGraph::with_options`] without blocking (for the browser).
    pub async fn create_async(
        ctx: &GpuContext,
        graph: &Graph,
        options: GpuOptions,
    ) -> Result<Self> {
        ctx.health.check()?;
        check_binding_limits(ctx, graph, options.precision)?;
        super::errors::scoped_async(&ctx.device, "creating the network on the GPU", || {
            Self::create(ctx, graph, options)
        })
        .await
    }

    fn create(ctx: &GpuContext, graph: &Graph, options: GpuOptions) -> Result<Self> {
        let device = &ctx.device;
        let acts = Activations::new(device, graph, options.precision);
        let mut factory = KernelFactory::new(ctx, options)?;
        let dispatches = graph
            .nodes
            .iter()
            .map(|node| {
                let tref = |t: TensorId| TensorRef {
                    buffer: acts.buffer(t),
                    shape: graph.shape(t),
                };
                let inputs: Vec<TensorRef> = node.inputs.iter().map(|&t| tref(t)).collect();
                let io = NodeIo {
                    layer: &node.name,
                    inputs: &inputs,
                    output: tref(node.output),
                };
                node.op.encode_gpu(&mut factory, io)
            })
            .collect::<Result<Vec<_>>>()?;
        factory.check_precision()?;
        let precision = options.precision;
        let output_shape = graph.shape(graph.output);
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: output_bytes(output_shape, precision).max(16),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Ok(GpuGraph {
            device: device.clone(),
            queue: ctx.queue.clone(),
            dispatches,
            inputs: graph
                .inputs
                .iter()
                .map(|&t| (acts.buffer(t).clone(), graph.shape(t)))
                .collect(),
            output: acts.buffer(graph.output).clone(),
            readback,
            output_shape,
            pipelines: factory.pipeline_count(),
            activation_bytes: acts.bytes,
            variants: factory.variants(),
            frame: std::sync::Mutex::new(()),
            health: ctx.health.clone(),
            precision,
        })
    }

    /// The recorded kernel launches, in execution order.
    pub fn dispatches(&self) -> &[Dispatch] {
        &self.dispatches
    }

    /// Number of distinct pipelines the graph compiled.
    pub fn pipeline_count(&self) -> usize {
        self.pipelines
    }

    /// Which kernel variants this graph runs, for reports.
    pub fn variants(&self) -> &str {
        &self.variants
    }

    /// Bytes of activation memory after lifetime-based sharing.
    pub fn activation_bytes(&self) -> u64 {
        self.activation_bytes
    }

    /// The device the graph lives on.
    pub fn device(&self) -> &wgpu::Device {
        &self.device
    }

    /// The queue it submits to.
    pub fn queue(&self) -> &wgpu::Queue {
        &self.queue
    }

    /// Checks `input` against the network's input shape and queues its upload.
    pub fn upload(&self, input: &Tensor) -> Result<()> {
        self.upload_inputs(&[input])
    }

    /// Checks `inputs` against the graph's input shapes (in [`Graph::inputs`] order) and
    /// queues their uploads.
    pub fn upload_inputs(&self, inputs: &[&Tensor]) -> Result<()> {
        let shapes: Vec<Shape> = self.inputs.iter().map(|(_, s)| *s).collect();
        crate::graph::check_input_shapes(&shapes, inputs)?;
        for ((buffer, _), input) in self.inputs.iter().zip(inputs) {
            self.queue
                .write_buffer(buffer, 0, &to_storage(&input.data, self.precision));
        }
        Ok(())
    }

    /// Records every dispatch into one compute pass of `encoder`, then the output copy.
    pub fn encode(&self, encoder: &mut wgpu::CommandEncoder) {
        record_pass(encoder, "inference", &self.dispatches);
        self.encode_readback_copy(encoder);
    }

    /// Records the copy of the output into the mappable readback buffer.
    pub fn encode_readback_copy(&self, encoder: &mut wgpu::CommandEncoder) {
        let bytes = output_bytes(self.output_shape, self.precision);
        encoder.copy_buffer_to_buffer(&self.output, 0, &self.readback, 0, bytes);
    }

    /// Waits for the submitted work and reads the output back.
    pub fn read_output(&self) -> Result<Tensor> {
        pollster::block_on(self.read_output_async())
    }

    /// [`GpuGraph::read_output`] without blocking.
    pub async fn read_output_async(&self) -> Result<Tensor> {
        let s = self.output_shape;
        let data = match self.precision {
            Precision::F32 => {
                super::read_buffer_async(&self.device, &self.readback, s.len(), "the output", None)
                    .await?
            }
            Precision::F16 => from_f16(
                &super::read_buffer_async(
                    &self.device,
                    &self.readback,
                    s.len(),
                    "the output",
                    None,
                )
                .await?,
            ),
        };
        Ok(Tensor::new(s.h, s.w, s.c, data))
    }

    /// A profiler sized for this graph, in `mode` (default: the best the device offers).
    pub fn profiler(&self, mode: Option<TimingMode>) -> Profiler {
        let mode = mode.unwrap_or(TimingMode::best(self.device.features()));
        Profiler::new(&self.device, &self.queue, self.dispatches.len(), mode)
    }

    /// One inference with per-dispatch GPU timestamps (none in CPU-only mode).
    pub fn run_profiled(
        &self,
        input: &Tensor,
        profiler: &Profiler,
    ) -> Result<(Tensor, Option<FrameTiming>)> {
        let _frame = self.frame.lock().unwrap_or_else(|e| e.into_inner());
        self.upload(input)?;
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("frame"),
            });
        profiler.encode(&mut encoder, &self.dispatches);
        self.encode_readback_copy(&mut encoder);
        self.queue.submit([encoder.finish()]);
        let out = self.read_output()?;
        Ok((out, profiler.read(&self.device)?))
    }

    /// Runs only `dispatches[range]` on whatever the buffers hold, and waits for the GPU to
    /// finish: the explicit sync that kernel benchmarks time.
    pub fn run_dispatches(&self, range: std::ops::Range<usize>) -> Result<()> {
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("dispatches"),
            });
        record_pass(&mut encoder, "dispatches", &self.dispatches[range]);
        self.queue.submit([encoder.finish()]);
        super::wait_idle(&self.device)
    }

    /// One inference: upload, one command buffer, one readback.
    pub fn run(&self, input: &Tensor) -> Result<Tensor> {
        self.run_inputs(&[input])
    }

    /// One run of a graph of several inputs: uploads, one command buffer, one readback.
    pub fn run_inputs(&self, inputs: &[&Tensor]) -> Result<Tensor> {
        let _frame = self.frame.lock().unwrap_or_else(|e| e.into_inner());
        pollster::block_on(self.frame_async(inputs))
    }

    /// [`GpuGraph::run`] without blocking (for the browser). Await one frame before starting
    /// the next on the same graph: its readback buffer is mapped for the frame's duration.
    pub async fn run_async(&self, input: &Tensor) -> Result<Tensor> {
        self.frame_async(&[input]).await
    }

    /// [`GpuGraph::run_inputs`] without blocking.
    pub async fn run_inputs_async(&self, inputs: &[&Tensor]) -> Result<Tensor> {
        self.frame_async(inputs).await
    }

    async fn frame_async(&self, inputs: &[&Tensor]) -> Result<Tensor> {
        self.health.check()?;
        super::errors::scoped_async(&self.device, "running a frame", || {
            self.upload_inputs(inputs)?;
            let mut encoder = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("frame"),
                });
            self.encode(&mut encoder);
            self.queue.submit([encoder.finish()]);
            Ok(())
        })
        .await?;
        self.read_output_async().await
    }

    /// Breaks the first dispatch (its workgroup count past the adapter's limit), so tests can
    /// check that a GPU validation error comes back as an error. Not for other uses.
    #[doc(hidden)]
    pub fn break_first_dispatch_for_tests(&mut self) {
        if let Some(d) = self.dispatches.first_mut() {
            d.workgroups = [u32::MAX, 1, 1];
        }
    }
}

/// Frames in flight on one [`GpuGraph`]: each [`Pipeline::submit`] uploads and submits a
/// frame and hands back the oldest one once `depth` are in flight, so the GPU runs frame N
/// while the caller reads back N-1 and prepares N+1. Readback buffers rotate; nothing is
/// allocated per frame. A depth of 1 is the plain, unpipelined loop.
pub struct Pipeline<'g, T> {
    gpu: &'g GpuGraph,
    readbacks: Vec<wgpu::Buffer>,
    in_flight: std::collections::VecDeque<(usize, wgpu::SubmissionIndex, T)>,
    next: usize,
}

impl GpuGraph {
    /// A pipeline keeping up to `depth` (at least 1) frames in flight.
    pub fn pipeline<T>(&self, depth: usize) -> Pipeline<'_, T> {
        let readbacks = (0..depth.max(1))
            .map(|i| {
                self.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(&format!("readback {i}")),
                    size: output_bytes(self.output_shape, self.precision).max(16),
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                })
            })
            .collect();
        Pipeline {
            gpu: self,
            readbacks,
            in_flight: std::collections::VecDeque::new(),
            next: 0,
        }
    }
}

impl<T> Pipeline<'_, T> {
    /// Submits the frame of `inputs` (tagged `tag`); returns the oldest frame's output when
    /// the pipeline is full.
    pub fn submit(&mut self, inputs: &[&Tensor], tag: T) -> Result<Option<(T, Tensor)>> {
        let done = if self.in_flight.len() == self.readbacks.len() {
            self.pop()?
        } else {
            None
        };
        let g = self.gpu;
        g.health.check()?;
        let slot = self.next % self.readbacks.len();
        self.next += 1;
        let index = super::errors::scoped(&g.device, "running a frame", || {
            g.upload_inputs(inputs)?;
            let mut encoder = g
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("frame"),
                });
            record_pass(&mut encoder, "inference", &g.dispatches);
            let bytes = output_bytes(g.output_shape, g.precision);
            encoder.copy_buffer_to_buffer(&g.output, 0, &self.readbacks[slot], 0, bytes);
            Ok(g.queue.submit([encoder.finish()]))
        })?;
        self.in_flight.push_back((slot, index, tag));
        Ok(done)
    }

    /// Waits for and returns the oldest frame in flight.
    pub fn pop(&mut self) -> Result<Option<(T, Tensor)>> {
        let Some((slot, index, tag)) = self.in_flight.pop_front() else {
            return Ok(None);
        };
        let s = self.gpu.output_shape;
        let (device, buffer) = (&self.gpu.device, &self.readbacks[slot]);
        let data = match self.gpu.precision {
            Precision::F32 => {
                super::read_buffer_after(device, buffer, s.len(), "the output", Some(index))?
            }
            Precision::F16 => from_f16(&super::read_buffer_after(
                device,
                buffer,
                s.len(),
                "the output",
                Some(index),
            )?),
        };
        Ok(Some((tag, Tensor::new(s.h, s.w, s.c, data))))
    }
}

/// Bytes the output of `shape` takes at `precision`, rounded up to whole words (copies move
/// multiples of 4 bytes).
fn output_bytes(shape: Shape, precision: Precision) -> u64 {
    (shape.len() * precision.bytes()).next_multiple_of(4) as u64
}

/// f16 bit patterns as f32 values.
fn from_f16(bits: &[u16]) -> Vec<f32> {
    bits.iter()
        .map(|&b| half::f16::from_bits(b).to_f32())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::{Activation, ResizeMode};
    use crate::tensor::Size;

    #[test]
    fn buffer_plan_never_aliases_live_tensors() {
        // A chain with a long-lived skip: input -> a -> b -> c(a + up(b)).
        let mut g = Graph::new(Shape { h: 4, w: 4, c: 2 });
        let elementwise = |g: &mut Graph, name, x| {
            g.pointwise(name, x, 2, vec![1.0; 4], vec![0.0; 2], Activation::Sigmoid)
                .unwrap()
        };
        let a = elementwise(&mut g, "a", Graph::INPUT);
        let b = elementwise(&mut g, "b", a);
        let b2 = elementwise(&mut g, "b2", b);
        let c = g
            .resize("c", b2, ResizeMode::Nearest, Size::new(4, 4), Some(a))
            .unwrap();
        let (slot, _) = plan_buffers(&g);
        let last = g.last_uses();
        // Tensor t is live from the node that writes it to its last use.
        let born = |t: usize| {
            if t == 0 {
                0
            } else {
                g.nodes.iter().position(|n| n.output == t).unwrap()
            }
        };
        for x in 0..g.tensors.len() {
            for y in x + 1..g.tensors.len() {
                let overlap = born(x) <= last[y] && born(y) <= last[x];
                assert!(
                    !(overlap && slot[x] == slot[y]),
                    "tensors {x} and {y} share a slot while both live"
                );
            }
        }
        assert_eq!(g.output, c);
        assert!(
            slot.iter().max().unwrap() + 1 < g.tensors.len(),
            "no slot was reused"
        );
    }
}
