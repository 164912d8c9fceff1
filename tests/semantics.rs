//! Tiny cases whose expected values are worked out by hand from the formulas in
//! `docs/networks.md`, run through both the CPU reference and the GPU kernels. They pin the
//! semantics where ports break: TF SAME padding and TF legacy resize.

mod common;

use common::{assert_close, gpu};
use wgdepth::Tensor;
use wgdepth::graph::Graph;
use wgdepth::ops::{Activation, Padding, ResizeMode};
use wgdepth::{Shape, Size};

/// Exact small integers: both sides must reproduce them to float rounding.
const RTOL: f32 = 1e-6;
const ATOL: f32 = 1e-5;

/// Checks `graph` on `input` against `want` on the CPU and, where there is one, on the GPU.
fn check(what: &str, graph: &Graph, input: &Tensor, want: &Tensor) {
    assert_close(
        &format!("{what} (CPU)"),
        &graph.run_cpu(input).unwrap(),
        want,
        RTOL,
        ATOL,
    );
    if let Some(ctx) = gpu() {
        let got = wgdepth::gpu::GpuGraph::new(ctx, graph)
            .unwrap()
            .run(input)
            .unwrap();
        assert_close(&format!("{what} (GPU)"), &got, want, RTOL, ATOL);
    }
}

/// A one-channel graph: a k x k all-ones conv (no bias, no activation) over an h x w input.
fn ones_conv(h: usize, w: usize, k: usize, stride: usize, padding: Padding) -> Graph {
    let mut g = Graph::new(Shape { h, w, c: 1 });
    g.conv2d(
        "c",
        &[Graph::INPUT],
        (k, k, 1),
        stride,
        padding,
        vec![1.0; k * k],
        vec![0.0],
        Activation::None,
    )
    .unwrap();
    g
}

/// 1..=n as a one-channel h x w map.
fn ramp(h: usize, w: usize) -> Tensor {
    Tensor::new(h, w, 1, (1..=h * w).map(|v| v as f32).collect())
}

#[test]
fn same_padding_3x3_stride2_even_input_pads_zero_before_one_after() {
    // in = 4: out = ceil(4/2) = 2, pad_total = (2-1)*2 + 3 - 4 = 1 -> 0 before, 1 after.
    assert_eq!(Padding::Same.resolve(4, 3, 2).unwrap(), (2, 0));
    assert_eq!(Padding::Same.resolve(384, 3, 2).unwrap(), (192, 0));
    // Input 1..16 in a 4x4 grid, all-ones 3x3 kernel: each output sums a window starting at
    // (2*oy, 2*ox) with no padding before, the missing row/column after counting as 0.
    //   [ 1  2  3  4]   out[0][0] = 1+2+3 + 5+6+7 + 9+10+11       = 54
    //   [ 5  6  7  8]   out[0][1] = 3+4 + 7+8 + 11+12              = 45
    //   [ 9 10 11 12]   out[1][0] = 9+10+11 + 13+14+15             = 72
    //   [13 14 15 16]   out[1][1] = 11+12 + 15+16                  = 54
    // (PyTorch's padding=1 would give out[0][0] = 1+2+5+6 = 14.)
    let g = ones_conv(4, 4, 3, 2, Padding::Same);
    check(
        "SAME 3x3/2",
        &g,
        &ramp(4, 4),
        &Tensor::new(2, 2, 1, vec![54.0, 45.0, 72.0, 54.0]),
    );
}

#[test]
fn same_padding_3x3_stride2_odd_input_pads_one_each_side() {
    // in = 5: out = 3, pad_total = 2*2 + 3 - 5 = 2 -> 1 before, 1 after.
    assert_eq!(Padding::Same.resolve(5, 3, 2).unwrap(), (3, 1));
    // 5x5 ramp, ones kernel. out[0][0] covers rows -1..1, cols -1..1 = 1+2+6+7 = 16;
    // out[1][1] covers rows 1..3, cols 1..3 = 7+8+9 + 12+13+14 + 17+18+19 = 117;
    // out[2][2] covers rows 3..5, cols 3..5 = 19+20 + 24+25 = 88.
    let g = ones_conv(5, 5, 3, 2, Padding::Same);
    let out = g.run_cpu(&ramp(5, 5)).unwrap();
    assert_eq!(
        (out.at(0, 0, 0), out.at(1, 1, 0), out.at(2, 2, 0)),
        (16.0, 117.0, 88.0)
    );
}

