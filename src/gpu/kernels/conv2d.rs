//! Driver of `shaders/conv2d.wgsl`.

use super::{Bind, Dispatch, KernelFactory, TensorRef};
use crate::error::Result;
use crate::gpu::shader::{Binding, EPILOGUE, Kernel, STORAGE, UniformParams};
use crate::ops::Conv2d;
use crate::wgsl;

crate::uniform_params! {
    /// Mirrors `Params` in `shaders/conv2d.wgsl`.
    pub struct Conv2dParams {
        in_h: u32,
        in_w: u32,
        c0: u32,
        c1: u32,
        out_h: u32,
        out_w: u32,
        cout: u32,
        groups4: u32,
        pad_top: u32,
        pad_left: u32,
        pix_per_row: u32,
        /// Where the second input starts, in vec4s from the first's binding, for kernels
        /// that read both through that one binding (`ConvLaunch::one_binding`); 0 otherwise.
        in1_offset: u32,
    }
}

/// The conv kernels' bindings: params, both inputs, weights, biases, the output.
/// The WGSL of [`Conv2dParams`] for the generated conv kernels (px and Winograd); each
/// kernel's `params` layout is checked against it.
pub(super) const PARAMS_WGSL: &str = "struct Params {\n    in_h: u32,\n    in_w: u32,\n    c0: u32,\n    c1: u32,\n    out_h: u32,\n    out_w: u32,\n    cout: u32,\n    groups4: u32,\n    pad_top: u32,\n    pad_left: u32,\n    pix_per_row: u32,\n    in1_offset: u32,\n}\n";

pub(super) const BINDINGS: &[Binding] = &[
    Binding::Uniform,
    Binding::Read,
    Binding::Read,
    Binding::Read,
    Binding::Read,
    Binding::ReadWrite,
];

/// `shaders/conv2d.wgsl` with per-invocation weight loads.
pub static KERNEL: Kernel = Kernel {
    name: "conv2d",
    parts: &[
        STORAGE,
        EPILOGUE,
        wgsl!("conv2d_weights.wgsl"),
        wgsl!("conv2d.wgsl"),
    ],
    bindings: BINDINGS,
    params: Some(Conv2dParams::LAYOUT),
    subgroups: false,
};

/// `shaders/conv2d.wgsl` with subgroup-cooperative weight loads (needs subgroups).
pub static KERNEL_SUBGROUP: Kernel = Kernel {
    name: "conv2d_subgroup",
    parts: &[
        STORAGE,
        EPILOGUE,
        wgsl!("conv2d_weights_subgroup.wgsl"),
        wgsl!("conv2d.wgsl"),
    ],
    bindings: BINDINGS,
    params: Some(Conv2dParams::LAYOUT),
    subgroups: true,
};

pub(super) const WORKGROUP: usize = 64;
/// Most vec4 accumulators per invocation (the shader's array size).
const MAX_COB: usize = 4;

crate::named_enum! {
    /// How conv2d.wgsl loads its weights.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum ConvWeightLoads {
        /// `conv2d_weights.wgsl`: every invocation loads what it uses (GPUs broadcast these
        /// same-address loads from cache).
        PerInvocation = "per-invocation",
        /// `conv2d_weights_subgroup.wgsl`: a subgroup loads each weight row once and shares it
        /// by shuffles. For CPU adapters whose storage loads cost a loop over SIMD lanes
        /// whatever the address (Mesa 22 lavapipe: about 5x faster 1x1 convs).
        Subgroup = "subgroup",
    }
}

impl ConvWeightLoads {
    /// Subgroup loads on CPU adapters with a fixed subgroup size of 4 to 64 that divides the
    /// 64-invocation workgroup; per-invocation loads everywhere else.
    pub fn choose(device_type: wgpu::DeviceType, fixed_subgroup_size: Option<u32>) -> Self {
        match fixed_subgroup_size {
            Some(s) if device_type == wgpu::DeviceType::Cpu && Self::supports(s) => {
                ConvWeightLoads::Subgroup
            }
            _ => ConvWeightLoads::PerInvocation,
        }
    }

    /// True when the subgroup variant works with subgroups of `size` (a row of 16 floats must
    /// fit in 4 loads, and subgroups must tile the workgroup).
    pub fn supports(size: u32) -> bool {
        (4..=64).contains(&size) && (WORKGROUP as u32).is_multiple_of(size)
    }
}

