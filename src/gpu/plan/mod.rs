//! Kernel plans: which kernel runs each layer. One pure function per op family decides it
//! from the op, its shapes, the adapter's capabilities ([`Caps`]) and the options
//! ([`GpuOptions`]): [`plan`] -> [`Plan`]. There is no wgpu here, so every choice is
//! unit-tested without a GPU; the drivers only launch what a plan says, and the reports count
//! the plans of the dispatches made.
//!
//! The rules were measured on lavapipe (the only adapter this project has had): the kernels
//! for CPU adapters (px tiles, Winograd, px depthwise, vec4 resizes and transposed convs) run
//! where the adapter is a CPU, the generic kernels everywhere else. See `docs/design.md` for
//! the number behind each rule.

mod conv;
mod depthwise;
mod resample;

pub use conv::{ConvDims, ConvPlan, px_fit, px_variant, winograd_fit, winograd_variant};
pub use depthwise::DepthwisePlan;
pub use resample::TransposedPlan;

use crate::error::{Error, Result};
use crate::gpu::kernels::{conv as conv_kernels, conv_px, image, resize};
use crate::gpu::shader::{Kernel, Precision};
use crate::ops::Op;
use crate::tensor::Shape;

/// What the plan knows of an adapter.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Caps {
    /// A CPU adapter (lavapipe, SwiftShader), where every storage load is a loop over the
    /// SIMD lanes.
    pub cpu: bool,
    /// The subgroup size where the device has subgroup operations and the adapter's
    /// subgroups always have that one size (kernels can be specialised to it).
    pub fixed_subgroup: Option<u32>,
    /// Whether the device stores f16 (`SHADER_F16`).
    pub f16: bool,
    /// The adapter, for messages ("name (backend, driver)").
    pub adapter: String,
}

crate::named_enum! {
    /// How conv2d.wgsl loads its weights.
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
    /// Subgroup loads on CPU adapters with a fixed subgroup size the subgroup kernel
    /// supports; per-invocation loads everywhere else.
    pub fn choose(caps: &Caps) -> Self {
        match caps.fixed_subgroup {
            Some(s) if caps.cpu && Self::supports(s) => ConvWeightLoads::Subgroup,
            _ => ConvWeightLoads::PerInvocation,
        }
    }

    /// True when the subgroup variant works with subgroups of `size` (a row of 16 floats must
    /// fit in 4 loads, and subgroups must tile the workgroup).
    pub fn supports(size: u32) -> bool {
        conv_kernels::subgroup_loads_support(size)
    }
}

crate::named_enum! {
    /// Which kernel runs a 1x1 conv.
    pub enum PointwiseVariant {
        /// `shaders/pointwise_conv.wgsl`: shared-memory tiled matrix product (GPUs).
        Tiled = "tiled",
        /// The conv kernels specialised to 1x1 (the px tiles on CPU adapters, else
        /// `conv2d.wgsl`): no shared memory or barriers. About 3x faster than `Tiled` on CPU
        /// adapters (lavapipe), where barriers are expensive, and better for narrow outputs
        /// on any adapter, where a 64-wide tile would mostly idle.
        Direct = "direct",
    }
}

impl PointwiseVariant {
    /// Direct on CPU adapters and for fewer than 32 outputs, else tiled.
    pub fn choose(caps: &Caps, cout: usize) -> Self {
        if caps.cpu || cout < 32 {
            PointwiseVariant::Direct
        } else {
            PointwiseVariant::Tiled
        }
    }
}

crate::named_enum! {
    /// Which family of kernels runs a 3x3 conv (and a 1x1 conv on the direct path), a
    /// depthwise conv, a resize and a transposed conv.
    pub enum ConvKernel {
        /// `conv2d.wgsl`, one pixel and up to 16 channels per invocation; `depthwise_conv.wgsl`,
        /// `resize.wgsl` and `transposed_conv.wgsl`, one element per invocation (any adapter).
        Generic = "generic",
        /// The kernels for CPU adapters, built around loads per FMA: the px conv tiles (by
        /// layer width and outputs), their weights broadcast where the adapter has 8-lane
        /// subgroups, else the plain twins, and Winograd where it measured faster; the px
        /// depthwise rows; vec4 resizes and transposed convs. The last three need channels in
        /// multiples of 4.
        Px4 = "px4",
        /// The px4 kernels with the plain px convs (each lane loads its own weights, no
        /// subgroup operations) on any adapter: what CPU adapters without 8-lane subgroups
        /// (the browser's SwiftShader) run, forced here for tests and comparisons.
        Px4Plain = "px4-plain",
    }
}

