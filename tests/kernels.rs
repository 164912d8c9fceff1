//! Every GPU kernel against its CPU reference, element by element, over a spread of shapes:
//! odd and even sizes, stride 2 on both, channel counts not divisible by 4, single channels,
//! both concat inputs, every activation. Graphs of one node (or two, to feed a concat).

mod common;

use common::{gpu_matches_cpu, gpu_matches_cpu_with, random_tensor};
use wgdepth::gpu::ConvWeightLoads;
use wgdepth::gpu::GpuOptions;
use wgdepth::gpu::PointwiseVariant;
use wgdepth::graph::Graph;
use wgdepth::ops::{Activation, Depthwise, Padding, ResizeMode};
use wgdepth::rng::Rng;
use wgdepth::{Shape, Size};

/// f32 accumulation in a different order: relative 1e-4 plus absolute 1e-5 (values are O(1)).
const RTOL: f32 = 1e-4;
const ATOL: f32 = 1e-5;

/// Conv weight-loading variants to test: all this adapter runs (none without a GPU).
fn conv_weight_variants_or_default() -> Vec<ConvWeightLoads> {
    common::gpu().map_or(vec![], common::conv_weight_variants)
}

#[test]
fn cpu_adapters_with_fixed_subgroups_choose_subgroup_weight_loads() {
    let Some(ctx) = common::gpu() else { return };
    let chosen = ConvWeightLoads::choose(&ctx.caps());
    if ctx.info.device_type == wgpu::DeviceType::Cpu
        && ctx
            .fixed_subgroup_size()
            .is_some_and(ConvWeightLoads::supports)
    {
        // lavapipe in CI: the default path of every network test is the subgroup one.
        assert_eq!(chosen, ConvWeightLoads::Subgroup, "{}", ctx.describe());
    } else {
        assert_eq!(chosen, ConvWeightLoads::PerInvocation, "{}", ctx.describe());
    }
}

const ACTS: [Activation; 11] = [
    Activation::None,
    Activation::Relu,
    Activation::Relu6,
    Activation::LeakyRelu(0.2),
    Activation::Sigmoid,
    Activation::ScaledSigmoid(0.3),
    Activation::Elu(1.0),
    Activation::Tanh,
    Activation::HardSwish,
    Activation::HardSigmoid(1.0 / 6.0),
    Activation::Softplus,
];

/// The activation of case `i` of a generated family (the px convs, the px depthwise): each of
/// the networks' six ([`ACTS`] up to the scaled sigmoid) once, then LeakyReLU(0.2), which
/// changes every negative output. Each activation is an override constant, so each (variant,
/// activation) pair the cases reach is a pipeline and, with Mesa's cache empty, a compile of
/// 0.3-3.5 s on llvmpipe; the activations are one shared function (`epilogue.wgsl`), which the
/// generic kernels' cases run at every one (the ONNX ones after the first six among them).
fn generated_case_act(i: usize) -> Activation {
    ACTS[..6]
        .get(i)
        .copied()
        .unwrap_or(Activation::LeakyRelu(0.2))
}

#[test]
fn conv2d_matches_reference() {
    let mut rng = Rng::new(1);
    // (h, w, cin, cout, k, stride, padding)
    let cases = [
        (8, 8, 3, 16, 3, 2, Padding::Same),
        (7, 9, 3, 5, 3, 2, Padding::Same),
        (9, 7, 1, 1, 3, 1, Padding::Same),
        (6, 10, 5, 7, 2, 1, Padding::Same),
        (5, 5, 8, 8, 2, 1, Padding::Same),
        (12, 10, 6, 3, 3, 1, Padding::Same),
        (11, 13, 3, 32, 3, 2, Padding::Explicit(1)),
        (10, 10, 4, 6, 3, 2, Padding::Explicit(1)),
        (9, 9, 2, 9, 5, 1, Padding::Explicit(2)),
        (6, 7, 13, 1, 1, 1, Padding::Explicit(0)),
        (9, 7, 8, 12, 3, 2, Padding::Same),
        (7, 8, 16, 20, 3, 2, Padding::Explicit(1)),
    ];
    for (i, &(h, w, cin, cout, k, s, pad)) in cases.iter().enumerate() {
        let act = ACTS[i % ACTS.len()];
        let mut g = Graph::new(Shape { h, w, c: cin });
        let wts = rng.vec(k * k * cin * cout, 0.5);
        let bias = rng.vec(cout, 0.5);
        g.conv2d(
            "conv",
            &[Graph::INPUT],
            (k, k, cout),
            s,
            pad,
            wts,
            bias,
            act,
        )
        .unwrap();
        let x = random_tensor(&mut rng, h, w, cin);
        for loads in conv_weight_variants_or_default() {
            // The adapter's choice of 3x3 kernel, and the generic one forced.
            for conv_kernel in [None, Some(wgdepth::gpu::ConvKernel::Generic)] {
                let what = format!(
                    "conv2d case {i} {h}x{w}x{cin}->{cout} k{k} s{s} {pad:?} {act:?} {loads:?} {conv_kernel:?}"
                );
                let opts = GpuOptions {
                    conv_weights: Some(loads),
                    conv_kernel,
                    ..Default::default()
                };
                gpu_matches_cpu_with(&what, &g, &x, RTOL, ATOL, opts);
            }
        }
    }
}

#[test]
fn conv2d_reads_a_concat_of_two_inputs() {
    let mut rng = Rng::new(2);
    // (h, w, c_first, c_second, cout): the second input comes from a node, the first is the
    // graph input; channel counts with and without the vec4 load path (both multiples of 4).
    for (i, &(h, w, ca, cb, cout)) in [
        (8, 6, 5, 8, 9),
        (5, 7, 3, 1, 4),
        (4, 4, 16, 3, 1),
        (6, 5, 8, 8, 5),
    ]
    .iter()
    .enumerate()
    {
        for act in [Activation::LeakyRelu(0.2), Activation::None] {
            let g = input_concat_case(&mut rng, (h, w, ca, cb), cout, act);
            let x = random_tensor(&mut rng, h, w, ca);
            for loads in conv_weight_variants_or_default() {
                for conv_kernel in [None, Some(wgdepth::gpu::ConvKernel::Generic)] {
                    let what = format!(
                        "concat case {i} {ca}+{cb}->{cout} {act:?} {loads:?} {conv_kernel:?}"
                    );
                    let opts = GpuOptions {
                        conv_weights: Some(loads),
                        conv_kernel,
                        ..Default::default()
                    };
                    gpu_matches_cpu_with(&what, &g, &x, RTOL, ATOL, opts);
                }
            }
        }
    }
}

