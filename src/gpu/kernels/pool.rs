//! `shaders/pool.wgsl`: max and average pooling, one output element per invocation.

use crate::gpu::shader::{Binding, STORAGE, hand_written};

crate::uniform_params! {
    /// The uniform of `shaders/pool.wgsl`.
    pub struct PoolParams {
        in_h: u32,
        in_w: u32,
        c: u32,
        total: u32,
        out_h: u32,
        out_w: u32,
        kh: u32,
        kw: u32,
        sy: u32,
        sx: u32,
        dy: u32,
        dx: u32,
        pad_top: u32,
        pad_left: u32,
        pad_bottom: u32,
        pad_right: u32,
    }
}

hand_written! {
    /// `shaders/pool.wgsl`.
    pub static KERNEL = "pool": [STORAGE] + "pool.wgsl", Binding::reads(1), PoolParams;
}