#[test]
fn same_padding_2x2_pads_zero_before_one_after() {
    assert_eq!(Padding::Same.resolve(3, 2, 1).unwrap(), (3, 0));
    // v = [[1,2,3],[4,5,6],[7,8,9]], kernel [[1,2],[3,4]] (HWIO, one channel), bias 0.5:
    // out[y][x] = 1 v[y][x] + 2 v[y][x+1] + 3 v[y+1][x] + 4 v[y+1][x+1] + 0.5, outside = 0.
    //   out[0][0] = 1 + 4 + 12 + 20 = 37      out[0][1] = 2 + 6 + 15 + 24 = 47
    //   out[0][2] = 3 + 0 + 18 + 0  = 21      out[1][0] = 4 + 10 + 21 + 32 = 67
    //   out[1][1] = 5 + 12 + 24 + 36 = 77     out[1][2] = 6 + 27 = 33
    //   out[2][0] = 7 + 16 = 23               out[2][1] = 8 + 18 = 26     out[2][2] = 9
    let mut g = Graph::new(Shape { h: 3, w: 3, c: 1 });
    g.conv2d(
        "c",
        &[Graph::INPUT],
        (2, 2, 1),
        1,
        Padding::Same,
        vec![1.0, 2.0, 3.0, 4.0],
        vec![0.5],
        Activation::None,
    )
    .unwrap();
    let want = [37.0, 47.0, 21.0, 67.0, 77.0, 33.0, 23.0, 26.0, 9.0].map(|v| v + 0.5);
    check(
        "SAME 2x2",
        &g,
        &ramp(3, 3),
        &Tensor::new(3, 3, 1, want.to_vec()),
    );
}

#[test]
fn pytorch_explicit_padding_pads_both_sides() {
    // padding=1, 3x3 stride 2 on 4x4: out = floor((4 + 2 - 3) / 2) + 1 = 2, windows start at
    // -1: out[0][0] = 1+2+5+6 = 14, out[0][1] = 2+3+4+6+7+8 = 30,
    // out[1][0] = 5+6+9+10+13+14 = 57, out[1][1] = 6+7+8+10+11+12+14+15+16 = 99.
    assert_eq!(Padding::Explicit(1).resolve(4, 3, 2).unwrap(), (2, 1));
    let g = ones_conv(4, 4, 3, 2, Padding::Explicit(1));
    check(
        "explicit pad 1",
        &g,
        &ramp(4, 4),
        &Tensor::new(2, 2, 1, vec![14.0, 30.0, 57.0, 99.0]),
    );
}

#[test]
fn tf_legacy_resize_x2_copies_even_averages_odd_and_repeats_the_edge() {
    // 2x3 input [[0,10,20],[30,40,50]] to 4x6. scale = 0.5, s = d * 0.5:
    // columns d=0..5 -> s = 0, .5, 1, 1.5, 2, 2.5; i1 = min(i0+1, 2), so d=5 reads 20 and 20.
    // rows: d=0 row 0, d=1 halfway, d=2 row 1, d=3 s=1.5 -> i0 = i1 = 1, the last row again.
    let input = Tensor::new(2, 3, 1, vec![0.0, 10.0, 20.0, 30.0, 40.0, 50.0]);
    let want = [
        [0.0, 5.0, 10.0, 15.0, 20.0, 20.0],
        [15.0, 20.0, 25.0, 30.0, 35.0, 35.0],
        [30.0, 35.0, 40.0, 45.0, 50.0, 50.0],
        [30.0, 35.0, 40.0, 45.0, 50.0, 50.0],
    ];
    let mut g = Graph::new(Shape { h: 2, w: 3, c: 1 });
    g.resize(
        "r",
        Graph::INPUT,
        ResizeMode::TfLegacy,
        Size::new(6, 4),
        None,
    )
    .unwrap();
    check(
        "TF legacy x2",
        &g,
        &input,
        &Tensor::new(4, 6, 1, want.concat()),
    );
}