/// A 3x3 conv of `cout` outputs over the concat of an h x w input of `ca` channels (the graph
/// input itself, which the GPU executor cannot place beside another tensor) and `cb` channels
/// made from it by a 1x1 conv, with random weights.
fn input_concat_case(
    rng: &mut Rng,
    (h, w, ca, cb): (usize, usize, usize, usize),
    cout: usize,
    act: Activation,
) -> Graph {
    let mut g = Graph::new(Shape { h, w, c: ca });
    let b = g
        .conv2d(
            "make_b",
            &[Graph::INPUT],
            (1, 1, cb),
            1,
            Padding::Same,
            rng.vec(ca * cb, 0.5),
            rng.vec(cb, 0.1),
            Activation::None,
        )
        .unwrap();
    g.conv2d(
        "concat",
        &[Graph::INPUT, b],
        (3, 3, cout),
        1,
        Padding::Same,
        rng.vec(9 * (ca + cb) * cout, 0.5),
        rng.vec(cout, 0.5),
        act,
    )
    .unwrap();
    g
}

/// One depthwise conv of random weights over an `h x w x c` random input: (h, w, c, kernel,
/// stride, padding).
fn depthwise_case(
    rng: &mut Rng,
    (h, w, c, k, s, p): (usize, usize, usize, usize, usize, usize),
    act: Activation,
) -> (Graph, wgdepth::Tensor) {
    let mut g = Graph::new(Shape { h, w, c });
    let op = Depthwise {
        kh: k,
        kw: k,
        stride: s,
        padding: Padding::Explicit(p),
        c,
        weights: rng.vec(k * k * c, 0.5),
        bias: rng.vec(c, 0.5),
        act,
    };
    g.add("dw", op, &[Graph::INPUT]).unwrap();
    let x = random_tensor(rng, h, w, c);
    (g, x)
}

#[test]
fn depthwise_matches_reference() {
    let mut rng = Rng::new(3);
    // (h, w, c, k, stride, pad)
    let cases = [
        (8, 8, 32, 3, 1, 1),
        (8, 8, 7, 3, 2, 1),
        (9, 7, 5, 3, 2, 1),
        (7, 7, 1, 3, 1, 1),
        (6, 9, 13, 5, 1, 2),
        (5, 5, 64, 5, 1, 2),
        (3, 4, 3, 5, 2, 2),
        (9, 11, 6, 3, 2, 1),
        (4, 13, 1, 5, 1, 2),
    ];
    for (i, &(h, w, c, k, s, p)) in cases.iter().enumerate() {
        let act = ACTS[i % ACTS.len()];
        let (g, x) = depthwise_case(&mut rng, (h, w, c, k, s, p), act);
        gpu_matches_cpu(
            &format!("depthwise case {i} {h}x{w}x{c} k{k} s{s} {act:?}"),
            &g,
            &x,
            RTOL,
            ATOL,
        );
    }
}

#[test]
fn pointwise_matches_reference() {
    let mut rng = Rng::new(4);
    // (h, w, cin, cout): tile edges in all three GEMM dimensions, 1 channel each way.
    let cases = [
        (8, 8, 32, 64),
        (7, 9, 13, 70),
        (1, 1, 1, 1),
        (5, 3, 1, 17),
        (9, 11, 64, 1),
        (16, 16, 100, 33),
        (3, 7, 129, 65),
        (5, 7, 12, 8),
        (3, 9, 4, 17),
    ];
    for (i, &(h, w, cin, cout)) in cases.iter().enumerate() {
        let act = ACTS[i % ACTS.len()];
        let mut g = Graph::new(Shape { h, w, c: cin });
        let scale = 1.0 / (cin as f32).sqrt();
        g.pointwise(
            "pw",
            Graph::INPUT,
            cout,
            rng.vec(cin * cout, scale),
            rng.vec(cout, 0.5),
            act,
        )
        .unwrap();
        let x = random_tensor(&mut rng, h, w, cin);
        // Both kernels, whatever this adapter would choose.
        for variant in [PointwiseVariant::Tiled, PointwiseVariant::Direct] {
            let what = format!("pointwise {variant:?} case {i} {h}x{w} {cin}->{cout} {act:?}");
            for loads in conv_weight_variants_or_default() {
                // Direct 1x1 convs run on the px kernels where they fit (lavapipe), or
                // the generic one when forced.
                for conv_kernel in [None, Some(wgdepth::gpu::ConvKernel::Generic)] {
                    let opts = GpuOptions {
                        pointwise: Some(variant),
                        conv_weights: Some(loads),
                        conv_kernel,
                        ..Default::default()
                    };
                    let what = format!("{what} {loads:?} {conv_kernel:?}");
                    gpu_matches_cpu_with(&what, &g, &x, RTOL, ATOL, opts);
                }
            }
        }
    }
}

/// Both kernel families, forced: the generic kernels and the CPU-adapter ones (px convs,
/// px depthwise, vec4 resizes).
const KERNEL_FAMILIES: [wgdepth::gpu::ConvKernel; 2] = [
    wgdepth::gpu::ConvKernel::Generic,
    wgdepth::gpu::ConvKernel::Px4,
];

#[test]
fn resize_matches_reference() {
    let mut rng = Rng::new(5);
    // (h, w, c, out_h, out_w): exact x2, the PyDNet head's odd ratios, downscaling, 1 channel,
    // vec4 channel counts (both kernel families: vec4 loads where c is a multiple of 4).
    let cases = [
        (3, 5, 8, 6, 10),
        (6, 10, 1, 12, 20),
        (5, 4, 3, 12, 9),
        (8, 8, 2, 3, 5),
        (1, 1, 1, 4, 4),
        (7, 3, 12, 13, 7),
        (2, 9, 4, 1, 4),
    ];
    for &(h, w, c, oh, ow) in &cases {
        for mode in [
            ResizeMode::TfLegacy,
            ResizeMode::HalfPixel,
            ResizeMode::Nearest,
            ResizeMode::AlignCorners,
        ] {
            let mut g = Graph::new(Shape { h, w, c });
            g.resize("resize", Graph::INPUT, mode, Size::new(ow, oh), None)
                .unwrap();
            let x = random_tensor(&mut rng, h, w, c);
            if let Some(ctx) = common::gpu() {
                let opts = GpuOptions {
                    conv_kernel: Some(wgdepth::gpu::ConvKernel::Px4),
                    ..Default::default()
                };
                let v = wgdepth::gpu::GpuGraph::with_options(ctx, &g, opts)
                    .unwrap()
                    .variants()
                    .to_string();
                assert_eq!(v.contains(", 1 resizes and"), c % 4 == 0, "{v}");
            }
            for kernel in KERNEL_FAMILIES {
                gpu_matches_cpu_with(
                    &format!("resize {h}x{w}x{c} -> {oh}x{ow} {mode:?} {kernel:?}"),
                    &g,
                    &x,
                    RTOL,
                    ATOL,
                    GpuOptions {
                        conv_kernel: Some(kernel),
                        ..Default::default()
                    },
                );
            }
        }
    }
}

