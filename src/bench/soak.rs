//! `wgdepth soak`: many frames of one model, watching the process's resident memory and
//! wgpu's resource counters, and the latency drift from the first tenth of the run to the
//! last. A long run must not grow.

use web_time::Instant;

use super::{bench_input, median};
use crate::error::Result;
use crate::gpu::{GpuContext, GpuGraph, GpuOptions};
use crate::models::LoadedModel;

/// The state at one point of a soak.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoakSample {
    /// Frames run so far.
    pub frame: usize,
    /// Resident set size of the process, KiB (0 where the OS does not say).
    pub rss_kib: u64,
    /// Live wgpu buffers.
    pub buffers: isize,
    /// Memory of those buffers, bytes.
    pub buffer_memory: isize,
    /// Live bind groups.
    pub bind_groups: isize,
    /// Live command encoders.
    pub command_encoders: isize,
}

/// What a soak measured.
#[derive(Clone, Debug, PartialEq)]
pub struct SoakReport {
    /// At the start, after every tenth of the frames, and at the end.
    pub samples: Vec<SoakSample>,
    /// Median latency of the first tenth of the frames, ms.
    pub first_ms: f64,
    /// Median latency of the last tenth, ms.
    pub last_ms: f64,
}

/// The process's resident set size in KiB, from `/proc/self/status` (Linux); 0 elsewhere.
pub fn rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

fn sample(ctx: &GpuContext, frame: usize) -> SoakSample {
    let c = ctx.device.get_internal_counters();
    SoakSample {
        frame,
        rss_kib: rss_kib(),
        buffers: c.hal.buffers.read(),
        buffer_memory: c.hal.buffer_memory.read(),
        bind_groups: c.hal.bind_groups.read(),
        command_encoders: c.hal.command_encoders.read(),
    }
}

/// Runs `frames` frames of `model`, sampling at the start, every tenth and the end.
pub fn soak(
    ctx: &GpuContext,
    model: &LoadedModel,
    frames: usize,
    options: GpuOptions,
    mut progress: impl FnMut(&SoakSample),
) -> Result<SoakReport> {
    let gpu = GpuGraph::with_options(ctx, &model.graph, options)?;
    let input = bench_input(&model.graph);
    let mut samples = vec![sample(ctx, 0)];
    progress(&samples[0]);
    let tenth = (frames / 10).max(1);
    let mut ms = Vec::with_capacity(frames);
    for i in 1..=frames {
        let t = Instant::now();
        gpu.run(&input)?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
        if i % tenth == 0 || i == frames {
            let s = sample(ctx, i);
            progress(&s);
            samples.push(s);
        }
    }
    let n = tenth.min(ms.len());
    Ok(SoakReport {
        samples,
        first_ms: median(&ms[..n]),
        last_ms: median(&ms[ms.len() - n..]),
    })
}
