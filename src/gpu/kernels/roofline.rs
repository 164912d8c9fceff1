//! The roofline microbenchmarks' kernels: FMA throughput (`shaders/roofline_fma.wgsl`) and
//! streaming bandwidth (`shaders/roofline_copy.wgsl`), measured by [`crate::gpu::roofline`].

use crate::gpu::shader::{Binding, Kernel, hand_written};

crate::uniform_params! {
    /// The uniform of `shaders/roofline_copy.wgsl`.
    pub struct CopyParams {
        count: u32,
        _pad0: u32,
        _pad1: u32,
        _pad2: u32,
    }
}

hand_written! {
    /// `shaders/roofline_fma.wgsl`.
    pub static FMA = "roofline_fma": [] + "roofline_fma.wgsl", &[Binding::ReadWrite], NoParams;
}

hand_written! {
    /// `shaders/roofline_copy.wgsl`.
    pub static COPY = "roofline_copy": [] + "roofline_copy.wgsl", Binding::reads(1), CopyParams;
}

/// The roofline kernels.
pub static KERNELS: [&Kernel; 2] = [&FMA, &COPY];