#[test]
fn resize_with_fused_skip_add_matches_reference() {
    let mut rng = Rng::new(6);
    for &(h, w, c) in &[(4, 6, 8), (3, 5, 5), (2, 2, 1), (3, 3, 4)] {
        for mode in [ResizeMode::HalfPixel, ResizeMode::Nearest] {
            // The skip comes from a stride-1 depthwise over a 2x-upsampled copy of the input.
            let mut g = Graph::new(Shape { h, w, c });
            let big = g
                .resize(
                    "big",
                    Graph::INPUT,
                    ResizeMode::Nearest,
                    Size::new(2 * w, 2 * h),
                    None,
                )
                .unwrap();
            let op = Depthwise {
                kh: 3,
                kw: 3,
                stride: 1,
                padding: Padding::Explicit(1),
                c,
                weights: rng.vec(9 * c, 0.5),
                bias: rng.vec(c, 0.1),
                act: Activation::None,
            };
            let skip = g.add("skip", op, &[big]).unwrap();
            g.resize(
                "up_add",
                Graph::INPUT,
                mode,
                Size::new(2 * w, 2 * h),
                Some(skip),
            )
            .unwrap();
            let x = random_tensor(&mut rng, h, w, c);
            for kernel in KERNEL_FAMILIES {
                gpu_matches_cpu_with(
                    &format!("resize+skip {h}x{w}x{c} {mode:?} {kernel:?}"),
                    &g,
                    &x,
                    RTOL,
                    ATOL,
                    GpuOptions {
                        conv_kernel: Some(kernel),
                        ..Default::default()
                    },
                );
            }
            gpu_matches_cpu(
                &format!("resize+skip {h}x{w}x{c} {mode:?}"),
                &g,
                &x,
                RTOL,
                ATOL,
            );
        }
    }
}

#[test]
fn transposed_conv_matches_reference() {
    use wgdepth::gpu::{ConvKernel, GpuGraph};
    use wgdepth::ops::TransposedConv;
    let Some(ctx) = common::gpu() else { return };
    let mut rng = Rng::new(8);
    // (h, w, cin, cout, k, stride, padding): PyDNet v1's 2x2/2 upsampler on odd and even
    // sizes, overlapping windows (k > stride), channels not divisible by 4, 1 channel; and
    // channels in multiples of 4 (the vec4 kernel) with overlap, stride 1 and explicit padding.
    let cases = [
        (7, 10, 8, 8, 2, 2, Padding::Same),
        (4, 5, 3, 5, 2, 2, Padding::Same),
        (5, 3, 1, 1, 2, 2, Padding::Same),
        (6, 7, 5, 3, 3, 2, Padding::Same),
        (3, 4, 2, 7, 4, 2, Padding::Same),
        (5, 5, 4, 6, 3, 1, Padding::Same),
        (4, 6, 6, 2, 3, 2, Padding::Explicit(1)),
        (3, 3, 1, 13, 5, 3, Padding::Explicit(2)),
        (6, 7, 4, 12, 3, 2, Padding::Same),
        (5, 4, 12, 4, 4, 2, Padding::Explicit(1)),
        (3, 5, 8, 4, 3, 1, Padding::Same),
        (5, 3, 16, 4, 3, 3, Padding::Explicit(1)),
        (4, 5, 8, 12, 1, 1, Padding::Same),
        (3, 3, 24, 8, 2, 2, Padding::Explicit(1)),
    ];
    let eight_lanes = ctx.fixed_subgroup_size() == Some(8);
    for (i, &(h, w, cin, cout, k, stride, padding)) in cases.iter().enumerate() {
        let act = ACTS[i % ACTS.len()];
        let mut g = Graph::new(Shape { h, w, c: cin });
        let op = TransposedConv {
            kh: k,
            kw: k,
            stride: (stride, stride),
            padding: padding.into(),
            cin,
            cout,
            weights: rng.vec(k * k * cin * cout, 0.5),
            bias: rng.vec(cout, 0.5),
            act,
        };
        g.add("up", op, &[Graph::INPUT]).unwrap();
        let x = random_tensor(&mut rng, h, w, cin);
        // Forced as on CPU adapters: the broadcast kernel where the kernel equals the stride,
        // the input channels are a multiple of 8 and the subgroups 8 lanes, else the vec4
        // kernel where the channels allow it; the per-element one everywhere.
        let vec4 = cin % 4 == 0 && cout % 4 == 0;
        let bcast = vec4 && k == stride && cin % 8 == 0;
        for (family, want) in [
            (
                ConvKernel::Px4,
                if bcast && eight_lanes {
                    "transposed_conv_bcast"
                } else if vec4 {
                    "transposed_conv_vec4"
                } else {
                    "transposed_conv"
                },
            ),
            (
                ConvKernel::Px4Plain,
                if vec4 {
                    "transposed_conv_vec4"
                } else {
                    "transposed_conv"
                },
            ),
            (ConvKernel::Generic, "transposed_conv"),
        ] {
            let opts = GpuOptions {
                conv_kernel: Some(family),
                ..Default::default()
            };
            let shader = GpuGraph::with_options(ctx, &g, opts).unwrap().dispatches()[0].kernel;
            assert_eq!(shader, want, "case {i} {family:?}");
            let what = format!(
                "transposed conv case {i} {h}x{w}x{cin}->{cout} k{k} s{stride} {padding:?} {act:?} on {shader}"
            );
            gpu_matches_cpu_with(&what, &g, &x, RTOL, ATOL, opts);
        }
    }
}

/// A `k x k` conv of `cout` outputs over an h x w input of `ca` channels, or, where `cb > 0`,
/// over a concat of `ca` and `cb` channels made from it by two 1x1 convs (so the GPU executor
/// places them side by side in one buffer, as PyDNet's), with random weights.
fn conv_case(
    rng: &mut Rng,
    (h, w, ca, cb): (usize, usize, usize, usize),
    (k, cout, stride, pad): (usize, usize, usize, Padding),
    act: Activation,
) -> Graph {
    let mut g = Graph::new(Shape { h, w, c: ca });
    let mut inputs = vec![Graph::INPUT];
    if cb > 0 {
        let mut make = |name, c| {
            g.conv2d(
                name,
                &[Graph::INPUT],
                (1, 1, c),
                1,
                Padding::Same,
                rng.vec(ca * c, 0.5),
                rng.vec(c, 0.1),
                Activation::None,
            )
            .unwrap()
        };
        inputs = vec![make("make_a", ca), make("make_b", cb)];
    }
    let cin = ca + cb;
    g.conv2d(
        "conv",
        &inputs,
        (k, k, cout),
        stride,
        pad,
        rng.vec(k * k * cin * cout, 0.5),
        rng.vec(cout, 0.5),
        act,
    )
    .unwrap();
    g
}

// (k, h, w, c_first, c_second, cout, stride, padding): widths that are not multiples of
// the tiles' pixels, odd and even sizes at stride 2, a concat, couts that are not
// multiples of the blocks (tails), 4 input channels; and shapes that pick every tile
// (see plan::px_variant and px_fit): 3x3 on widths that 16, 10, 8 or 4 pixels fit best
// (5x32 at stride 2 for more than 16 outputs that fill its blocks well),
// 5 to 8 outputs for 8x8, up to 4 for 32x4 (and 8x8 where 32x4 has no variant), 2x2
// stride 1 SAME (0 before, 1 after) for the PyDNets' upsampler convs, 1x1 (8x32 above 16
// outputs, else >= 40 wide for 8x16) for FastDepth's pointwise convs.
/// A px conv case: (k, h, w, c_first, c_second, cout, stride, padding).
type PxCase = (usize, usize, usize, usize, usize, usize, usize, Padding);