#[test]
fn half_pixel_and_nearest_resize() {
    // 1x2 [0, 10] to 1x4, scale 0.5. Half-pixel: s = (d + 0.5) * 0.5 - 0.5 = -0.25 (clamped
    // to 0), 0.25, 0.75, 1.25 (i0 = i1 = 1) -> 0, 2.5, 7.5, 10. Nearest: s = floor(d / 2).
    let input = Tensor::new(1, 2, 1, vec![0.0, 10.0]);
    let mut g = Graph::new(Shape { h: 1, w: 2, c: 1 });
    g.resize(
        "r",
        Graph::INPUT,
        ResizeMode::HalfPixel,
        Size::new(4, 1),
        None,
    )
    .unwrap();
    check(
        "half-pixel x2",
        &g,
        &input,
        &Tensor::new(1, 4, 1, vec![0.0, 2.5, 7.5, 10.0]),
    );
    let mut g = Graph::new(Shape { h: 1, w: 2, c: 1 });
    g.resize(
        "r",
        Graph::INPUT,
        ResizeMode::Nearest,
        Size::new(4, 1),
        None,
    )
    .unwrap();
    check(
        "nearest x2",
        &g,
        &input,
        &Tensor::new(1, 4, 1, vec![0.0, 0.0, 10.0, 10.0]),
    );
}

#[test]
fn align_corners_resize_x2_maps_corner_to_corner() {
    // 2x3 [[0,10,20],[30,40,50]] to 4x6 with align_corners: s = d * (in - 1) / (out - 1).
    // Columns: scale 2/5, s = 0, .4, .8, 1.2, 1.6, 2 -> 0, 4, 8, 12, 16, 20 on row 0.
    // Rows: scale 1/3, s = 0, 1/3, 2/3, 1 -> each row adds 30 * s = 0, 10, 20, 30.
    // The four corners are the input's (0, 20, 30, 50); nothing is repeated at the edge.
    let input = Tensor::new(2, 3, 1, vec![0.0, 10.0, 20.0, 30.0, 40.0, 50.0]);
    let want = [
        [0.0, 4.0, 8.0, 12.0, 16.0, 20.0],
        [10.0, 14.0, 18.0, 22.0, 26.0, 30.0],
        [20.0, 24.0, 28.0, 32.0, 36.0, 40.0],
        [30.0, 34.0, 38.0, 42.0, 46.0, 50.0],
    ];
    let mut g = Graph::new(Shape { h: 2, w: 3, c: 1 });
    g.resize(
        "r",
        Graph::INPUT,
        ResizeMode::AlignCorners,
        Size::new(6, 4),
        None,
    )
    .unwrap();
    check(
        "align_corners x2",
        &g,
        &input,
        &Tensor::new(4, 6, 1, want.concat()),
    );
    // A 1-pixel output takes the first input pixel (scale 0), not a division by zero.
    let mut g = Graph::new(Shape { h: 2, w: 3, c: 1 });
    g.resize(
        "r",
        Graph::INPUT,
        ResizeMode::AlignCorners,
        Size::new(1, 1),
        None,
    )
    .unwrap();
    check(
        "align_corners to 1x1",
        &g,
        &input,
        &Tensor::new(1, 1, 1, vec![0.0]),
    );
}

#[test]
fn concat_reads_the_first_input_first() {
    // 1x1 conv over concat([a, b]) with weights [1, 10] picks a + 10 b: a = input (1 ch),
    // b = input * 2 + 1 (made by a 1x1 conv), so out = x + 10 (2x + 1) = 21x + 10.
    let mut g = Graph::new(Shape { h: 1, w: 3, c: 1 });
    let b = g
        .conv2d(
            "b",
            &[Graph::INPUT],
            (1, 1, 1),
            1,
            Padding::Same,
            vec![2.0],
            vec![1.0],
            Activation::None,
        )
        .unwrap();
    g.conv2d(
        "cat",
        &[Graph::INPUT, b],
        (1, 1, 1),
        1,
        Padding::Same,
        vec![1.0, 10.0],
        vec![0.0],
        Activation::None,
    )
    .unwrap();
    let x = Tensor::new(1, 3, 1, vec![1.0, 2.0, -1.0]);
    check(
        "concat order",
        &g,
        &x,
        &Tensor::new(1, 3, 1, vec![31.0, 52.0, -11.0]),
    );
}

