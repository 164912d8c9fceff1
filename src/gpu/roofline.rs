//! The adapter's own ceilings, measured with two WGSL microbenchmarks: FMA throughput
//! (`shaders/roofline_fma.wgsl`) and streaming bandwidth (`shaders/roofline_copy.wgsl`), and
//! its floor: the time of an almost empty dispatch (the copy kernel on 1 KiB). Kernel reports
//! compare each kernel against the roof that bounds it.

use super::context::GpuContext;
use super::kernels::roofline::{COPY, CopyParams, FMA};
use super::launch::{Bind, Dispatch, Launcher};
use super::profiler::{FrameTiming, Profiler, TimingMode};
use super::shader::Precision;
use crate::error::Result;

/// Attainable compute and bandwidth of an adapter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Roofline {
    /// FMA throughput, GFLOP/s (an FMA counts as 2 FLOPs).
    pub gflops: f64,
    /// Streaming copy bandwidth, GB/s (read + written bytes).
    pub gbps: f64,
    /// The time of a dispatch that does almost nothing (one workgroup copying 1 KiB), timed
    /// like a network's kernels, in microseconds (median of [`FLOOR_SAMPLES`]): a layer whose
    /// time at the roof is below it is bound by dispatching, not by the roof. `None` without
    /// timestamps.
    pub dispatch_us: Option<f64>,
}

impl Roofline {
    /// The ceiling for a kernel of `flops` over `bytes`: min(compute, intensity * bandwidth),
    /// and whether it is compute-bound.
    pub fn attainable(&self, flops: f64, bytes: f64) -> (f64, bool) {
        if bytes <= 0.0 {
            return (self.gflops, true);
        }
        let mem = flops / bytes * self.gbps;
        if mem >= self.gflops {
            (self.gflops, true)
        } else {
            (mem, false)
        }
    }
}

const FMA_ITERS: u32 = 256;
/// Independent vec4 FMA chains per invocation in `roofline_fma.wgsl`: with 8, the px convs'
/// 64-accumulator tiles ran 8% above the roof on lavapipe; 16 and 32 measured 58 and 59-60
/// GFLOP/s against 54 (the loop's own instructions amortised).
const FMA_CHAINS: f64 = 32.0;
const FMA_WORKGROUPS: usize = 4096;
const COPY_BYTES: usize = 64 << 20;
const REPEATS: usize = 5;

/// Runs `dispatches` once with timestamps (where the adapter has them): their timing and the
/// wall-clock seconds from submit to idle.
fn run_timed(
    ctx: &GpuContext,
    profiler: &Profiler,
    dispatches: &[Dispatch],
) -> Result<(Option<FrameTiming>, f64)> {
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    profiler.encode(&mut enc, dispatches);
    let t = web_time::Instant::now();
    ctx.queue.submit([enc.finish()]);
    let timing = profiler.read(&ctx.device)?;
    super::wait_idle(&ctx.device)?;
    Ok((timing, t.elapsed().as_secs_f64()))
}

/// Times one dispatch `REPEATS` times and returns the median seconds.
fn time(ctx: &GpuContext, d: &Dispatch) -> Result<f64> {
    let mode = TimingMode::best(ctx.features);
    let profiler = Profiler::new(&ctx.device, &ctx.queue, 1, mode);
    let mut secs = Vec::new();
    for _ in 0..REPEATS + 1 {
        let (timing, wall) = run_timed(ctx, &profiler, std::slice::from_ref(d))?;
        secs.push(timing.map_or(wall, |t| t.frame_ns * 1e-9));
    }
    secs.remove(0); // first run includes driver warm-up
    secs.sort_by(f64::total_cmp);
    Ok(secs[secs.len() / 2])
}

/// Dispatches in a row timed for the dispatch floor.
const FLOOR_DISPATCHES: usize = 16;
/// Dispatch times the floor is the median of.
pub const FLOOR_SAMPLES: usize = REPEATS * FLOOR_DISPATCHES;

/// Median microseconds of one dispatch among `FLOOR_DISPATCHES` copies of `d` in a row,
/// timed between dispatches as a network's are, or `None` without timestamps.
fn time_floor(ctx: &GpuContext, d: &Dispatch) -> Result<Option<f64>> {
    let mode = TimingMode::best(ctx.features);
    if mode == TimingMode::CpuOnly {
        return Ok(None);
    }
    let row = vec![d.clone(); FLOOR_DISPATCHES];
    let profiler = Profiler::new(&ctx.device, &ctx.queue, row.len(), mode);
    let mut us = Vec::new();
    for repeat in 0..REPEATS + 1 {
        let (timing, _) = run_timed(ctx, &profiler, &row)?;
        // The first run includes driver warm-up.
        if let (Some(t), true) = (timing, repeat > 0) {
            us.extend(t.kernels_ns.iter().map(|ns| ns * 1e-3));
        }
    }
    us.sort_by(f64::total_cmp);
    Ok(us.get(us.len() / 2).copied())
}

/// Measures both roofs and the dispatch floor (about a second on lavapipe, milliseconds on a
/// real GPU).
pub fn measure(ctx: &GpuContext) -> Result<Roofline> {
    let device = &ctx.device;
    let mut f = Launcher::new(ctx, Precision::F32);
    let storage = |size: usize| {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("roofline"),
            size: size as u64,
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        })
    };

    let invocations = FMA_WORKGROUPS * 64;
    let out = storage(invocations * 16);
    let workgroups = f.fold("roofline/fma", FMA_WORKGROUPS)?;
    let fma = f.launch(
        "roofline/fma",
        &FMA,
        &[("ITERS", FMA_ITERS as f64)],
        &[Bind::Buffer(&out)],
        workgroups,
    );
    let flops = invocations as f64 * FMA_ITERS as f64 * FMA_CHAINS * 4.0 * 2.0;
    let gflops = flops / time(ctx, &fma)? / 1e9;

    let bytes = COPY_BYTES.min(ctx.limits.max_storage_buffer_binding_size as usize) & !15;
    let (src, dst) = (storage(bytes), storage(bytes));
    let count = (bytes / 16) as u32;
    let params = CopyParams {
        count,
        _pad0: 0,
        _pad1: 0,
        _pad2: 0,
    };
    let workgroups = f.fold("roofline/copy", (count as usize).div_ceil(64))?;
    let binds = [
        Bind::Params(&params),
        Bind::Buffer(&src),
        Bind::Buffer(&dst),
    ];
    let copy = f.launch("roofline/copy", &COPY, &[], &binds, workgroups);
    let gbps = 2.0 * bytes as f64 / time(ctx, &copy)? / 1e9;

    let tiny = CopyParams {
        count: 64,
        ..params
    };
    let binds = [Bind::Params(&tiny), Bind::Buffer(&src), Bind::Buffer(&dst)];
    let one = f.launch("roofline/dispatch", &COPY, &[], &binds, [1, 1, 1]);
    let dispatch_us = time_floor(ctx, &one)?;
    Ok(Roofline {
        gflops,
        gbps,
        dispatch_us,
    })
}