const PX_CASES: [PxCase; 47] = [
    (3, 8, 8, 16, 0, 16, 1, Padding::Same),
    (3, 7, 9, 8, 0, 20, 1, Padding::Same),
    (3, 9, 7, 4, 0, 32, 2, Padding::Same),
    (3, 10, 10, 12, 0, 48, 2, Padding::Same),
    (3, 6, 5, 8, 8, 17, 1, Padding::Same),
    (3, 5, 11, 16, 4, 33, 2, Padding::Same),
    (3, 11, 13, 4, 0, 24, 2, Padding::Explicit(1)),
    (3, 3, 3, 8, 0, 16, 1, Padding::Explicit(1)),
    (3, 1, 6, 4, 0, 16, 1, Padding::Same),
    (3, 7, 10, 32, 0, 8, 1, Padding::Same),
    (3, 9, 11, 4, 0, 6, 2, Padding::Same),
    (3, 9, 6, 8, 0, 1, 1, Padding::Same),
    (3, 3, 70, 8, 4, 2, 1, Padding::Same),
    (3, 6, 7, 4, 4, 3, 2, Padding::Explicit(1)),
    (3, 3, 45, 8, 4, 20, 1, Padding::Same),
    (3, 4, 83, 8, 0, 24, 2, Padding::Same),
    (3, 3, 80, 4, 0, 17, 2, Padding::Explicit(1)),
    // 16x16: 47 wide, 5 rows (15 cells), a concat and a cout tail.
    (3, 5, 47, 8, 4, 20, 1, Padding::Same),
    (3, 8, 32, 4, 0, 16, 1, Padding::Explicit(1)),
    // 10x16: 10 and 19 wide at stride 1, outputs 8x10 at stride 2 from odd and even sizes.
    (3, 6, 10, 8, 8, 24, 1, Padding::Same),
    (3, 9, 19, 4, 0, 36, 1, Padding::Explicit(1)),
    (3, 15, 19, 8, 4, 20, 2, Padding::Same),
    (3, 16, 20, 8, 0, 36, 2, Padding::Explicit(1)),
    // 5x32 at stride 2: outputs 7x11 from odd sizes, 6x10 from even ones over a concat
    // with a tail of 28 in the second block.
    (3, 13, 21, 8, 0, 64, 2, Padding::Same),
    (3, 12, 20, 8, 4, 60, 2, Padding::Explicit(1)),
    (2, 12, 20, 8, 0, 8, 1, Padding::Same),
    (2, 7, 9, 4, 0, 16, 1, Padding::Same),
    (2, 5, 6, 8, 4, 20, 1, Padding::Same),
    (2, 3, 41, 8, 0, 16, 1, Padding::Same),
    (1, 2, 47, 12, 4, 24, 1, Padding::Same),
    (1, 5, 7, 8, 0, 20, 1, Padding::Same),
    (1, 5, 9, 8, 4, 5, 1, Padding::Same),
    (1, 4, 37, 8, 0, 1, 1, Padding::Same),
    // 1x1 with vec4 stores (outputs a multiple of 4) and without; 8x32 for more than
    // 16 outputs (a tail of 12 in the second block, a concat), 8x16 and 4x16 for 9-16.
    (1, 6, 9, 4, 4, 8, 1, Padding::Same),
    (1, 3, 41, 8, 4, 16, 1, Padding::Same),
    (1, 5, 7, 8, 0, 12, 1, Padding::Same),
    (1, 4, 11, 8, 4, 44, 1, Padding::Same),
    (1, 3, 45, 8, 0, 18, 1, Padding::Same),
    (1, 7, 6, 4, 0, 13, 1, Padding::Same),
    // Inputs of 3 (the networks' images) and 5 channels, read one float a load.
    (3, 9, 17, 3, 0, 16, 2, Padding::Same),
    (3, 5, 83, 3, 0, 24, 2, Padding::Same),
    (3, 8, 10, 3, 0, 8, 2, Padding::Same),
    (3, 6, 9, 3, 0, 2, 2, Padding::Explicit(1)),
    (3, 6, 11, 5, 0, 20, 2, Padding::Same),
    // The ResNet stem, 7x7 stride 2 pad 3 over the image (broadcast family only): outputs
    // 10x43 from odd sizes (8x16), 6x11 from even ones with a tail of 4 (4x16), 8 outputs
    // SAME (8x8).
    (7, 19, 85, 3, 0, 64, 2, Padding::Explicit(3)),
    (7, 12, 22, 3, 0, 20, 2, Padding::Explicit(3)),
    (7, 9, 13, 3, 0, 8, 2, Padding::Same),
];

#[test]
fn conv2d_px4_matches_reference() {
    use wgdepth::gpu::{ConvKernel, GpuGraph};
    let Some(ctx) = common::gpu() else { return };
    // The plain twins run anywhere; the broadcast ones need 8-lane subgroups.
    let families: &[ConvKernel] = if ctx.fixed_subgroup_size() == Some(8) {
        &[ConvKernel::Px4, ConvKernel::Px4Plain]
    } else {
        eprintln!(
            "{}: no 8-lane subgroups, only the plain px convs run here",
            ctx.describe()
        );
        &[ConvKernel::Px4Plain]
    };
    let mut rng = Rng::new(9);
    let cases: Vec<_> = PX_CASES
        .iter()
        .map(|&(k, h, w, ca, cb, cout, s, pad)| (k, (h, w, ca, cb, cout, s, pad)))
        .collect();
    let mut ran = std::collections::BTreeSet::new();
    for (i, &(k, (h, w, ca, cb, cout, stride, pad))) in cases.iter().enumerate() {
        let act = generated_case_act(i);
        let g = conv_case(&mut rng, (h, w, ca, cb), (k, cout, stride, pad), act);
        let x = random_tensor(&mut rng, h, w, ca);
        for &family in families {
            // The plain twins read at most 10 input columns a row; 7x7 at stride 2 reads 13
            // for 4 pixels, so those layers run on the generic kernel there.
            if family == ConvKernel::Px4Plain && k == 7 {
                continue;
            }
            let opts = GpuOptions {
                conv_kernel: Some(family),
                // The direct kernels (Winograd has its own test below).
                winograd: Some(false),
                ..Default::default()
            };
            let gpu = GpuGraph::with_options(ctx, &g, opts).unwrap();
            let kernels: Vec<&str> = gpu.dispatches().iter().map(|d| d.kernel).collect();
            let plain = family == ConvKernel::Px4Plain;
            assert!(
                kernels
                    .iter()
                    .all(|k| k.starts_with("conv2d_px") && k.ends_with("_plain") == plain),
                "case {i} did not run on the {family:?} kernels: {kernels:?}"
            );
            ran.extend(kernels);
            let what = format!(
                "px case {i} {family:?} {h}x{w}x{ca}+{cb}->{cout} k{k} s{stride} {pad:?} {act:?}"
            );
            gpu_matches_cpu_with(&what, &g, &x, RTOL, ATOL, opts);
        }
    }
    let broadcast = families.contains(&ConvKernel::Px4);
    for v in wgdepth::gpu::kernels::conv_px::VARIANTS
        .iter()
        .filter(|v| broadcast || !v.subgroups)
    {
        assert!(
            ran.contains(v.kernel.name),
            "no case ran {v:?}; ran {ran:?}"
        );
    }
}