#[test]
fn activations_follow_their_definitions() {
    use Activation::*;
    let cases = [
        (LeakyRelu(0.2), -2.0, -0.4),
        (LeakyRelu(0.2), 3.0, 3.0),
        (Relu6, 7.5, 6.0),
        (Relu6, -1.0, 0.0),
        (Relu, -1.0, 0.0),
        (Sigmoid, 0.0, 0.5),
        (ScaledSigmoid(0.3), 0.0, 0.15),
        (None, -3.25, -3.25),
    ];
    for (act, x, want) in cases {
        assert!(
            (act.apply(x) - want).abs() < 1e-7,
            "{act:?}({x}) = {} != {want}",
            act.apply(x)
        );
    }
}

#[test]
fn graph_topology_errors_are_graph_errors_naming_the_layer() {
    // Concat of a 4x4 and a 2x2 map: a builder bug, not a checkpoint problem.
    let mut g = Graph::new(Shape { h: 4, w: 4, c: 1 });
    let small = g
        .conv2d(
            "down",
            &[Graph::INPUT],
            (3, 3, 1),
            2,
            Padding::Same,
            vec![1.0; 9],
            vec![0.0],
            Activation::None,
        )
        .unwrap();
    let e = g
        .conv2d(
            "cat",
            &[Graph::INPUT, small],
            (1, 1, 1),
            1,
            Padding::Same,
            vec![1.0; 2],
            vec![0.0],
            Activation::None,
        )
        .unwrap_err();
    assert!(
        matches!(&e, wgdepth::Error::Graph { layer, .. } if layer == "cat"),
        "{e:?}"
    );
    assert!(
        e.to_string()
            .contains("concat inputs differ in size (4x4 vs 2x2)"),
        "{e}"
    );
    // A skip add whose tensor is not the upsampled shape.
    let e = g
        .resize(
            "up",
            small,
            ResizeMode::Nearest,
            Size::new(4, 4),
            Some(small),
        )
        .unwrap_err();
    assert!(
        matches!(&e, wgdepth::Error::Graph { layer, .. } if layer == "up"),
        "{e:?}"
    );
    assert!(
        e.to_string()
            .contains("skip tensor is 2x2x1 but the upsampled tensor is 4x4x1"),
        "{e}"
    );
}

fn transposed(
    (h, w): (usize, usize),
    (kh, kw): (usize, usize),
    weights: Vec<f32>,
    bias: f32,
) -> Graph {
    let mut g = Graph::new(Shape { h, w, c: 1 });
    let op = wgdepth::ops::TransposedConv {
        kh,
        kw,
        stride: (2, 2),
        padding: Padding::Same.into(),
        cin: 1,
        cout: 1,
        weights,
        bias: vec![bias],
        act: Activation::None,
    };
    g.add("up", op, &[Graph::INPUT]).unwrap();
    g
}

#[test]
fn transposed_conv_2x2_stride2_places_each_pixel_times_the_kernel() {
    // TF conv2d_transpose SAME, k = stride = 2: out[2y + ky][2x + kx] = x[y][x] * w[ky][kx]
    // + b, no overlap, no cropping (total padding (2-1)*2 + 2 - 4 = 0).
    // x = [[1, 2], [3, 4]], w = [[1, 10], [100, 1000]], b = 0.5:
    let g = transposed((2, 2), (2, 2), vec![1.0, 10.0, 100.0, 1000.0], 0.5);
    let want = [
        [1.0, 10.0, 2.0, 20.0],
        [100.0, 1000.0, 200.0, 2000.0],
        [3.0, 30.0, 4.0, 40.0],
        [300.0, 3000.0, 400.0, 4000.0],
    ]
    .concat()
    .iter()
    .map(|v| v + 0.5)
    .collect();
    check(
        "transposed 2x2/2",
        &g,
        &Tensor::new(2, 2, 1, vec![1.0, 2.0, 3.0, 4.0]),
        &Tensor::new(4, 4, 1, want),
    );
}

