//! The image kernels of the applications (depth-aware blur, AR occlusion):
//! `shaders/blur.wgsl`, `range.wgsl`, `focus_mask.wgsl`, `blend.wgsl`, `occlude.wgsl`.

use crate::gpu::shader::{Binding, Kernel, Source, UniformParams};
use crate::wgsl;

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

/// Params, two inputs, the output.
const TWO_INPUTS: &[Binding] = &[
    Binding::Uniform,
    Binding::Read,
    Binding::Read,
    Binding::ReadWrite,
];

/// Params, three inputs, the output.
const THREE_INPUTS: &[Binding] = &[
    Binding::Uniform,
    Binding::Read,
    Binding::Read,
    Binding::Read,
    Binding::ReadWrite,
];

/// `shaders/blur.wgsl`: one separable Gaussian pass (its input and taps).
pub static BLUR: Kernel = Kernel {
    name: "blur",
    parts: &[],
    source: Source::File(wgsl!("blur.wgsl")),
    bindings: TWO_INPUTS,
    params: Some(BlurParams::LAYOUT),
    subgroups: false,
};

/// `shaders/range.wgsl`: a map's range, in one workgroup.
pub static RANGE: Kernel = Kernel {
    name: "range",
    parts: &[],
    source: Source::File(wgsl!("range.wgsl")),
    bindings: &[Binding::Uniform, Binding::Read, Binding::ReadWrite],
    params: Some(RangeParams::LAYOUT),
    subgroups: false,
};

/// `shaders/focus_mask.wgsl`: how far each pixel is from the focal plane (map and range).
pub static FOCUS_MASK: Kernel = Kernel {
    name: "focus_mask",
    parts: &[],
    source: Source::File(wgsl!("focus_mask.wgsl")),
    bindings: TWO_INPUTS,
    params: Some(FocusMaskParams::LAYOUT),
    subgroups: false,
};

/// `shaders/blend.wgsl`: sharp and blurred photos mixed by the mask.
pub static BLEND: Kernel = Kernel {
    name: "blend",
    parts: &[],
    source: Source::File(wgsl!("blend.wgsl")),
    bindings: THREE_INPUTS,
    params: Some(BlendParams::LAYOUT),
    subgroups: false,
};

/// `shaders/occlude.wgsl`: a sprite composited behind nearer pixels.
pub static OCCLUDE: Kernel = Kernel {
    name: "occlude",
    parts: &[],
    source: Source::File(wgsl!("occlude.wgsl")),
    bindings: THREE_INPUTS,
    params: Some(OccludeParams::LAYOUT),
    subgroups: false,
};