/// Winograd F(4x4,3x3) rounds differently from a direct sum: its transforms scale terms by
/// up to 5 x 5 on the way in and 8 x 8 on the way out, so its error is a few times the direct
/// kernel's (`tests/trained.rs` bounds the networks'); bounded relative to the layer's largest output.
const WINO_RTOL: f32 = 1e-4;
const WINO_ATOL_OF_MAX: f32 = 2e-5;

/// The activation of the Winograd cases: the PyDNets' (LeakyReLU 0.2, which changes every
/// negative output), so the networks' tests reuse their pipelines. Each activation is an
/// override constant, so each is a pipeline of its own, and creating
/// `conv2d_winograd_t4c32`'s takes 4 s even with Mesa's shader cache warm (46 s more for its
/// first dispatch where the cache lacks it); the activations themselves are one shared
/// function (`epilogue.wgsl`), which the generic kernels' cases run at every one.
const WINO_ACT: Activation = Activation::LeakyRelu(0.2);

#[test]
fn conv2d_winograd_matches_reference() {
    use wgdepth::gpu::{ConvKernel, GpuGraph};
    let Some(ctx) = common::gpu() else { return };
    if ctx.fixed_subgroup_size() != Some(8) {
        eprintln!(
            "{}: no 8-lane subgroups, Winograd does not run here",
            ctx.describe()
        );
        return;
    }
    let mut rng = Rng::new(23);
    // (h, w, c_first, c_second, cout, padding): maps smaller than a tile, one row, odd sizes,
    // widths that 8 and 16 do not divide, a concat, couts with a tail in the last block of
    // 32 (12, 16, 20, 36: a second block of 4) and one of exactly 32, 8 outputs (the 8-channel
    // variant, on a concat and a map smaller than a tile), 4 input channels, explicit
    // padding; widths up to 45, past one cell of 4 tiles (Winograd forced on).
    let cases = [
        (3, 3, 4, 0, 16, Padding::Same),
        (1, 6, 8, 0, 20, Padding::Same),
        (7, 9, 4, 4, 36, Padding::Same),
        (9, 19, 8, 0, 32, Padding::Explicit(1)),
        (5, 45, 12, 8, 20, Padding::Same),
        (13, 64, 8, 0, 16, Padding::Same),
        (8, 30, 16, 4, 12, Padding::Explicit(1)),
        (11, 37, 8, 4, 8, Padding::Same),
        (2, 5, 4, 0, 8, Padding::Explicit(1)),
    ];
    let mut ran = std::collections::BTreeSet::new();
    for (i, &(h, w, ca, cb, cout, pad)) in cases.iter().enumerate() {
        let act = WINO_ACT;
        let g = conv_case(&mut rng, (h, w, ca, cb), (3, cout, 1, pad), act);
        let x = random_tensor(&mut rng, h, w, ca);
        let opts = GpuOptions {
            conv_kernel: Some(ConvKernel::Px4),
            winograd: Some(true),
            ..Default::default()
        };
        let gpu = GpuGraph::with_options(ctx, &g, opts).unwrap();
        let last = gpu.dispatches().last().unwrap().kernel;
        assert!(
            last.starts_with("conv2d_winograd"),
            "case {i} ran {last}, not Winograd"
        );
        ran.insert(last);
        let want = g.run_cpu(&x).unwrap();
        let atol = WINO_ATOL_OF_MAX * want.data.iter().fold(0f32, |m, v| m.max(v.abs()));
        let what = format!("winograd case {i} {h}x{w}x{ca}+{cb}->{cout} {pad:?} {act:?} on {last}");
        gpu_matches_cpu_with(&what, &g, &x, WINO_RTOL, atol, opts);
    }
    for v in wgdepth::gpu::kernels::winograd::VARIANTS {
        assert!(
            ran.contains(v.kernel.name),
            "no case ran {}; ran {ran:?}",
            v.kernel.name
        );
    }
    // A concat of the graph input, which the executor cannot place beside the other input:
    // the direct kernel runs it, Winograd forced or not.
    let (h, w, ca) = (7, 9, 8);
    let g = input_concat_case(&mut rng, (h, w, ca, 4), 20, Activation::Relu);
    let opts = GpuOptions {
        conv_kernel: Some(ConvKernel::Px4),
        winograd: Some(true),
        ..Default::default()
    };
    let last = GpuGraph::with_options(ctx, &g, opts).unwrap().dispatches()[1].kernel;
    assert!(
        last.starts_with("conv2d_px"),
        "a concat of the graph input ran {last}"
    );
    let x = random_tensor(&mut rng, h, w, ca);
    gpu_matches_cpu_with("concat of the graph input", &g, &x, RTOL, ATOL, opts);
}

#[test]
fn depthwise_px4_matches_reference_on_both_kernels() {
    // The px vec4 depthwise kernels, 8 and 16 pixels x 2 rows (and the generic one, forced,
    // on the same cases):
    // channels in multiples of 4, widths not divisible by 4, stride 2 on odd and even sizes,
    // 3x3 and 5x5, every activation.
    use wgdepth::gpu::{ConvKernel, GpuGraph};
    let Some(ctx) = common::gpu() else { return };
    let mut rng = Rng::new(17);
    // (h, w, c, k, stride, pad)
    let cases = [
        (9, 7, 8, 3, 2, 1),
        (8, 10, 12, 3, 2, 1),
        (7, 9, 4, 5, 1, 2),
        (5, 6, 16, 3, 1, 1),
        (11, 5, 20, 3, 1, 1),
        (6, 13, 8, 5, 1, 2),
        (1, 3, 4, 3, 1, 1),
        // 14 or more wide: the 16-pixel variants.
        (3, 29, 8, 3, 2, 1),
        (2, 30, 4, 3, 2, 1),
        (4, 17, 12, 3, 1, 1),
        (3, 37, 8, 5, 1, 2),
    ];
    let mut ran = std::collections::BTreeSet::new();
    for (i, &(h, w, c, k, s, p)) in cases.iter().enumerate() {
        let act = generated_case_act(i);
        let (g, x) = depthwise_case(&mut rng, (h, w, c, k, s, p), act);
        for kernel in [ConvKernel::Px4, ConvKernel::Generic] {
            let opts = GpuOptions {
                conv_kernel: Some(kernel),
                ..Default::default()
            };
            let gpu = GpuGraph::with_options(ctx, &g, opts).unwrap();
            let on_px4 = !gpu.variants().contains(", 0 depthwise on Px4");
            assert_eq!(on_px4, kernel == ConvKernel::Px4, "{}", gpu.variants());
            ran.extend(gpu.dispatches().iter().map(|d| d.kernel));
            let what = format!("depthwise {kernel:?} case {i} {h}x{w}x{c} k{k} s{s} {act:?}");
            gpu_matches_cpu_with(&what, &g, &x, RTOL, ATOL, opts);
        }
    }
    for v in wgdepth::gpu::kernels::depthwise_px::VARIANTS {
        let (px, rows, k, s, kernel) = (v.pixels, v.rows, v.k, v.stride, v.kernel);
        assert!(
            ran.contains(kernel.name),
            "no case ran {} ({px} pixels x {rows} rows, k{k} s{s}); ran {ran:?}",
            kernel.name
        );
    }
}

