//! The roofline microbenchmarks' kernels: FMA throughput (`shaders/roofline_fma.wgsl`) and
//! streaming bandwidth (`shaders/roofline_copy.wgsl`), measured by [`crate::gpu::roofline`].

use crate::gpu::shader::{Binding, Kernel, Source, UniformParams};
use crate::wgsl;

crate::uniform_params! {
    /// The uniform of `shaders/roofline_copy.wgsl`.
    pub struct CopyParams {
        count: u32,
        _pad0: u32,
        _pad1: u32,
        _pad2: u32,
    }
}

/// `shaders/roofline_fma.wgsl`.
pub static FMA: Kernel = Kernel {
    name: "roofline_fma",
    parts: &[],
    source: Source::File(wgsl!("roofline_fma.wgsl")),
    bindings: &[Binding::ReadWrite],
    params: None,
    subgroups: false,
};

/// `shaders/roofline_copy.wgsl`.
pub static COPY: Kernel = Kernel {
    name: "roofline_copy",
    parts: &[],
    source: Source::File(wgsl!("roofline_copy.wgsl")),
    bindings: &[Binding::Uniform, Binding::Read, Binding::ReadWrite],
    params: Some(CopyParams::LAYOUT),
    subgroups: false,
};

/// The roofline kernels.
pub static KERNELS: [&Kernel; 2] = [&FMA, &COPY];