#[test]
fn transposed_conv_same_crops_the_odd_overlap_after() {
    // A 1x3 kernel at stride 2 over width 2: the full output is (2-1)*2 + 3 = 5 wide, SAME
    // keeps 4 and crops total / 2 = 0 before, so the last column goes. out[o] sums x[i] w[k]
    // over 2i + k = o: o0 = 1*1, o1 = 1*10, o2 = 1*100 + 2*1 = 102, o3 = 2*10 = 20.
    // Height 1 -> 2 with kh = 1: row 1 has no tap (1 is odd) and holds the bias alone.
    let g = transposed((1, 2), (1, 3), vec![1.0, 10.0, 100.0], 0.0);
    check(
        "transposed 1x3/2",
        &g,
        &Tensor::new(1, 2, 1, vec![1.0, 2.0]),
        &Tensor::new(2, 4, 1, vec![1.0, 10.0, 102.0, 20.0, 0.0, 0.0, 0.0, 0.0]),
    );
}

/// Hand-worked 3x3 pooling, stride 2, pad 1 over a 4x4 ramp (values 4y + x + 1): output (0, 0)
/// sees rows and columns 0..1 of the input (1, 2, 5, 6: max 6, mean 14 / 4 of the four taps
/// inside, 14 / 9 with count_include_pad), (1, 1) rows and columns 1..3 (6..16 less the first
/// column: max 16, mean 99 / 9 either way). Ceil mode keeps a last window that starts inside the
/// input and drops one that would start in the end padding.
#[test]
fn pooling_pads_ceil_mode_and_the_average_divisor() {
    use wgdepth::ops::{Pool, PoolKind, pool_axis};
    let pool = |kind, count_include_pad| Pool {
        kind,
        kernel: (3, 3),
        stride: (2, 2),
        dilation: (1, 1),
        pads: [1, 1, 1, 1],
        ceil: false,
        count_include_pad,
    };
    let x = ramp(4, 4);
    for (kind, cip, want) in [
        (PoolKind::Max, false, vec![6.0, 8.0, 14.0, 16.0]),
        (PoolKind::Average, false, vec![3.5, 5.0, 9.5, 11.0]),
        (
            PoolKind::Average,
            true,
            vec![14.0 / 9.0, 30.0 / 9.0, 57.0 / 9.0, 11.0],
        ),
    ] {
        let mut g = Graph::new(Shape { h: 4, w: 4, c: 1 });
        g.add("pool", pool(kind, cip), &[Graph::INPUT]).unwrap();
        check(
            &format!("{kind:?} count_include_pad={cip}"),
            &g,
            &x,
            &Tensor::new(2, 2, 1, want),
        );
    }
    // (in, (k, stride, dilation), (before, after), ceil) -> out. Over 4 padded 1 + 1: windows
    // at padded 0 and 2, and in ceil mode 4 (input 3..5, starting inside the input).
    assert_eq!(pool_axis(4, (3, 2, 1), (1, 1), false), Ok(2));
    assert_eq!(pool_axis(4, (3, 2, 1), (1, 1), true), Ok(3));
    assert_eq!(pool_axis(6, (3, 2, 1), (1, 1), true), Ok(4));
    // Padded 0 + 2: ceil's third window would start at input 4, in the end padding: dropped.
    assert_eq!(pool_axis(4, (3, 2, 1), (0, 2), true), Ok(2));
    // Dilation 2 makes a 3-tap window span 5.
    assert_eq!(pool_axis(7, (3, 1, 2), (0, 0), false), Ok(3));
    assert!(pool_axis(2, (5, 1, 1), (0, 0), false).is_err());
}