#[test]
fn pool_matches_reference() {
    use wgdepth::ops::{Pool, PoolKind};
    let mut rng = Rng::new(26);
    // (h, w, c, kernel, stride, dilation, pads [t, l, b, r], ceil, count_include_pad): odd and
    // even sizes, stride 2 on both, 1 channel and channels not divisible by 4, asymmetric pads,
    // a dilated window, ceil mode with a last window in the padding, a window over everything.
    let cases = [
        (7, 9, 3, (3, 3), (2, 2), (1, 1), [1, 1, 1, 1], false, false),
        (8, 8, 1, (2, 2), (2, 2), (1, 1), [0, 0, 0, 0], false, false),
        (9, 6, 5, (3, 2), (2, 1), (1, 1), [0, 1, 2, 0], true, false),
        (6, 7, 4, (3, 3), (3, 3), (1, 1), [1, 1, 1, 1], true, true),
        (
            10,
            11,
            2,
            (2, 3),
            (1, 2),
            (2, 2),
            [0, 0, 0, 0],
            false,
            false,
        ),
        (
            5,
            13,
            6,
            (5, 13),
            (1, 1),
            (1, 1),
            [0, 0, 0, 0],
            false,
            false,
        ),
    ];
    for (i, &(h, w, c, kernel, stride, dilation, pads, ceil, count_include_pad)) in
        cases.iter().enumerate()
    {
        for kind in [PoolKind::Max, PoolKind::Average] {
            let mut g = Graph::new(Shape { h, w, c });
            let op = Pool {
                kind,
                kernel,
                stride,
                dilation,
                pads,
                ceil,
                count_include_pad,
            };
            g.add("pool", op, &[Graph::INPUT]).unwrap();
            let x = random_tensor(&mut rng, h, w, c);
            gpu_matches_cpu(
                &format!("pool case {i} {kind:?} {h}x{w}x{c}"),
                &g,
                &x,
                RTOL,
                ATOL,
            );
        }
    }
}

#[test]
fn pad_matches_reference() {
    use wgdepth::ops::{Pad, PadMode};
    let mut rng = Rng::new(27);
    // (h, w, c, [top, left, bottom, right]): odd and even sizes, one side only, 1 channel,
    // channels not divisible by 4, pads up to one less than the side (reflect's limit); the
    // last, for the other modes only, pads more than the side (wrap goes round twice).
    let cases = [
        (5, 7, 3, [1, 1, 1, 1]),
        (4, 4, 1, [3, 0, 0, 3]),
        (6, 3, 5, [0, 2, 5, 1]),
        (2, 9, 4, [1, 8, 0, 0]),
        (3, 2, 2, [7, 5, 2, 4]),
    ];
    for (i, &(h, w, c, pads)) in cases.iter().enumerate() {
        for mode in [
            PadMode::Constant(0.0),
            PadMode::Constant(-1.5),
            PadMode::Reflect,
            PadMode::Edge,
            PadMode::Wrap,
        ] {
            if mode == PadMode::Reflect && i == 4 {
                continue;
            }
            let mut g = Graph::new(Shape { h, w, c });
            g.add("pad", Pad { mode, pads }, &[Graph::INPUT]).unwrap();
            let x = random_tensor(&mut rng, h, w, c);
            gpu_matches_cpu(
                &format!("pad case {i} {mode:?} {h}x{w}x{c} {pads:?}"),
                &g,
                &x,
                RTOL,
                ATOL,
            );
        }
    }
}

#[test]
fn resample_matches_reference() {
    use wgdepth::ops::{CoordinateRule as R, Interpolation, Resample, Rounding};
    let mut rng = Rng::new(31);
    // (h, w, c, out_h, out_w, scale_h, scale_w): up and down by whole and fractional factors,
    // to and from one pixel, 1 channel, channels not divisible by 4.
    let cases = [
        (3, 5, 3, 7, 9, 7.0 / 3.0, 1.8),
        (8, 6, 1, 3, 4, 0.4, 0.7),
        (1, 1, 2, 4, 3, 4.0, 3.0),
        (5, 4, 4, 1, 8, 0.25, 2.0),
        (6, 7, 5, 12, 3, 2.0, 0.5),
    ];
    let interps = [
        Interpolation::Linear,
        Interpolation::Nearest(Rounding::RoundPreferFloor),
        Interpolation::Nearest(Rounding::RoundPreferCeil),
        Interpolation::Nearest(Rounding::Floor),
        Interpolation::Nearest(Rounding::Ceil),
    ];
    let rules = [
        R::HalfPixel,
        R::PytorchHalfPixel,
        R::AlignCorners,
        R::Asymmetric,
        R::HalfPixelSymmetric,
    ];
    for &(h, w, c, oh, ow, sh, sw) in &cases {
        for interp in interps {
            for rule in rules {
                let op = Resample::new(rule, interp, Size::new(w, h), Size::new(ow, oh), (sh, sw));
                let mut g = Graph::new(Shape { h, w, c });
                g.add("resample", op, &[Graph::INPUT]).unwrap();
                let x = random_tensor(&mut rng, h, w, c);
                gpu_matches_cpu(
                    &format!("resample {h}x{w}x{c} -> {oh}x{ow} {interp:?} {rule:?}"),
                    &g,
                    &x,
                    RTOL,
                    ATOL,
                );
            }
        }
    }
}

#[test]
fn depth_to_space_matches_reference() {
    use wgdepth::ops::{DepthOrder, DepthToSpace};
    let mut rng = Rng::new(37);
    // (h, w, c, block): odd sizes, block 1 to 3, one output channel, outputs not divisible by 4.
    let cases = [
        (3, 5, 12, 2),
        (4, 4, 4, 2),
        (1, 3, 9, 3),
        (2, 7, 27, 3),
        (5, 2, 3, 1),
    ];
    for &(h, w, c, block) in &cases {
        for order in [DepthOrder::Dcr, DepthOrder::Crd] {
            let mut g = Graph::new(Shape { h, w, c });
            g.add("d2s", DepthToSpace { block, order }, &[Graph::INPUT])
                .unwrap();
            let x = random_tensor(&mut rng, h, w, c);
            gpu_matches_cpu(
                &format!("depth to space {h}x{w}x{c} by {block} {order:?}"),
                &g,
                &x,
                0.0,
                0.0,
            );
        }
    }
}

