//! `shaders/pad.wgsl`: constant, reflect and edge padding, one output element per invocation.

use crate::gpu::shader::{Binding, STORAGE, hand_written};

crate::uniform_params! {
    /// The uniform of `shaders/pad.wgsl`.
    pub struct PadParams {
        in_h: u32,
        in_w: u32,
        c: u32,
        total: u32,
        out_w: u32,
        pad_top: u32,
        pad_left: u32,
        _pad: u32,
    }
}

hand_written! {
    /// `shaders/pad.wgsl`.
    pub static KERNEL = "pad": [STORAGE] + "pad.wgsl", Binding::reads(1), PadParams;
}
