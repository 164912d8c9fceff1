//! `wgdepth profile`: a Chrome trace event document of whole profiled frames.

use web_time::Instant;

use serde_json::{Value, json};

use super::{bench_input, kernel_infos};
use crate::error::{Error, Result};
use crate::gpu::GpuGraph;
use crate::gpu::profiler::TimingMode;
use crate::graph::Graph;

/// Profiles `frames` inferences and returns a Chrome trace event document: per frame, CPU
/// slices for upload, submit and readback (thread "CPU"), and one slice per kernel on the
/// thread "GPU", placed from the frame's submit time by the GPU timestamps.
pub fn trace(gpu: &GpuGraph, graph: &Graph, frames: usize) -> Result<Value> {
    let profiler = gpu.profiler(None);
    if profiler.mode() == TimingMode::CpuOnly {
        return Err(Error::Gpu(
            "this adapter has no timestamp queries, so no per-kernel GPU trace can be made".into(),
        ));
    }
    let infos = kernel_infos(graph);
    let input = bench_input(graph);
    let origin = Instant::now();
    let us = |t: Instant| t.duration_since(origin).as_secs_f64() * 1e6;
    let mut events = vec![
        json!({"name": "process_name", "ph": "M", "pid": 1, "args": {"name": "wgdepth"}}),
        json!({"name": "thread_name", "ph": "M", "pid": 1, "tid": 1, "args": {"name": "CPU"}}),
        json!({"name": "thread_name", "ph": "M", "pid": 1, "tid": 2, "args": {"name": "GPU"}}),
    ];
    let mut slice = |name: &str, cat: &str, tid: u32, ts: f64, dur: f64, args: Value| {
        events.push(json!({"name": name, "cat": cat, "ph": "X", "pid": 1, "tid": tid, "ts": ts, "dur": dur, "args": args}));
    };
    for frame in 0..frames {
        let t0 = Instant::now();
        gpu.upload(&input)?;
        let t1 = Instant::now();
        let mut enc = gpu.device().create_command_encoder(&Default::default());
        profiler.encode(&mut enc, gpu.dispatches());
        gpu.encode_readback_copy(&mut enc);
        gpu.queue().submit([enc.finish()]);
        let t2 = Instant::now();
        gpu.read_output()?;
        let timing = profiler
            .read(gpu.device())?
            .ok_or_else(|| Error::Gpu("the frame's timestamps were not recorded".into()))?;
        let t3 = Instant::now();
        let fa = json!({"frame": frame});
        for (name, a, b) in [
            ("upload", t0, t1),
            ("encode+submit", t1, t2),
            ("wait+readback", t2, t3),
        ] {
            slice(name, "cpu", 1, us(a), us(b) - us(a), fa.clone());
        }
        let mut ts = us(t2);
        for (info, &ns) in infos.iter().zip(&timing.kernels_ns) {
            let dur = ns / 1e3;
            let args =
                json!({"frame": frame, "op": info.op, "shape": info.shape, "macs": info.macs});
            slice(&info.name, info.op, 2, ts, dur, args);
            ts += dur;
        }
    }
    Ok(json!({"traceEvents": events, "displayTimeUnit": "ms"}))
}