/// ONNX's (and numpy's) pad modes on a row of 1 2 3 padded 2 before and 1 after: reflect
/// `3 2 | 1 2 3 | 2`, edge `1 1 | 1 2 3 | 3`, wrap `2 3 | 1 2 3 | 1`, constant `v v | 1 2 3 |
/// v`. Reflect refuses a pad as long as the side; wrap goes round more than once (4 before:
/// `3 1 2 3 | 1 2 3`).
#[test]
fn pad_modes_reflect_without_repeating_the_edge() {
    use wgdepth::ops::{Pad, PadMode};
    let x = Tensor::new(1, 3, 1, vec![1.0, 2.0, 3.0]);
    let wrap = Pad {
        mode: PadMode::Wrap,
        pads: [0, 4, 0, 0],
    };
    let round: Vec<usize> = (0..7).map(|o| wrap.source(o, 3, 4).unwrap()).collect();
    assert_eq!(round, [2, 0, 1, 2, 0, 1, 2]);
    for (mode, want) in [
        (PadMode::Reflect, [3.0, 2.0, 1.0, 2.0, 3.0, 2.0]),
        (PadMode::Edge, [1.0, 1.0, 1.0, 2.0, 3.0, 3.0]),
        (PadMode::Wrap, [2.0, 3.0, 1.0, 2.0, 3.0, 1.0]),
        (PadMode::Constant(7.0), [7.0, 7.0, 1.0, 2.0, 3.0, 7.0]),
    ] {
        let mut g = Graph::new(Shape { h: 1, w: 3, c: 1 });
        g.add(
            "pad",
            Pad {
                mode,
                pads: [0, 2, 0, 1],
            },
            &[Graph::INPUT],
        )
        .unwrap();
        check(
            &format!("{mode:?}"),
            &g,
            &x,
            &Tensor::new(1, 6, 1, want.to_vec()),
        );
    }
    let mut g = Graph::new(Shape { h: 1, w: 3, c: 1 });
    assert!(
        g.add(
            "pad",
            Pad {
                mode: PadMode::Reflect,
                pads: [0, 3, 0, 0]
            },
            &[Graph::INPUT]
        )
        .is_err()
    );
}

/// `Resample` of a 1-row ramp `values` along the width to `out` at `scale`, by `rule`.
fn resample_row(
    rule: wgdepth::ops::CoordinateRule,
    interp: wgdepth::ops::Interpolation,
    values: &[f32],
    out: usize,
    scale: f64,
) -> (Graph, Tensor) {
    let n = values.len();
    let op = wgdepth::ops::Resample::new(
        rule,
        interp,
        Size::new(n, 1),
        Size::new(out, 1),
        (1.0, scale),
    );
    let mut g = Graph::new(Shape { h: 1, w: n, c: 1 });
    g.add("resample", op, &[Graph::INPUT]).unwrap();
    (g, Tensor::new(1, n, 1, values.to_vec()))
}

#[test]
fn resample_nearest_roundings_and_ties() {
    use wgdepth::ops::{CoordinateRule as R, Interpolation::Nearest, Rounding as N};
    // 2 -> 4. half_pixel samples -0.25, 0.25, 0.75, 1.25; asymmetric 0, 0.5, 1, 1.5 (ties).
    // Coordinates past the edge take the edge pixel.
    for (rule, rounding, want) in [
        (R::HalfPixel, N::RoundPreferFloor, [10.0, 10.0, 20.0, 20.0]),
        (R::HalfPixel, N::Floor, [10.0, 10.0, 10.0, 20.0]),
        (R::HalfPixel, N::Ceil, [10.0, 20.0, 20.0, 20.0]),
        (R::Asymmetric, N::RoundPreferFloor, [10.0, 10.0, 20.0, 20.0]),
        (R::Asymmetric, N::RoundPreferCeil, [10.0, 20.0, 20.0, 20.0]),
        (R::Asymmetric, N::Floor, [10.0, 10.0, 20.0, 20.0]),
    ] {
        let (g, x) = resample_row(rule, Nearest(rounding), &[10.0, 20.0], 4, 2.0);
        check(
            &format!("{rule:?} {rounding:?}"),
            &g,
            &x,
            &Tensor::new(1, 4, 1, want.to_vec()),
        );
    }
}

