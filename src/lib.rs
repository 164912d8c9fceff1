//! wgdepth: monocular depth networks (PyDNet mobile v2, FastDepth) on any GPU through wgpu,
//! with hand-written WGSL kernels and a CPU reference for every op.

#![warn(missing_docs)]

pub mod bench;
pub mod colormap;
pub mod error;
pub mod gpu;
pub mod graph;
pub mod image_io;
pub mod models;
pub mod npy;
pub mod ops;
pub mod reference;
pub mod rng;
pub mod synth;
pub mod tensor;
pub mod weights;

pub use error::{Error, Result};
pub use tensor::Tensor;