crate::named_enum! {
    /// What a graph is loaded for: a hint for the kernel choices, not a forcing knob.
    #[derive(Default)]
    pub enum Workload {
        /// Frame after frame (bench, stream, folders): the kernels fastest per frame.
        #[default]
        Frames = "frames",
        /// One image: no Winograd unless forced, as its large kernel takes longer to compile
        /// on llvmpipe (PyDNet 640x384: load 0.7 -> 3.2 s, about 35 s more where Mesa's shader
        /// cache lacks it) than it saves in a frame (377-395 -> 222-250 ms): `run` on one
        /// pydnet-v1 image totals 1.31-1.37 s without, 3.82-3.83 s with (cache warm). And
        /// fewer px tiles for the 3x3 layers, each a kernel to compile (see `conv::preferred_tile`).
        OneImage = "one-image",
    }
}

/// Kernel choices that are normally made from the adapter, forced (for tests, benchmarks and
/// comparisons), the storage precision, and the workload hint.
#[derive(Clone, Copy, Debug, Default)]
pub struct GpuOptions {
    /// Run every 1x1 conv with this kernel instead of choosing per adapter and layer.
    pub pointwise: Option<PointwiseVariant>,
    /// Load conv weights this way instead of choosing per adapter.
    pub conv_weights: Option<ConvWeightLoads>,
    /// Run the convs, depthwise convs, resizes and transposed convs with the kernels of this
    /// family where they fit, instead of choosing per adapter.
    pub conv_kernel: Option<ConvKernel>,
    /// Run the px convs on this tile wherever it has a variant for the layer's kernel size
    /// and stride, instead of choosing per layer (for comparing tiles).
    pub conv_tile: Option<conv_px::Tile>,
    /// Run the 3x3 stride-1 px convs that fit it as Winograd F(4x4,3x3) everywhere (`true`)
    /// or nowhere (`false`) instead of choosing per layer.
    pub winograd: Option<bool>,
    /// Run the px depthwise convs with this many pixels per invocation (8 or 16) instead of
    /// choosing per layer.
    pub depthwise_pixels: Option<usize>,
    /// How activations, weights and biases are stored (f16 needs the adapter's SHADER_F16
    /// and covers the network ops).
    pub precision: Precision,
    /// What the graph will run, so kernel choices can weigh compile time against frame time.
    pub workload: Workload,
}

/// A layer as the plan sees it: its input and output shapes, and whether the executor placed
/// a concat's two inputs side by side, so that one binding covers both.
#[derive(Clone, Copy, Debug)]
pub struct Layer<'a> {
    /// The input shapes, in order.
    pub inputs: &'a [Shape],
    /// The output shape.
    pub output: Shape,
    /// A two-input layer whose inputs lie side by side in one buffer, within the adapter's
    /// binding size.
    pub adjacent: bool,
}

impl Layer<'_> {
    /// The channels of the first and second input (0 where there is one).
    pub fn channels(&self) -> (usize, usize) {
        (self.inputs[0].c, self.inputs.get(1).map_or(0, |s| s.c))
    }
}

/// The kernel (and its specialisation) that runs one layer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Plan {
    /// A dense conv, or a 1x1 conv on the direct path or tiled.
    Conv(ConvPlan),
    /// A depthwise conv.
    Depthwise(DepthwisePlan),
    /// A resize, on vec4 loads or one element per invocation.
    Resize {
        /// vec4 loads and stores (channels in multiples of 4, CPU adapters).
        vec4: bool,
    },
    /// A transposed conv.
    TransposedConv(TransposedPlan),
    /// An op that has one kernel (the applications' image ops).
    Single(&'static Kernel),
}

impl Plan {
    /// The kernel the plan launches.
    pub fn kernel(&self) -> &'static Kernel {
        match *self {
            Plan::Conv(c) => c.kernel(),
            Plan::Depthwise(d) => d.kernel(),
            Plan::Resize { vec4: true } => &resize::VEC4,
            Plan::Resize { vec4: false } => &resize::SCALAR,
            Plan::TransposedConv(t) => t.kernel(),
            Plan::Single(k) => k,
        }
    }
}

