//! The kernel catalogue: every WGSL kernel of the engine as data ([`crate::gpu::shader::Kernel`]):
//! its source (a file under `shaders/` or a generator), its bindings, its `Params`, and for
//! the generated families the list of variants and the weight layout each reads. Nothing here
//! knows wgpu or the ops: which kernel runs a layer is decided in [`crate::gpu::plan`], and
//! [`crate::gpu::drivers`] launches it.

pub mod conv;
pub mod conv_px;
pub mod depthwise;
pub mod depthwise_px;
mod emit;
pub mod image;
pub mod pad;
pub mod pointwise;
pub mod pool;
pub mod resize;
pub mod roofline;
pub mod transposed_conv;
pub mod winograd;