/// A pad of the channel concat of two tensors read in place: the graph input with a 1x1 conv
/// of it (two buffers), and two 1x1 convs of it (which the executor places in one buffer).
#[test]
fn pad_reads_a_concat_of_two_inputs() {
    use wgdepth::ops::{Pad, PadMode};
    let mut rng = Rng::new(41);
    for (i, &(h, w, ca, cb, pads)) in [(5, 7, 3, 2, [1, 2, 2, 1]), (4, 6, 4, 5, [3, 0, 1, 2])]
        .iter()
        .enumerate()
    {
        for (placed, mode) in [
            (false, PadMode::Reflect),
            (true, PadMode::Edge),
            (true, PadMode::Constant(2.0)),
        ] {
            let mut g = Graph::new(Shape { h, w, c: ca });
            let mut make = |g: &mut Graph, name: &str, c: usize| {
                let (wts, b) = (rng.vec(ca * c, 0.5), rng.vec(c, 0.1));
                g.conv2d(
                    name,
                    &[Graph::INPUT],
                    (1, 1, c),
                    1,
                    Padding::Same,
                    wts,
                    b,
                    Activation::None,
                )
                .unwrap()
            };
            let first = if placed {
                make(&mut g, "make_a", ca)
            } else {
                Graph::INPUT
            };
            let second = make(&mut g, "make_b", cb);
            g.add("pad", Pad { mode, pads }, &[first, second]).unwrap();
            let x = random_tensor(&mut rng, h, w, ca);
            gpu_matches_cpu(
                &format!("pad of a concat, case {i} {ca}+{cb} {mode:?} placed {placed}"),
                &g,
                &x,
                RTOL,
                ATOL,
            );
        }
    }
}

#[test]
fn binary_matches_reference() {
    use wgdepth::ops::{Binary, BinaryKind, Pool, PoolKind};
    let mut rng = Rng::new(43);
    // (h, w, c): odd sizes, 1 channel, channels not divisible by 4. The operands: the input,
    // a 1x1 conv of it (the same shape, through a sigmoid so divisors lie in (0, 1)), and that
    // conv averaged to one pixel, to one row, to one column, or convolved to one channel (a
    // spatial mask), each broadcast against a full tensor on either side, a row against a
    // column on both.
    let pool = |kernel: (usize, usize)| Pool {
        kind: PoolKind::Average,
        kernel,
        stride: kernel,
        dilation: (1, 1),
        pads: [0; 4],
        ceil: false,
        count_include_pad: false,
    };
    for &(h, w, c) in &[(5, 7, 3), (4, 4, 1), (3, 6, 6)] {
        for kind in [
            BinaryKind::Add,
            BinaryKind::Sub,
            BinaryKind::Mul,
            BinaryKind::Div,
        ] {
            for (a, b) in [
                ("input", "full"),
                ("input", "pixel"),
                ("pixel", "full"),
                ("input", "mask"),
                ("mask", "full"),
                ("row", "full"),
                ("full", "column"),
                ("row", "column"),
            ] {
                let mut g = Graph::new(Shape { h, w, c });
                let sigmoid = |g: &mut Graph, name: &str, cout: usize, rng: &mut Rng| {
                    let wts = rng.vec(c * cout, 0.5);
                    g.conv2d(
                        name,
                        &[Graph::INPUT],
                        (1, 1, cout),
                        1,
                        Padding::Same,
                        wts,
                        vec![1.0; cout],
                        Activation::Sigmoid,
                    )
                    .unwrap()
                };
                let full = sigmoid(&mut g, "full", c, &mut rng);
                let operand = |g: &mut Graph, which: &str, rng: &mut Rng| match which {
                    "input" => Graph::INPUT,
                    "full" => full,
                    "pixel" => g.add("pixel", pool((h, w)), &[full]).unwrap(),
                    "row" => g.add("row", pool((h, 1)), &[full]).unwrap(),
                    "column" => g.add("column", pool((1, w)), &[full]).unwrap(),
                    _ => sigmoid(g, "mask", 1, rng),
                };
                let (ta, tb) = (operand(&mut g, a, &mut rng), operand(&mut g, b, &mut rng));
                g.add("binary", Binary { kind }, &[ta, tb]).unwrap();
                let x = random_tensor(&mut rng, h, w, c);
                gpu_matches_cpu(
                    &format!("{kind:?} {h}x{w}x{c}, {a} by {b}"),
                    &g,
                    &x,
                    RTOL,
                    ATOL,
                );
            }
        }
    }
}

/// The reciprocal epilogue (ONNX `Reciprocal`, MonoDepth2's `disp_to_depth`) in the three
/// kernels that take it in MonoDepth2's graph and the lowering's fusions: conv, 1x1 conv, and
/// the 1x1 depthwise affine (one channel, as the depth head). Outside the other activations'
/// shared cases because `1 / x` near 0 amplifies rounding without bound: each bias here is
/// 3 and the weights small, so every output lies in [1.5, 4.5].
#[test]
fn reciprocal_epilogue_matches_reference() {
    let mut rng = Rng::new(11);
    let act = Activation::Reciprocal;
    let offset = |rng: &mut Rng, n: usize| rng.vec(n, 0.2).iter().map(|b| b + 3.0).collect();
    // (h, w, cin, cout): odd sizes, channels not divisible by 4.
    for (h, w, cin, cout) in [(7, 9, 5, 6), (8, 8, 16, 32)] {
        let mut g = Graph::new(Shape { h, w, c: cin });
        let (wts, bias) = (rng.vec(9 * cin * cout, 0.02), offset(&mut rng, cout));
        g.conv2d(
            "conv",
            &[Graph::INPUT],
            (3, 3, cout),
            1,
            Padding::Explicit(1),
            wts,
            bias,
            act,
        )
        .unwrap();
        let x = random_tensor(&mut rng, h, w, cin);
        let what = format!("reciprocal conv2d {h}x{w}x{cin}->{cout}");
        gpu_matches_cpu(&what, &g, &x, 1e-5, 1e-6);
    }
    let (h, w, cin, cout) = (9, 7, 13, 3);
    let mut g = Graph::new(Shape { h, w, c: cin });
    let (wts, bias) = (rng.vec(cin * cout, 0.05), offset(&mut rng, cout));
    g.pointwise("pw", Graph::INPUT, cout, wts, bias, act)
        .unwrap();
    let x = random_tensor(&mut rng, h, w, cin);
    gpu_matches_cpu("reciprocal pointwise 9x7x13->3", &g, &x, 1e-5, 1e-6);
    // 1 / (0.5 x + 2.5), x in [-1, 1].
    let affine = |h: usize, w: usize| {
        let mut g = Graph::new(Shape { h, w, c: 1 });
        let op = Depthwise {
            kh: 1,
            kw: 1,
            stride: 1,
            padding: Padding::Explicit(0),
            c: 1,
            weights: vec![0.5],
            bias: vec![2.5],
            act,
        };
        g.add("affine", op, &[Graph::INPUT]).unwrap();
        g
    };
    let x = random_tensor(&mut rng, 11, 13, 1);
    gpu_matches_cpu(
        "reciprocal 1x1 depthwise 11x13x1",
        &affine(11, 13),
        &x,
        1e-5,
        1e-6,
    );
    // Hand-worked: at x = -1, 0, 1 it is 1/2, 2/5, 1/3.
    let x = wgdepth::Tensor::new(1, 3, 1, vec![-1.0, 0.0, 1.0]);
    assert_eq!(
        affine(1, 3).run_cpu(&x).unwrap().data,
        [0.5, 0.4, 1.0 / 3.0]
    );
}