/// The adapter policy the options leave: what every family's rule starts from.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Policy {
    /// The generic conv's subgroup size for cooperative weight loads, `None` per invocation.
    pub conv_subgroup: Option<u32>,
    /// The px conv family: `Some(true)` broadcast weights (8-lane subgroups), `Some(false)`
    /// the plain twins, `None` none (8-lane subgroups whose weight loads were forced per
    /// invocation: the generic conv, as before the twins).
    pub px: Option<bool>,
    /// Whether the kernels for CPU adapters are wanted: forced by
    /// [`GpuOptions::conv_kernel`], else on CPU adapters.
    pub cpu_kernels: bool,
}

impl Policy {
    /// The policy of `opts` on `caps`; fails where a forced choice cannot run there.
    pub fn new(caps: &Caps, opts: &GpuOptions) -> Result<Self> {
        if opts.precision == Precision::F16 && !caps.f16 {
            return Err(Error::argument(
                "--precision",
                format!(
                    "--precision f16 needs SHADER_F16, which {} does not offer",
                    caps.adapter
                ),
            ));
        }
        let loads = opts.conv_weights.unwrap_or(ConvWeightLoads::choose(caps));
        let conv_subgroup = match (loads, caps.fixed_subgroup) {
            (ConvWeightLoads::PerInvocation, _) => None,
            (ConvWeightLoads::Subgroup, Some(s)) if ConvWeightLoads::supports(s) => Some(s),
            (ConvWeightLoads::Subgroup, _) => {
                return Err(Error::Gpu(format!(
                    "{} has no fixed subgroup size of 4 to 64 for subgroup weight loads",
                    caps.adapter
                )));
            }
        };
        let lanes = Some(conv_px::LANES);
        let px = match opts.conv_kernel {
            Some(ConvKernel::Px4Plain) => Some(false),
            _ if conv_subgroup == lanes => Some(true),
            _ if caps.fixed_subgroup == lanes => None,
            _ => Some(false),
        };
        let cpu_kernels = match opts.conv_kernel {
            Some(c) => c != ConvKernel::Generic,
            None => caps.cpu,
        };
        Ok(Policy {
            conv_subgroup,
            px,
            cpu_kernels,
        })
    }

    /// True when the px convs that run broadcast their weights by subgroups.
    pub fn px_subgroups(&self) -> bool {
        self.px == Some(true)
    }
}

/// Checks that `opts` can run on `caps` (f16 storage, forced subgroup loads), before any
/// layer is planned.
pub fn check(caps: &Caps, opts: &GpuOptions) -> Result<()> {
    Policy::new(caps, opts).map(|_| ())
}

/// The plan of `op` over `layer` on `caps` with `opts` (which [`check`] accepted).
pub fn plan(op: &Op, layer: &Layer, caps: &Caps, opts: &GpuOptions) -> Plan {
    let policy = Policy::new(caps, opts).expect("options were checked before planning");
    match op {
        Op::Conv2d(c) => Plan::Conv(conv::plan(ConvDims::of(c), layer, &policy, opts)),
        Op::Pointwise(p) => Plan::Conv(conv::plan_pointwise(p, layer, caps, &policy, opts)),
        Op::Depthwise(d) => Plan::Depthwise(depthwise::plan(d, layer, &policy, opts)),
        Op::Resize(_) => Plan::Resize {
            vec4: resample::resize_vec4(layer, &policy),
        },
        Op::TransposedConv(t) => Plan::TransposedConv(resample::transposed(t, &policy)),
        Op::Pool(_) => Plan::Single(&crate::gpu::kernels::pool::KERNEL),
        Op::Pad(_) => Plan::Single(&crate::gpu::kernels::pad::KERNEL),
        Op::Binary(_) => Plan::Single(&crate::gpu::kernels::pad::BINARY),
        Op::DepthToSpace(_) => Plan::Single(&crate::gpu::kernels::pad::DEPTH_TO_SPACE),
        Op::Resample(_) => Plan::Single(&crate::gpu::kernels::resize::RESAMPLE),
        Op::Blur1d(_) => Plan::Single(&image::BLUR),
        Op::Range(_) => Plan::Single(&image::RANGE),
        Op::FocusMask(_) => Plan::Single(&image::FOCUS_MASK),
        Op::Blend(_) => Plan::Single(&image::BLEND),
        Op::Occlude(_) => Plan::Single(&image::OCCLUDE),
    }
}

