//! The GPU side: adapter selection ([`context`]), the kernel catalogue ([`kernels`], no wgpu:
//! every WGSL kernel, hand-written or generated, as data), the kernel plans ([`plan`], no
//! wgpu: which kernel runs each layer), the drivers that launch a plan ([`drivers`]), and the
//! executor that turns a [`crate::graph::Graph`] into one command buffer ([`executor`]).
//! Dependencies run one way: `shader` <- `kernels` <- `plan` <- `drivers` <- `executor`.

pub mod compile;
pub mod context;
pub mod drivers;
pub mod dump;
pub mod errors;
pub mod executor;
pub mod kernels;
pub mod launch;
mod pipelines;
pub mod plan;
pub mod profiler;
pub mod roofline;
pub mod shader;

pub use context::GpuContext;
pub use executor::{GpuGraph, Pipeline};
pub use plan::{ConvKernel, ConvWeightLoads, GpuOptions, PointwiseVariant, Workload};
pub use shader::Precision;

use crate::error::{Error, Result};

/// Every kernel of the engine: those the ops' drivers may launch, and the roofline
/// microbenchmarks'. What the tests validate, mirror-check and dump.
pub fn all_kernels() -> Vec<&'static shader::Kernel> {
    let mut v = drivers::kernels();
    v.extend(kernels::roofline::KERNELS);
    v
}

/// Blocks until every submitted command buffer has finished.
pub fn wait_idle(device: &wgpu::Device) -> Result<()> {
    device
        .poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: None,
        })
        .map(|_| ())
        .map_err(|e| Error::Gpu(format!("waiting for the GPU failed: {e}")))
}

/// Maps a `MAP_READ` buffer after the submitted work that fills it, and copies out its first
/// `len` elements. `what` names the buffer in errors. With `index`, it waits only for that
/// submission (and those before it), so later submissions keep running: how frames stay in
/// flight; with `None`, for all of them. Async for the browser, where the mapping completes
/// only once control returns to its event loop; native callers block on it (the poll waits,
/// and the mapping is done when awaited).
pub async fn read_buffer_async<T: bytemuck::Pod>(
    device: &wgpu::Device,
    buffer: &wgpu::Buffer,
    len: usize,
    what: &str,
    index: Option<wgpu::SubmissionIndex>,
) -> Result<Vec<T>> {
    let slice = buffer.slice(..);
    let (tx, rx) = futures_channel::oneshot::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    // Native: blocks until the work is done. The web backend has nothing to poll.
    device
        .poll(wgpu::PollType::Wait {
            submission_index: index,
            timeout: None,
        })
        .map_err(|e| Error::Gpu(format!("waiting for the GPU failed: {e}")))?;
    rx.await
        .map_err(|_| Error::Gpu(format!("{what} was never mapped")))?
        .map_err(|e| Error::Gpu(format!("mapping {what} failed: {e}")))?;
    let data = {
        let view = slice
            .get_mapped_range()
            .map_err(|e| Error::Gpu(format!("reading {what} failed: {e}")))?;
        bytemuck::cast_slice(&view[..len * std::mem::size_of::<T>()]).to_vec()
    };
    buffer.unmap();
    Ok(data)
}
