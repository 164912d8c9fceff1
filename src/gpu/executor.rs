//! Runs a [`Graph`] on the GPU. Everything is made once, at load: the pipelines, one weight
//! and uniform buffer per layer, the activation buffers (shared between tensors whose
//! lifetimes do not overlap) and every bind group. A frame is then one upload, one command
//! buffer holding every dispatch, and one readback of the output.

use super::context::GpuContext;
use super::drivers::GpuOp;
use super::launch::{Dispatch, Launcher, NodeIo, TensorRef, record_pass, to_storage};
use super::plan::{self, GpuOptions, Layer, Plan};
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
    /// Each dispatch's plan, with its op's label.
    plans: Vec<(&'static str, Plan)>,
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

/// The plan of `node` over `layer`; fails where its kernel cannot store at
/// the requested precision.
fn plan_node(
    node: &crate::graph::Node,
    layer: &Layer,
    caps: &plan::Caps,
    options: &GpuOptions,
) -> Result<Plan> {
    let p = plan::plan(&node.op, layer, caps, options);
    if options.precision == Precision::F16 && !p.kernel().has_precisions() {
        return Err(Error::argument(
            "--precision",
            format!(
                "--precision f16 covers the network ops; {} runs {}, which stores f32 only",
                node.name,
                p.kernel().name
            ),
        ));
    }
    Ok(p)
}

/// Where a tensor lives: a buffer slot of [`plan_buffers`] and an element offset in it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Place {
    slot: usize,
    offset: usize,
}

/// The inputs of channel concats (two-input nodes of ops that read them as one, see
/// [`crate::ops::Operation::reads_concat`]) that can share one buffer, first input first, so
/// a kernel can read both through one binding. A pair qualifies where both are written by
/// nodes (graph inputs are uploaded whole), neither is the graph's output or in another pair,
/// and the later one's producer does not read the earlier one (a dispatch may not read and
/// write one buffer).
fn concat_pairs(graph: &Graph) -> Vec<(TensorId, TensorId)> {
    let mut producer = vec![None; graph.tensors.len()];
    for (i, node) in graph.nodes.iter().enumerate() {
        producer[node.output] = Some(i);
    }
    let mut paired = vec![false; graph.tensors.len()];
    let mut pairs = Vec::new();
    for node in &graph.nodes {
        let &[a, b] = node.inputs.as_slice() else {
            continue;
        };
        let (Some(pa), Some(pb)) = (producer[a], producer[b]) else {
            continue;
        };
        let (first, later) = if pa < pb { (a, pb) } else { (b, pa) };
        if node.op.reads_concat()
            && a != b
            && !paired[a]
            && !paired[b]
            && ![a, b].contains(&graph.output)
            && !graph.nodes[later].inputs.contains(&first)
        {
            paired[a] = true;
            paired[b] = true;
            pairs.push((a, b));
        }
    }
    pairs
}

/// Buffer slots being handed out: their sizes, how many placed tensors each still holds,
/// and which are free.
#[derive(Default)]
struct Slots {
    sizes: Vec<usize>,
    live: Vec<usize>,
    free: Vec<usize>,
}

impl Slots {
    /// A slot of at least `len` elements holding `count` tensors: best fit among the free
    /// ones (the smallest that holds it, else the largest, grown), or a new one.
    fn take(&mut self, len: usize, count: usize) -> usize {
        let sizes = &self.sizes;
        let pick = self
            .free
            .iter()
            .enumerate()
            .filter(|&(_, &s)| sizes[s] >= len)
            .min_by_key(|&(_, &s)| sizes[s])
            .or_else(|| self.free.iter().enumerate().max_by_key(|&(_, &s)| sizes[s]))
            .map(|(i, _)| i);
        let slot = match pick {
            Some(i) => self.free.swap_remove(i),
            None => {
                self.sizes.push(0);
                self.live.push(0);
                self.sizes.len() - 1
            }
        };
        self.sizes[slot] = self.sizes[slot].max(len);
        self.live[slot] = count;
        slot
    }

    /// One of the slot's tensors is dead; the slot is free once all are.
    fn release(&mut self, slot: usize) {
        self.live[slot] -= 1;
        if self.live[slot] == 0 {
            self.free.push(slot);
        }
    }
}