/// Which kernel variants a graph runs, for reports: counted from its dispatches' plans
/// (each with its op's label), and the conv weight loads of the policy.
pub fn summary<'a>(
    plans: impl IntoIterator<Item = (&'a str, Plan)>,
    caps: &Caps,
    opts: &GpuOptions,
) -> String {
    let loads = match Policy::new(caps, opts).ok().and_then(|p| p.conv_subgroup) {
        Some(s) => format!("Subgroup ({s} lanes)"),
        None => "PerInvocation".to_string(),
    };
    let (mut px, mut winograd, mut depthwise, mut resizes, mut transposed) = (0, 0, 0, 0, 0);
    let (mut tiled, mut direct) = (0, 0);
    for (op, plan) in plans {
        match plan {
            Plan::Conv(c) => {
                px += matches!(c, ConvPlan::Px(_) | ConvPlan::Winograd(_)) as usize;
                winograd += matches!(c, ConvPlan::Winograd(_)) as usize;
                tiled += matches!(c, ConvPlan::Tiled) as usize;
                direct += (op == "pointwise" && c != ConvPlan::Tiled) as usize;
            }
            Plan::Depthwise(d) => depthwise += matches!(d, DepthwisePlan::Px(_)) as usize,
            Plan::Resize { vec4 } => resizes += vec4 as usize,
            Plan::TransposedConv(t) => transposed += (t != TransposedPlan::Scalar) as usize,
            Plan::Single(_) => {}
        }
    }
    format!(
        "conv2d weight loads {loads}, {px} convs on Px4 ({winograd} as Winograd), {depthwise} depthwise on Px4, {resizes} resizes and {transposed} transposed convs on vec4, 1x1 convs {tiled} Tiled / {direct} Direct"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(super) fn lavapipe() -> Caps {
        Caps {
            cpu: true,
            fixed_subgroup: Some(8),
            f16: true,
            adapter: "llvmpipe (test)".into(),
        }
    }

    fn gpu() -> Caps {
        Caps {
            cpu: false,
            fixed_subgroup: None,
            f16: false,
            adapter: "a GPU (test)".into(),
        }
    }

    #[test]
    fn cpu_adapters_with_8_lanes_broadcast_and_gpus_run_the_generic_kernels() {
        let opts = GpuOptions::default();
        let p = Policy::new(&lavapipe(), &opts).unwrap();
        assert_eq!(
            (p.conv_subgroup, p.px, p.cpu_kernels),
            (Some(8), Some(true), true)
        );
        let p = Policy::new(&gpu(), &opts).unwrap();
        assert_eq!(
            (p.conv_subgroup, p.px, p.cpu_kernels),
            (None, Some(false), false)
        );
        // Weight loads forced per invocation on 8 lanes: no px convs (the generic conv).
        let forced = GpuOptions {
            conv_weights: Some(ConvWeightLoads::PerInvocation),
            ..opts
        };
        assert_eq!(Policy::new(&lavapipe(), &forced).unwrap().px, None);
        let plain = GpuOptions {
            conv_kernel: Some(ConvKernel::Px4Plain),
            ..opts
        };
        assert_eq!(Policy::new(&gpu(), &plain).unwrap().px, Some(false));
        assert!(Policy::new(&gpu(), &plain).unwrap().cpu_kernels);
    }

    #[test]
    fn forced_choices_the_adapter_lacks_are_errors() {
        let f16 = GpuOptions {
            precision: Precision::F16,
            ..Default::default()
        };
        let e = check(&gpu(), &f16).unwrap_err().to_string();
        assert!(
            e.contains("needs SHADER_F16, which a GPU (test) does not offer"),
            "{e}"
        );
        let sg = GpuOptions {
            conv_weights: Some(ConvWeightLoads::Subgroup),
            ..Default::default()
        };
        let e = check(&gpu(), &sg).unwrap_err().to_string();
        assert!(e.contains("no fixed subgroup size"), "{e}");
        assert!(check(&lavapipe(), &f16).is_ok());
    }
}
