//! The subcommands, one module per family: each holds its commands' clap arguments and the
//! code that turns them into library calls and report lines. What several share is in
//! [`args`] (the model and adapter arguments, the choice parsers) and here (running a graph
//! on the GPU or the CPU reference, and bits of reports).

pub mod args;
pub mod bench;
pub mod eval;
pub mod exec;
pub mod photo;
pub mod run;
pub mod setup;
pub mod stream;

use std::path::Path;

use web_time::Instant;
use wgdepth::gpu::{GpuContext, GpuGraph, GpuOptions};
use wgdepth::graph::Graph;
use wgdepth::{Result, Tensor};

/// `graph` built for the GPU of `ctx`, or none for the CPU reference.
pub fn gpu_graph(
    ctx: Option<&GpuContext>,
    graph: &Graph,
    options: GpuOptions,
) -> Result<Option<GpuGraph>> {
    ctx.map(|c| GpuGraph::with_options(c, graph, options))
        .transpose()
}

/// One run of `graph` on `inputs`: on `gpu` (its build of `graph`) where there is one, else
/// on the CPU reference.
pub fn run_on(gpu: Option<&GpuGraph>, graph: &Graph, inputs: &[&Tensor]) -> Result<Tensor> {
    match gpu {
        Some(g) => g.run_inputs(inputs),
        None => graph.run_cpu_inputs(inputs),
    }
}

/// What reports call the device: the adapter, or the CPU reference without one.
pub fn device_name(ctx: Option<&GpuContext>) -> String {
    ctx.map_or("CPU reference".to_string(), GpuContext::describe)
}

/// Milliseconds since `t`.
pub fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// `p` relative to the crate's folder where it lies inside it, so the bundled weights read
/// as `weights/...` in reports.
pub fn display_path(p: &Path) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    p.strip_prefix(root).unwrap_or(p).display().to_string()
}