/// Builds the dispatch of a dense conv over `inputs` (one, or two read as a channel concat).
pub fn build(
    f: &mut KernelFactory,
    name: &str,
    p: &Conv2d,
    inputs: &[TensorRef],
    out: TensorRef,
) -> Result<Dispatch> {
    let channels = (inputs[0].shape.c, inputs.get(1).map_or(0, |t| t.shape.c));
    if f.conv_px4(p, channels) {
        return super::conv2d_px4::build(f, name, p, inputs, out);
    }
    // Up to 16 output channels per invocation; fewer for narrow layers so little is wasted.
    let cob = p.cout.div_ceil(4).min(MAX_COB);
    let blocks = p.cout.div_ceil(4 * cob);
    let groups4 = blocks * cob;
    let cout4 = groups4 * 4;
    // Pad cout with zero weights so the shader loads whole vec4 blocks.
    let mut w = vec![0.0f32; p.kh * p.kw * p.cin * cout4];
    for (row, src) in w
        .chunks_exact_mut(cout4)
        .zip(p.weights.chunks_exact(p.cout))
    {
        row[..p.cout].copy_from_slice(src);
    }
    let mut b = vec![0.0f32; cout4];
    b[..p.cout].copy_from_slice(&p.bias);

    let npix = out.shape.h * out.shape.w;
    let [x, _, z] = f.fold(name, npix.div_ceil(WORKGROUP))?;
    let (c0, c1) = (inputs[0].shape.c, inputs.get(1).map_or(0, |t| t.shape.c));
    let vec4_in = c0.is_multiple_of(4) && c1.is_multiple_of(4);
    let mut constants = vec![
        ("KH", p.kh as f64),
        ("KW", p.kw as f64),
        ("STRIDE", p.stride as f64),
        ("COB", cob as f64),
        ("VEC4_IN", vec4_in as u8 as f64),
    ];
    constants.extend(p.act.constants());
    let kernel = match f.conv_subgroup() {
        Some(size) => {
            constants.push(("SG_SIZE", size as f64));
            constants.push(("NPARTS", (4 * cob).div_ceil(size as usize) as f64));
            &KERNEL_SUBGROUP
        }
        None => &KERNEL,
    };
    // z folds pixels past the per-dimension limit; y walks blocks of 4 * COB channels.
    let launch = ConvLaunch {
        kernel,
        constants: &constants,
        weights: &w,
        bias: &b,
        groups4,
        workgroups: [x, blocks as u32, z],
        one_binding: None,
    };
    Ok(launch_conv(f, name, p, (inputs, out), launch))
}

/// What differs between the conv kernels' launches (all read [`Conv2dParams`] and bind
/// params, both inputs, weights, biases and the output).
pub(super) struct ConvLaunch<'a> {
    /// The kernel.
    pub kernel: &'static Kernel,
    /// Its override constants.
    pub constants: &'a [(&'a str, f64)],
    /// Weights in the kernel's layout.
    pub weights: &'a [f32],
    /// Biases padded to the kernel's channel blocks.
    pub bias: &'a [f32],
    /// Padded output channels / 4.
    pub groups4: usize,
    /// Workgroups; x times the 64-invocation workgroup is a dispatch row's invocations.
    pub workgroups: [u32; 3],
    /// The second input's start, in vec4s from the first's, where the kernel reads a concat
    /// through the first input's binding, extended over both (see
    /// [`KernelFactory::one_binding`]).
    pub one_binding: Option<u32>,
}

/// Launches a conv kernel over `inputs` (one, or two read as a channel concat).
pub(super) fn launch_conv(
    f: &mut KernelFactory,
    name: &str,
    p: &Conv2d,
    (inputs, out): (&[TensorRef], TensorRef),
    l: ConvLaunch,
) -> Dispatch {
    let (in0, in1) = (inputs[0], inputs.get(1).copied());
    let win = p.window(in0.shape.h, in0.shape.w);
    let params = Conv2dParams {
        in_h: in0.shape.h as u32,
        in_w: in0.shape.w as u32,
        c0: in0.shape.c as u32,
        c1: in1.map_or(0, |t| t.shape.c as u32),
        out_h: out.shape.h as u32,
        out_w: out.shape.w as u32,
        cout: p.cout as u32,
        groups4: l.groups4 as u32,
        pad_top: win.pad_top as u32,
        pad_left: win.pad_left as u32,
        pix_per_row: l.workgroups[0] * WORKGROUP as u32,
        in1_offset: l.one_binding.unwrap_or(0),
    };
    let (first, second) = match (l.one_binding, in1) {
        (Some(_), Some(b)) => (
            Bind::Range(in0.buffer, in0.offset, b.offset + b.size - in0.offset),
            Bind::Absent,
        ),
        _ => (in0.bind(), in1.map_or(Bind::Absent, |t| t.bind())),
    };
    let binds = [
        Bind::Params(&params),
        first,
        second,
        Bind::Data(l.weights),
        Bind::Data(l.bias),
        out.bind(),
    ];
    f.launch(name, l.kernel, l.constants, &binds, l.workgroups)
}