#[test]
fn resample_linear_rules_down_and_to_one_pixel() {
    use wgdepth::ops::{CoordinateRule as R, Interpolation::Linear};
    let ramp = [1.0, 2.0, 3.0, 4.0];
    // (rule, out, scale, want): half_pixel 4 -> 2 samples 0.5 and 2.5. At scale 0.6 (2.4
    // unrounded, 2 pixels) align_corners divides by 2.4 - 1, so the second pixel samples
    // 3 / 1.4 = 2.142857, not the last pixel; half_pixel_symmetric shifts by
    // 2 * (1 - 2 / 2.4) = 1/3, sampling 2/3 and 7/3. To one pixel, pytorch_half_pixel takes
    // the first pixel, half_pixel the middle (1.5).
    for (rule, out, scale, want) in [
        (R::HalfPixel, 2, 0.5, vec![1.5, 3.5]),
        (R::AlignCorners, 2, 0.6, vec![1.0, 1.0 + 3.0 / 1.4]),
        (
            R::HalfPixelSymmetric,
            2,
            0.6,
            vec![1.0 + 2.0 / 3.0, 1.0 + 7.0 / 3.0],
        ),
        (R::PytorchHalfPixel, 1, 0.25, vec![1.0]),
        (R::HalfPixel, 1, 0.25, vec![2.5]),
    ] {
        let (g, x) = resample_row(rule, Linear, &ramp, out, scale);
        check(
            &format!("{rule:?} to {out}"),
            &g,
            &x,
            &Tensor::new(1, out, 1, want),
        );
    }
}

#[test]
fn depth_to_space_dcr_and_crd_channel_orders() {
    use wgdepth::ops::{DepthOrder, DepthToSpace};
    // One pixel of 8 channels (0..8) by block 2 into a 2x2 patch of 2 channels. DCR: patch
    // position (by, bx) takes channels (2 * by + bx) * 2 + c; CRD: c * 4 + 2 * by + bx.
    let x = Tensor::new(1, 1, 8, (0..8).map(|v| v as f32).collect());
    for (order, want) in [
        (DepthOrder::Dcr, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]),
        (DepthOrder::Crd, [0.0, 4.0, 1.0, 5.0, 2.0, 6.0, 3.0, 7.0]),
    ] {
        let mut g = Graph::new(Shape { h: 1, w: 1, c: 8 });
        g.add("d2s", DepthToSpace { block: 2, order }, &[Graph::INPUT])
            .unwrap();
        check(
            &format!("{order:?}"),
            &g,
            &x,
            &Tensor::new(2, 2, 2, want.to_vec()),
        );
    }
}

#[test]
fn binary_ops_broadcast_one_pixel_on_either_side() {
    use wgdepth::ops::{Binary, BinaryKind, Pool, PoolKind};
    // x: two pixels of two channels, (1, 2) and (3, 4); m: their per-channel mean (2, 3).
    let x = Tensor::new(1, 2, 2, vec![1.0, 2.0, 3.0, 4.0]);
    for (kind, mean_first, want) in [
        (BinaryKind::Sub, false, [-1.0, -1.0, 1.0, 1.0]),
        (BinaryKind::Sub, true, [1.0, 1.0, -1.0, -1.0]),
        (BinaryKind::Div, false, [0.5, 2.0 / 3.0, 1.5, 4.0 / 3.0]),
        (BinaryKind::Mul, true, [2.0, 6.0, 6.0, 12.0]),
        (BinaryKind::Add, false, [3.0, 5.0, 5.0, 7.0]),
    ] {
        let mut g = Graph::new(Shape { h: 1, w: 2, c: 2 });
        let mean = Pool {
            kind: PoolKind::Average,
            kernel: (1, 2),
            stride: (1, 2),
            dilation: (1, 1),
            pads: [0; 4],
            ceil: false,
            count_include_pad: false,
        };
        let m = g.add("mean", mean, &[Graph::INPUT]).unwrap();
        let ins = if mean_first {
            [m, Graph::INPUT]
        } else {
            [Graph::INPUT, m]
        };
        g.add("binary", Binary { kind }, &ins).unwrap();
        check(
            &format!("{kind:?}, mean first {mean_first}"),
            &g,
            &x,
            &Tensor::new(1, 2, 2, want.to_vec()),
        );
    }
}