/// Assigns every tensor a place so that tensors whose lifetimes do not overlap share memory,
/// and the two inputs of each [`concat_pairs`] pair lie in one slot, the second at the first
/// multiple of `align` elements past the first (the slot is taken when the first of them is
/// written and freed when both are dead). Returns each tensor's place and each slot's size in
/// elements.
fn plan_buffers(graph: &Graph, align: usize) -> (Vec<Place>, Vec<usize>) {
    let n = graph.tensors.len();
    let last = graph.last_uses();
    let mut pair_of = vec![None; n];
    for (a, b) in concat_pairs(graph) {
        pair_of[a] = Some((a, b));
        pair_of[b] = Some((a, b));
    }
    let mut place: Vec<Option<Place>> = vec![None; n];
    let mut slots = Slots::default();
    let put = |t: TensorId, place: &mut Vec<Option<Place>>, slots: &mut Slots| {
        if place[t].is_some() {
            return; // the second of a pair, placed with the first
        }
        let len = |t: TensorId| graph.shape(t).len();
        match pair_of[t] {
            None => {
                let slot = slots.take(len(t), 1);
                place[t] = Some(Place { slot, offset: 0 });
            }
            Some((a, b)) => {
                let second = len(a).next_multiple_of(align);
                let slot = slots.take(second + len(b), 2);
                place[a] = Some(Place { slot, offset: 0 });
                place[b] = Some(Place {
                    slot,
                    offset: second,
                });
            }
        }
    };
    for &t in &graph.inputs {
        put(t, &mut place, &mut slots);
    }
    let mut dead = vec![false; n];
    for (i, node) in graph.nodes.iter().enumerate() {
        // The output is placed before the inputs are released, so it never aliases them.
        put(node.output, &mut place, &mut slots);
        for &t in node.inputs.iter().chain([&node.output]) {
            if last[t] == i && t != graph.output && !dead[t] {
                dead[t] = true;
                slots.release(place[t].expect("placed").slot);
            }
        }
    }
    let place = place
        .into_iter()
        .map(|p| p.expect("every tensor is placed"))
        .collect();
    (place, slots.sizes)
}

/// Activation buffers of a graph: one per slot of [`plan_buffers`], shared by tensors whose
/// lifetimes do not overlap.
struct Activations {
    buffers: Vec<wgpu::Buffer>,
    place: Vec<Place>,
    elem: usize,
    bytes: u64,
}

impl Activations {
    fn new(ctx: &GpuContext, graph: &Graph, precision: Precision) -> Self {
        let (device, elem) = (&ctx.device, precision.bytes());
        // A pair's second tensor starts where the adapter may bind from (and on a vec4).
        let align = (ctx.limits.min_storage_buffer_offset_alignment as usize).max(16) / elem;
        let (place, sizes) = plan_buffers(graph, align);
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
            place,
            elem,
            bytes: sizes.iter().map(|&s| (s * elem) as u64).sum(),
        }
    }

    /// The buffer of a tensor that starts it (graph inputs and output are never paired).
    fn buffer(&self, t: TensorId) -> &wgpu::Buffer {
        debug_assert_eq!(self.place[t].offset, 0);
        &self.buffers[self.place[t].slot]
    }

    /// Tensor `t` of shape `shape` where it lives.
    fn tensor(&self, t: TensorId, shape: Shape) -> TensorRef<'_> {
        let Place { slot, offset } = self.place[t];
        TensorRef {
            buffer: &self.buffers[slot],
            offset: (offset * self.elem) as u64,
            // Whole vec4s: kernels bind activations as vec4 arrays.
            size: (shape.len() * self.elem).next_multiple_of(16).max(16) as u64,
            shape,
        }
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
        let acts = Activations::new(ctx, graph, options.precision);
        let mut launcher = Launcher::new(ctx, options.precision);
        let caps = ctx.caps();
        plan::check(&caps, &options)?;
        let mut plans = Vec::with_capacity(graph.nodes.len());
        let dispatches = graph
            .nodes
            .iter()
            .map(|node| {
                let tref = |t: TensorId| acts.tensor(t, graph.shape(t));
                let inputs: Vec<TensorRef> = node.inputs.iter().map(|&t| tref(t)).collect();
                let shapes: Vec<Shape> = inputs.iter().map(|t| t.shape).collect();
                let layer = Layer {
                    inputs: &shapes,
                    output: graph.shape(node.output),
                    adjacent: launcher.one_binding(&inputs).is_some(),
                };
                let plan = plan_node(node, &layer, &caps, &options)?;
                plans.push((node.op.label(), plan));
                let io = NodeIo {
                    layer: &node.name,
                    inputs: &inputs,
                    output: tref(node.output),
                };
                node.op.launch(&plan, &mut launcher, io)
            })
            .collect::<Result<Vec<_>>>()?;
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
            pipelines: launcher.pipeline_count(),
            activation_bytes: acts.bytes,
            variants: plan::summary(plans.iter().copied(), &caps, &options),
            plans,
            frame: std::sync::Mutex::new(()),
            health: ctx.health.clone(),
            precision,
        })
    }

    /// The recorded kernel launches, in execution order.
    pub fn dispatches(&self) -> &[Dispatch] {
        &self.dispatches
    }

    /// Each dispatch's plan (the kernel and its specialisation), with its op's label, in
    /// execution order.
    pub fn plans(&self) -> &[(&'static str, Plan)] {
        &self.plans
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
        let (shape, precision) = (self.output_shape, self.precision);
        read_output(&self.device, &self.readback, shape, precision, None).await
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
        let g = self.gpu;
        let buffer = &self.readbacks[slot];
        let out = read_output(&g.device, buffer, g.output_shape, g.precision, Some(index));
        Ok(Some((tag, pollster::block_on(out)?)))
    }
}