/// A conv's reflect padding (`Conv2d::reflect`), by hand: a 3x3 box over 1..9 at the corner
/// mirrors row and column 1 (5+4+5 + 2+1+2 + 5+4+5 = 33), and in general it is the reflect
/// pad kernel then an unpadded conv, bit for bit on the CPU.
#[test]
fn reflect_padding_mirrors_as_the_reflect_pad_does() {
    use wgdepth::ops::{Conv2d, Pad, PadMode};
    let conv = |cin, cout, k, stride, p, weights, bias| Conv2d {
        kh: k,
        kw: k,
        stride,
        padding: Padding::Explicit(p),
        cin,
        cout,
        weights,
        bias,
        act: Activation::None,
        reflect: true,
    };
    let mut g = Graph::new(Shape { h: 3, w: 3, c: 1 });
    g.add(
        "box",
        conv(1, 1, 3, 1, 1, vec![1.0; 9], vec![0.0]),
        &[Graph::INPUT],
    )
    .unwrap();
    let x = wgdepth::Tensor::new(3, 3, 1, (1..=9).map(|v| v as f32).collect());
    let out = g.run_cpu(&x).unwrap();
    // Corner (0,0) as above; (1,0): rows 0..2, columns 1,0,1 (5 + 14 + 23); the centre 1..9.
    assert_eq!((out.data[0], out.data[3], out.data[4]), (33.0, 42.0, 45.0));
    let mut rng = Rng::new(31);
    for (h, w, cin, cout, k, stride, p) in [
        (7, 9, 3, 5, 3, 2, 1),
        (8, 6, 4, 1, 5, 1, 2),
        (5, 11, 1, 3, 3, 1, 1),
    ] {
        let (wts, bias) = (rng.vec(k * k * cin * cout, 0.5), rng.vec(cout, 0.5));
        let mut fused = Graph::new(Shape { h, w, c: cin });
        fused
            .add(
                "conv",
                conv(cin, cout, k, stride, p, wts.clone(), bias.clone()),
                &[Graph::INPUT],
            )
            .unwrap();
        let mut apart = Graph::new(Shape { h, w, c: cin });
        let pad = Pad {
            mode: PadMode::Reflect,
            pads: [p; 4],
        };
        let padded = apart.add("pad", pad, &[Graph::INPUT]).unwrap();
        let plain = Conv2d {
            padding: Padding::Explicit(0),
            reflect: false,
            ..conv(cin, cout, k, stride, p, wts, bias)
        };
        apart.add("conv", plain, &[padded]).unwrap();
        let x = random_tensor(&mut rng, h, w, cin);
        assert_eq!(
            fused.run_cpu(&x).unwrap().data,
            apart.run_cpu(&x).unwrap().data,
            "{h}x{w} k{k} s{stride} p{p}"
        );
    }
    // Mirroring needs pads smaller than the side.
    let mut g = Graph::new(Shape { h: 2, w: 5, c: 1 });
    let e = g
        .add(
            "wide",
            conv(1, 1, 5, 1, 2, vec![0.0; 25], vec![0.0]),
            &[Graph::INPUT],
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("smaller than each side"), "{e}");
}

/// Reflect padding on every dense conv kernel against the CPU reference: the generic kernel
/// (both weight loads), both px families and Winograd, over odd and even sizes, stride 2 on
/// both, channel counts not divisible by 4, a 1-channel input, a concat, pads of 1 and 2
/// (ReLU, DSNet's, so its Winograd pipeline is the one `tests/tf_checkpoint.rs` compiles).
#[test]
fn reflect_padding_matches_reference_on_every_conv_kernel() {
    use wgdepth::gpu::{ConvKernel, GpuGraph};
    use wgdepth::ops::Op;
    let Some(ctx) = common::gpu() else { return };
    let eight = ctx.fixed_subgroup_size() == Some(8);
    let mut rng = Rng::new(37);
    // (k, h, w, c_first, c_second, cout, stride, pad)
    let cases = [
        (3, 7, 9, 8, 0, 16, 1, 1),
        (3, 9, 11, 4, 0, 20, 2, 1),
        (3, 10, 12, 8, 4, 24, 2, 1),
        (3, 6, 5, 3, 0, 16, 2, 1),
        (3, 5, 47, 8, 4, 20, 1, 1),
        (3, 12, 20, 8, 0, 64, 2, 1),
        (3, 4, 9, 1, 0, 6, 1, 1),
        (5, 8, 9, 4, 0, 8, 1, 2),
    ];
    let mut families = vec![
        (Some(ConvKernel::Generic), Some(false)),
        (Some(ConvKernel::Px4Plain), Some(false)),
    ];
    if eight {
        families.push((Some(ConvKernel::Px4), Some(false)));
        families.push((Some(ConvKernel::Px4), Some(true)));
    }
    let mut ran = std::collections::BTreeSet::new();
    for (i, &(k, h, w, ca, cb, cout, stride, p)) in cases.iter().enumerate() {
        let mut g = conv_case(
            &mut rng,
            (h, w, ca, cb),
            (k, cout, stride, Padding::Explicit(p)),
            Activation::Relu,
        );
        let Op::Conv2d(c) = &mut g.nodes.last_mut().unwrap().op else {
            unreachable!()
        };
        c.reflect = true;
        let x = random_tensor(&mut rng, h, w, ca);
        for &(conv_kernel, winograd) in &families {
            // Winograd runs 3x3 stride 1 only; the weight loads are the generic kernel's.
            if winograd == Some(true) && (k, stride) != (3, 1) {
                continue;
            }
            let loads: Vec<Option<ConvWeightLoads>> = match conv_kernel {
                Some(ConvKernel::Generic) => conv_weight_variants_or_default()
                    .into_iter()
                    .map(Some)
                    .collect(),
                _ => vec![None],
            };
            for conv_weights in loads {
                let opts = GpuOptions {
                    conv_kernel,
                    winograd,
                    conv_weights,
                    ..Default::default()
                };
                let gpu = GpuGraph::with_options(ctx, &g, opts).unwrap();
                let last = gpu.dispatches().last().unwrap().kernel;
                ran.insert(last.split('_').take(2).collect::<Vec<_>>().join("_"));
                let want = g.run_cpu(&x).unwrap();
                let max = want.data.iter().fold(0f32, |m, v| m.max(v.abs()));
                let what = format!(
                    "reflect case {i} {h}x{w}x{ca}+{cb}->{cout} k{k} s{stride} p{p} on {last}"
                );
                gpu_matches_cpu_with(&what, &g, &x, WINO_RTOL, WINO_ATOL_OF_MAX * max, opts);
            }
        }
    }
    let mut want = vec!["conv2d", "conv2d_subgroup"];
    want.retain(|k| *k == "conv2d" || conv_weight_variants_or_default().len() > 1);
    if eight {
        want.extend(["conv2d_winograd"]);
    }
    for k in want.iter().chain(&["conv2d_px5c32", "conv2d_px10c16"]) {
        assert!(
            ran.iter().any(|r| r.starts_with(k)),
            "no case ran {k}: {ran:?}"
        );
    }
}
