//! wgdepth: monocular depth networks (PyDNet mobile v2, FastDepth) on any GPU through wgpu,
//! with hand-written WGSL kernels and a CPU reference for every op.
//!
//! Load once, then run frame after frame; every GPU resource is made by `GpuGraph::new`:
//!
//! ```no_run
//! use wgdepth::gpu::{GpuContext, GpuGraph};
//! use wgdepth::models::{self, LoadRequest, pydnet};
//!
//! # fn main() -> wgdepth::Result<()> {
//! let req = LoadRequest { arch: Some(pydnet::ARCH), ..Default::default() };
//! let model = models::load(&req)?; // bundled weights; set `weights` for a checkpoint
//! let ctx = GpuContext::new(None)?; // or Some("llvmpipe"), like --adapter
//! let gpu = GpuGraph::new(&ctx, &model.graph)?;
//! let input = wgdepth::image_io::load_input("photo.png".as_ref(), model.config.size)?;
//! for _frame in 0..100 {
//!     let depth = gpu.run(&input.tensor)?; // h x w x 1, larger = nearer for PyDNet
//!     assert_eq!(depth.c, 1);
//! }
//! # Ok(())
//! # }
//! ```

#![warn(missing_docs)]

pub mod bench;
pub mod bokeh;
pub mod choice;
pub mod colormap;
pub mod error;
pub mod eval;
pub mod folders;
pub mod fuzzing;
pub mod gpu;
pub mod graph;
pub mod image_io;
pub mod import;
pub mod models;
pub mod npy;
pub mod occlusion;
pub mod ops;
pub mod output;
pub mod rng;
pub mod scale;
pub mod sense;
pub mod stream;
pub mod synth;
pub mod tensor;
#[cfg(target_arch = "wasm32")]
pub mod web;
pub mod weights;

pub use error::{Error, Result};
pub use tensor::{Shape, Size, Tensor};
