//! Drivers of the image kernels: `shaders/blur.wgsl`, `range.wgsl`, `focus_mask.wgsl`,
//! `blend.wgsl`.

use super::{Bind, Dispatch, KernelFactory, NodeIo};
use crate::error::Result;
use crate::gpu::shader::{Binding, Kernel, UniformParams};
use crate::models::Larger;
use crate::ops::{Axis, Blur1d, FocusMask, Occlude, Range};
use crate::wgsl;

crate::uniform_params! {
    /// Mirrors `Params` in `shaders/blur.wgsl`.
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
    /// Mirrors `Params` in `shaders/range.wgsl`.
    pub struct RangeParams {
        n: u32,
        _pad0: u32,
        _pad1: u32,
        _pad2: u32,
    }
}

crate::uniform_params! {
    /// Mirrors `Params` in `shaders/focus_mask.wgsl`.
    pub struct FocusMaskParams {
        n: u32,
        focus: f32,
        feather: f32,
        _pad: u32,
    }
}

crate::uniform_params! {
    /// Mirrors `Params` in `shaders/blend.wgsl`.
    pub struct BlendParams {
        total: u32,
        c: u32,
        _pad0: u32,
        _pad1: u32,
    }
}

/// `shaders/blur.wgsl`.
pub static BLUR: Kernel = Kernel {
    name: "blur",
    parts: &[wgsl!("blur.wgsl")],
    bindings: &[
        Binding::Uniform,
        Binding::Read,
        Binding::Read,
        Binding::ReadWrite,
    ],
    params: Some(BlurParams::LAYOUT),
    subgroups: false,
};

/// `shaders/range.wgsl`.
pub static RANGE: Kernel = Kernel {
    name: "range",
    parts: &[wgsl!("range.wgsl")],
    bindings: &[Binding::Uniform, Binding::Read, Binding::ReadWrite],
    params: Some(RangeParams::LAYOUT),
    subgroups: false,
};

/// `shaders/focus_mask.wgsl`.
pub static FOCUS_MASK: Kernel = Kernel {
    name: "focus_mask",
    parts: &[wgsl!("focus_mask.wgsl")],
    bindings: &[
        Binding::Uniform,
        Binding::Read,
        Binding::Read,
        Binding::ReadWrite,
    ],
    params: Some(FocusMaskParams::LAYOUT),
    subgroups: false,
};

/// `shaders/blend.wgsl`.
pub static BLEND: Kernel = Kernel {
    name: "blend",
    parts: &[wgsl!("blend.wgsl")],
    bindings: &[
        Binding::Uniform,
        Binding::Read,
        Binding::Read,
        Binding::Read,
        Binding::ReadWrite,
    ],
    params: Some(BlendParams::LAYOUT),
    subgroups: false,
};

/// The `SENSE` constant of the range and focus-mask shaders: how a map shows near as high.
fn farther(larger: Larger) -> (&'static str, f64) {
    let code = match larger {
        Larger::Nearer => 0,
        Larger::Farther => 1,
        Larger::NegatedNearer => 2,
    };
    ("SENSE", code as f64)
}

/// One blur pass: one invocation per output element.
pub fn build_blur(f: &mut KernelFactory, io: NodeIo, p: &Blur1d) -> Result<Dispatch> {
    let s = io.output.shape;
    let params = BlurParams {
        h: s.h as u32,
        w: s.w as u32,
        c: s.c as u32,
        total: s.len() as u32,
        taps: p.weights.len() as u32,
        _pad0: 0,
        _pad1: 0,
        _pad2: 0,
    };
    let axis = match p.axis {
        Axis::X => 0.0,
        Axis::Y => 1.0,
    };
    let binds = [
        Bind::Params(&params),
        io.inputs[0].bind(),
        Bind::Data(&p.weights),
        io.output.bind(),
    ];
    let workgroups = f.fold(io.layer, s.len().div_ceil(64))?;
    Ok(f.launch(io.layer, &BLUR, &[("AXIS", axis)], &binds, workgroups))
}

/// The range of a map: one workgroup.
pub fn build_range(f: &mut KernelFactory, io: NodeIo, p: &Range) -> Result<Dispatch> {
    let params = RangeParams {
        n: io.inputs[0].shape.len() as u32,
        _pad0: 0,
        _pad1: 0,
        _pad2: 0,
    };
    let binds = [Bind::Params(&params), io.inputs[0].bind(), io.output.bind()];
    Ok(f.launch(io.layer, &RANGE, &[farther(p.larger)], &binds, [1, 1, 1]))
}

/// The focus mask: one invocation per pixel.
pub fn build_focus_mask(f: &mut KernelFactory, io: NodeIo, p: &FocusMask) -> Result<Dispatch> {
    let n = io.output.shape.len();
    let params = FocusMaskParams {
        n: n as u32,
        focus: p.focus,
        feather: p.feather,
        _pad: 0,
    };
    let binds = [
        Bind::Params(&params),
        io.inputs[0].bind(),
        io.inputs[1].bind(),
        io.output.bind(),
    ];
    let workgroups = f.fold(io.layer, n.div_ceil(64))?;
    Ok(f.launch(
        io.layer,
        &FOCUS_MASK,
        &[farther(p.larger)],
        &binds,
        workgroups,
    ))
}

/// The blend: one invocation per output element.
pub fn build_blend(f: &mut KernelFactory, io: NodeIo) -> Result<Dispatch> {
    let s = io.output.shape;
    let params = BlendParams {
        total: s.len() as u32,
        c: s.c as u32,
        _pad0: 0,
        _pad1: 0,
    };
    let binds = [
        Bind::Params(&params),
        io.inputs[0].bind(),
        io.inputs[1].bind(),
        io.inputs[2].bind(),
        io.output.bind(),
    ];
    let workgroups = f.fold(io.layer, s.len().div_ceil(64))?;
    Ok(f.launch(io.layer, &BLEND, &[], &binds, workgroups))
}

crate::uniform_params! {
    /// Mirrors `Params` in `shaders/occlude.wgsl`.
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

/// `shaders/occlude.wgsl`.
pub static OCCLUDE: Kernel = Kernel {
    name: "occlude",
    parts: &[wgsl!("occlude.wgsl")],
    bindings: &[
        Binding::Uniform,
        Binding::Read,
        Binding::Read,
        Binding::Read,
        Binding::ReadWrite,
    ],
    params: Some(OccludeParams::LAYOUT),
    subgroups: false,
};

/// The occlusion composite: one invocation per output element.
pub fn build_occlude(f: &mut KernelFactory, io: NodeIo, p: &Occlude) -> Result<Dispatch> {
    let (s, sprite) = (io.output.shape, io.inputs[1].shape);
    let params = OccludeParams {
        h: s.h as u32,
        w: s.w as u32,
        sh: sprite.h as u32,
        sw: sprite.w as u32,
        x0: p.origin.0,
        y0: p.origin.1,
        depth: p.depth,
        total: s.len() as u32,
    };
    let binds = [
        Bind::Params(&params),
        io.inputs[0].bind(),
        io.inputs[1].bind(),
        io.inputs[2].bind(),
        io.output.bind(),
    ];
    let workgroups = f.fold(io.layer, s.len().div_ceil(64))?;
    Ok(f.launch(io.layer, &OCCLUDE, &[], &binds, workgroups))
}
