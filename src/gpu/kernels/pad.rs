//! The weightless elementwise kernels, one output element per invocation: `shaders/pad.wgsl`
//! (constant, reflect and edge padding), `shaders/depth_to_space.wgsl` and
//! `shaders/binary.wgsl` (arithmetic of two tensors).

use crate::gpu::shader::{Binding, STORAGE, hand_written};

crate::uniform_params! {
    /// The uniform of `shaders/pad.wgsl`.
    pub struct PadParams {
        in_h: u32,
        in_w: u32,
        c0: u32,
        c1: u32,
        total: u32,
        out_w: u32,
        pad_top: u32,
        pad_left: u32,
    }
}

hand_written! {
    /// `shaders/pad.wgsl`.
    pub static KERNEL = "pad": [STORAGE] + "pad.wgsl", Binding::reads(2), PadParams;
}

crate::uniform_params! {
    /// The uniform of `shaders/depth_to_space.wgsl`.
    pub struct DepthToSpaceParams {
        c_out: u32,
        out_w: u32,
        block: u32,
        total: u32,
    }
}

hand_written! {
    /// `shaders/depth_to_space.wgsl`.
    pub static DEPTH_TO_SPACE = "depth_to_space": [STORAGE] + "depth_to_space.wgsl", Binding::reads(1), DepthToSpaceParams;
}

crate::uniform_params! {
    /// The uniform of `shaders/binary.wgsl`.
    pub struct BinaryParams {
        c: u32,
        w: u32,
        total: u32,
        a_y: u32,
        a_x: u32,
        a_c: u32,
        b_y: u32,
        b_x: u32,
        b_c: u32,
        _pad0: u32,
        _pad1: u32,
        _pad2: u32,
    }
}

hand_written! {
    /// `shaders/binary.wgsl`: elementwise arithmetic, either input broadcast along its size-1 axes.
    pub static BINARY = "binary": [STORAGE] + "binary.wgsl", Binding::reads(2), BinaryParams;
}
