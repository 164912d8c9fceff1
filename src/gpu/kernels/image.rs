//! The image kernels of the applications (depth-aware blur, AR occlusion):
//! `shaders/blur.wgsl`, `range.wgsl`, `focus_mask.wgsl`, `blend.wgsl`, `occlude.wgsl`.

use crate::gpu::shader::{Binding, hand_written};

crate::uniform_params! {
    /// The uniform of `shaders/blur.wgsl`.
    pub struct BlurParams {
        h: u32,
        w: u32,
        c: u32,
        total: u32,
        taps: u32,
        _pad0: u32,
        _pad1: u32,
        _pad2: u32,
    }
}

crate::uniform_params! {
    /// The uniform of `shaders/range.wgsl`.
    pub struct RangeParams {
        n: u32,
        _pad0: u32,
        _pad1: u32,
        _pad2: u32,
    }
}

crate::uniform_params! {
    /// The uniform of `shaders/focus_mask.wgsl`.
    pub struct FocusMaskParams {
        n: u32,
        focus: f32,
        feather: f32,
        _pad: u32,
    }
}

crate::uniform_params! {
    /// The uniform of `shaders/blend.wgsl`.
    pub struct BlendParams {
        total: u32,
        c: u32,
        _pad0: u32,
        _pad1: u32,
    }
}

crate::uniform_params! {
    /// The uniform of `shaders/occlude.wgsl`.
    pub struct OccludeParams {
        h: u32,
        w: u32,
        sh: u32,
        sw: u32,
        x0: i32,
        y0: i32,
        depth: f32,
        total: u32,
    }
}

hand_written! {
    /// `shaders/blur.wgsl`: one separable Gaussian pass (its input and taps).
    pub static BLUR = "blur": [] + "blur.wgsl", Binding::reads(2), BlurParams;
}

hand_written! {
    /// `shaders/range.wgsl`: a map's range, in one workgroup.
    pub static RANGE = "range": [] + "range.wgsl", Binding::reads(1), RangeParams;
}

hand_written! {
    /// `shaders/focus_mask.wgsl`: how far each pixel is from the focal plane (map and range).
    pub static FOCUS_MASK = "focus_mask": [] + "focus_mask.wgsl", Binding::reads(2), FocusMaskParams;
}

hand_written! {
    /// `shaders/blend.wgsl`: sharp and blurred photos mixed by the mask.
    pub static BLEND = "blend": [] + "blend.wgsl", Binding::reads(3), BlendParams;
}

hand_written! {
    /// `shaders/occlude.wgsl`: a sprite composited behind nearer pixels.
    pub static OCCLUDE = "occlude": [] + "occlude.wgsl", Binding::reads(3), OccludeParams;
}