/// Bytes the output of `shape` takes at `precision`, rounded up to whole words (copies move
/// multiples of 4 bytes).
fn output_bytes(shape: Shape, precision: Precision) -> u64 {
    (shape.len() * precision.bytes()).next_multiple_of(4) as u64
}

/// The output of `shape` stored at `precision` in the mapped-readable `buffer`, after
/// submission `index` (or all submitted work).
async fn read_output(
    device: &wgpu::Device,
    buffer: &wgpu::Buffer,
    shape: Shape,
    precision: Precision,
    index: Option<wgpu::SubmissionIndex>,
) -> Result<Tensor> {
    let n = shape.len();
    let data = match precision {
        Precision::F32 => super::read_buffer_async(device, buffer, n, "the output", index).await?,
        Precision::F16 => {
            from_f16(&super::read_buffer_async(device, buffer, n, "the output", index).await?)
        }
    };
    Ok(Tensor::new(shape.h, shape.w, shape.c, data))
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
    use crate::ops::{Activation, Padding, ResizeMode};
    use crate::tensor::Size;

    /// Tensor t is live from the node that writes it (0 for inputs) to its last use.
    fn born(g: &Graph, t: usize) -> usize {
        g.nodes.iter().position(|n| n.output == t).unwrap_or(0)
    }

    /// No two tensors live at the same time overlap in their slots.
    fn assert_no_live_overlap(g: &Graph, place: &[Place]) {
        let last = g.last_uses();
        let span = |t: usize| place[t].offset..place[t].offset + g.shape(t).len();
        for x in 0..g.tensors.len() {
            for y in x + 1..g.tensors.len() {
                let live = born(g, x) <= last[y] && born(g, y) <= last[x];
                let (a, b) = (span(x), span(y));
                let overlap = place[x].slot == place[y].slot && a.start < b.end && b.start < a.end;
                assert!(
                    !(live && overlap),
                    "tensors {x} ({a:?}) and {y} ({b:?}) overlap in slot {} while both live",
                    place[x].slot
                );
            }
        }
    }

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
        let (place, _) = plan_buffers(&g, 4);
        assert_no_live_overlap(&g, &place);
        assert_eq!(g.output, c);
        assert!(place.iter().all(|p| p.offset == 0), "no concat, no offsets");
        let slots = place.iter().map(|p| p.slot).max().unwrap() + 1;
        assert!(slots < g.tensors.len(), "no slot was reused");
    }

    #[test]
    fn concat_inputs_share_a_slot_where_no_dispatch_reads_and_writes_it() {
        // feat (5x3x6 = 90 elements) lives long; up is written just before the concat conv.
        let mut g = Graph::new(Shape { h: 5, w: 3, c: 2 });
        let pw = |g: &mut Graph, name, x, c: usize| {
            g.pointwise(name, x, c, vec![0.5; 2 * c], vec![0.0; c], Activation::None)
                .unwrap()
        };
        let conv = |g: &mut Graph, name, inputs: &[usize], cin: usize| {
            g.conv2d(
                name,
                inputs,
                (1, 1, 2),
                1,
                Padding::Same,
                vec![0.1; cin * 2],
                vec![0.0; 2],
                Activation::None,
            )
            .unwrap()
        };
        let feat = pw(&mut g, "feat", Graph::INPUT, 6);
        let mid = conv(&mut g, "mid", &[feat], 6);
        let up = pw(&mut g, "up", mid, 2);
        let cat = conv(&mut g, "cat", &[feat, up], 8);
        // A concat with the graph input, and one whose second input's producer reads the first.
        let with_input = conv(&mut g, "with_input", &[Graph::INPUT, cat], 4);
        let from_first = pw(&mut g, "from_first", with_input, 2);
        let out = conv(&mut g, "out", &[with_input, from_first], 4);
        assert_eq!(concat_pairs(&g), vec![(feat, up)]);
        let (place, sizes) = plan_buffers(&g, 64);
        assert_no_live_overlap(&g, &place);
        assert_eq!(place[up].slot, place[feat].slot);
        assert_eq!(
            (place[feat].offset, place[up].offset),
            (0, 128),
            "90 rounded up to 64s"
        );
        assert!(sizes[place[feat].slot] >= 128 + 30);
        for t in [Graph::INPUT, cat, with_input, from_first, out] {
            assert_eq!(place[t].offset, 0, "tensor {t} is not paired");
        }
    }
}
