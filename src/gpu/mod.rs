//! Everything that touches wgpu: adapter selection, shader sources, one driver per WGSL
//! kernel, and the executor that turns a [`crate::graph::Graph`] into one command buffer.

pub mod context;
pub mod executor;
pub mod kernels;
pub mod profiler;
pub mod roofline;
pub mod shader;

pub use context::GpuContext;
pub use executor::{GpuGraph, GpuOptions};
