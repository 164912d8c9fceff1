//! Which kernel runs a dense conv (and a 1x1 conv): the generic `conv2d.wgsl`, a px tile,
//! Winograd, or the tiled matrix product. Every rule that decides it is here, with the
//! measurements behind it (PyDNet 640x384 and FastDepth 224 on lavapipe, same sitting).

use super::{Caps, GpuOptions, Layer, PointwiseVariant, Policy, Workload};
use crate::gpu::kernels::conv_px::{
    self, PX4C16, PX5C32, PX8C8, PX8C16, PX8C32, PX10C16, PX16C16, PX32C4, Tile,
};
use crate::gpu::kernels::{conv, pointwise, winograd};
use crate::gpu::shader::Kernel;
use crate::ops::{Conv2d, Pointwise};
use crate::tensor::Size;

/// What a conv's kernel choice depends on, besides its inputs' channels and its output map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvDims {
    /// Kernel height.
    pub kh: usize,
    /// Kernel width.
    pub kw: usize,
    /// Stride.
    pub stride: usize,
    /// Output channels.
    pub cout: usize,
}

impl ConvDims {
    /// The dimensions of `c`.
    pub fn of(c: &Conv2d) -> Self {
        ConvDims {
            kh: c.kh,
            kw: c.kw,
            stride: c.stride,
            cout: c.cout,
        }
    }
}

/// The kernel that runs a conv.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ConvPlan {
    /// `conv2d.wgsl`, its weights loaded cooperatively by subgroups of this size, or per
    /// invocation (`None`).
    Generic {
        /// Subgroup size of the cooperative weight loads.
        subgroup: Option<u32>,
    },
    /// A px tile.
    Px(&'static conv_px::Variant),
    /// Winograd F(4x4,3x3).
    Winograd(&'static winograd::Variant),
    /// `pointwise_conv.wgsl`, the tiled matrix product (1x1 convs only).
    Tiled,
}

impl ConvPlan {
    /// The kernel the plan launches.
    pub fn kernel(&self) -> &'static Kernel {
        match *self {
            ConvPlan::Generic { subgroup: None } => &conv::GENERIC,
            ConvPlan::Generic { subgroup: Some(_) } => &conv::GENERIC_SUBGROUP,
            ConvPlan::Px(v) => v.kernel,
            ConvPlan::Winograd(v) => v.kernel,
            ConvPlan::Tiled => &pointwise::TILED,
        }
    }
}

/// The plan of a dense conv of `d` over `layer`: a px tile (or Winograd) where the kernels
/// for CPU adapters are wanted and a variant of the family fits, else the generic kernel.
pub(super) fn plan(d: ConvDims, layer: &Layer, policy: &Policy, opts: &GpuOptions) -> ConvPlan {
    let channels = layer.channels();
    let px = policy
        .px
        .filter(|&subgroups| policy.cpu_kernels && px_fits(d, channels, subgroups));
    let Some(subgroups) = px else {
        return ConvPlan::Generic {
            subgroup: policy.conv_subgroup,
        };
    };
    let out = layer.output.size();
    let direct = px_variant(d, channels, out, opts.conv_tile, subgroups, opts.workload)
        .expect("px_fits checked");
    if subgroups && wants_winograd(layer, opts) {
        let fit = px_fit(direct.tile, d.stride, channels.1 > 0, out, d.cout);
        let forced = opts.winograd == Some(true);
        if let Some(v) = winograd_variant(d, channels, out, fit, forced) {
            return ConvPlan::Winograd(v);
        }
    }
    ConvPlan::Px(direct)
}

/// True when Winograd may run the layer: forced on, or by default for many frames where no
/// tile is forced for comparing tiles; and it reads a concat through one binding, so only
/// where the executor placed the inputs side by side.
fn wants_winograd(layer: &Layer, opts: &GpuOptions) -> bool {
    let default = opts.conv_tile.is_none() && opts.workload == Workload::Frames;
    opts.winograd.unwrap_or(default) && (layer.inputs.len() == 1 || layer.adjacent)
}

/// The plan of a 1x1 conv: the tiled matrix product, or the conv kernels (direct).
pub(super) fn plan_pointwise(
    p: &Pointwise,
    layer: &Layer,
    caps: &Caps,
    policy: &Policy,
    opts: &GpuOptions,
) -> ConvPlan {
    match opts
        .pointwise
        .unwrap_or(PointwiseVariant::choose(caps, p.cout))
    {
        PointwiseVariant::Tiled => ConvPlan::Tiled,
        PointwiseVariant::Direct => {
            let d = ConvDims {
                kh: 1,
                kw: 1,
                stride: 1,
                cout: p.cout,
            };
            plan(d, layer, policy, opts)
        }
    }
}

/// True when the px kernels of one family (broadcast by `subgroups` of 8 lanes, or the plain
/// twins) run `d` over inputs of `c0` and `c1` channels.
fn px_fits(d: ConvDims, channels: (usize, usize), subgroups: bool) -> bool {
    // Any map size will do: every (kernel size, stride, input loads) of a family has the 4x16
    // fallback tile (a test of the catalogue), so a layer that fits at one size fits at all.
    let one = Size { w: 1, h: 1 };
    d.kh == d.kw && px_variant(d, channels, one, None, subgroups, Workload::Frames).is_some()
}

/// The px variant of the family (`subgroups` or plain) for the conv `d` over inputs of `c0`
/// and `c1` channels writing a map of `out`, if one fits: `forced` tile where it has a variant
/// for the kernel size and stride, else by the rules measured on lavapipe (PyDNet 640x384,
/// same sitting): the narrowest block that holds the outputs; for 3x3 layers of more than 8
/// outputs the tile of best [`px_fit`] (16, 10 or 8 pixels of 16 channels, 5 of 32 at stride
/// 2), for 1x1 layers of more than 16 [`PX8C32`], for the others 8 pixels on maps at least 40
/// wide; vec4 stores where the outputs are a multiple of 4, scalar input loads where the
/// inputs are not; a tile the family lacks falls back to 8x8 (up to 8 outputs), then 4x16.
/// For `workload` [`Workload::OneImage`] the 3x3 layers choose among fewer tiles
/// (`preferred_tile`).
pub fn px_variant(
    d: ConvDims,
    (c0, c1): (usize, usize),
    out: Size,
    forced: Option<Tile>,
    subgroups: bool,
    workload: Workload,
) -> Option<&'static conv_px::Variant> {
    let scalar_in = !(c0.is_multiple_of(4) && c1.is_multiple_of(4));
    let vec4 = d.cout.is_multiple_of(4);
    let variant = |tile: Tile, vec4_out: bool| {
        conv_px::VARIANTS.iter().copied().find(|v| {
            (v.tile, v.k, v.stride, v.vec4_out, v.scalar_in, v.subgroups)
                == (tile, d.kw, d.stride, vec4_out, scalar_in, subgroups)
        })
    };
    let exists = |tile: Tile| {
        variant(tile, vec4)
            .or_else(|| variant(tile, false))
            .is_some()
    };
    let preferred =
        forced.unwrap_or_else(|| preferred_tile(d, c1 > 0, out, (vec4, workload), &exists));
    let fallback = if d.cout <= 8 { PX8C8 } else { PX4C16 };
    [
        (preferred, vec4),
        (preferred, false),
        (fallback, false),
        (PX4C16, false),
    ]
    .into_iter()
    .find_map(|(tile, vec4_out)| variant(tile, vec4_out))
}

/// The tile the rules prefer for `d` (see [`px_variant`]), among those that `exists`.
///
/// For one image the 3x3 layers take fewer tiles, as on llvmpipe each px kernel compiles for
/// 0.6-2 s at its first dispatch, more than the frame rules' extra tiles save in one frame:
/// 8x8 for up to 8 outputs (not also 32x4 for up to 4), and for more the best fit of 10x16,
/// 8x16 and 4x16 (not also 16x16 and 5x32). pydnet-v1 640x448 runs 4 px kernels instead of 6.
fn preferred_tile(
    d: ConvDims,
    concat: bool,
    out: Size,
    (vec4, workload): (bool, Workload),
    exists: &dyn Fn(Tile) -> bool,
) -> Tile {
    let three = d.kw == 3;
    if d.cout <= 4 && (workload == Workload::Frames || !three) {
        PX32C4
    } else if d.cout <= 8 {
        PX8C8
    } else if three {
        let tiles: &[Tile] = match workload {
            Workload::Frames => &[PX16C16, PX10C16, PX5C32, PX8C16, PX4C16],
            Workload::OneImage => &[PX10C16, PX8C16, PX4C16],
        };
        tiles
            .iter()
            .copied()
            .filter(|&t| exists(t))
            .map(|t| (t, px_fit(t, d.stride, concat, out, d.cout)))
            // The first of equals: the wider tile.
            .fold(None, |best: Option<(Tile, f64)>, c| match best {
                Some(b) if b.1 >= c.1 => Some(b),
                _ => Some(c),
            })
            .map_or(PX4C16, |(t, _)| t)
    } else if d.kw == 1 && d.cout > 16 && vec4 {
        PX8C32
    } else if out.w >= 40 {
        PX8C16
    } else {
        PX4C16
    }
}

/// How well `tile` runs a 3x3 layer at `stride` (over two inputs where `concat`) writing
/// `cout` channels of `out`: its rate on maps and channel counts it divides (relative,
/// measured on PyDNet 640x384 with each tile forced, same sitting: stride 1 over one input
/// 10x16 / 16x16 / 8x16 / 4x16 at about 1 / 0.96 / 0.92 / 0.8, over a concat 16x16 1.06;
/// stride 2 5x32 1.15 (1.13-1.20 on conv2a..conv5a), 8x16 and 10x16 1, 4x16 0.8) times the
/// share of its pixels, lanes and channels that are outputs (a 6x10 map is 18 cells of 4
/// pixels for 24 lanes, 12 pixels a row computed for 10: 0.63; one cell of 10 a row: 6 cells
/// for 8 lanes, 0.75; 48 outputs on blocks of 32: 0.75).
pub fn px_fit(tile: Tile, stride: usize, concat: bool, out: Size, cout: usize) -> f64 {
    let rate = match (tile.pixels, stride) {
        (16, _) if concat => 1.06,
        (16, _) => 0.96,
        (10, _) => 1.0,
        (8, 1) => 0.92,
        (8, _) => 1.0,
        (5, 2) => 1.15,
        _ => 0.8,
    };
    let xblocks = out.w.div_ceil(tile.pixels);
    let pixels = out.w as f64 / (xblocks * tile.pixels) as f64;
    let cells = out.h * xblocks;
    rate * pixels * lane_share(cells) * channel_share(cout, tile.block)
}

/// The share of a dispatch's lanes that have a cell: `cells` over whole subgroups.
fn lane_share(cells: usize) -> f64 {
    let lanes = conv_px::LANES as usize;
    cells as f64 / cells.next_multiple_of(lanes) as f64
}

/// The share of whole blocks of `block` channels that are outputs.
fn channel_share(cout: usize, block: usize) -> f64 {
    cout as f64 / cout.next_multiple_of(block) as f64
}

/// True when a Winograd kernel can run `d` over inputs of `c0` and `c1` channels: 3x3 stride
/// 1, input channels in multiples of 4 (vec4 loads), outputs a multiple of 4 (vec4 stores)
/// and at least 8 (narrower layers waste most of a block).
fn winograd_fits(d: ConvDims, (c0, c1): (usize, usize)) -> bool {
    d.kh == 3
        && d.kw == 3
        && d.stride == 1
        && c0.is_multiple_of(4)
        && c1.is_multiple_of(4)
        && d.cout.is_multiple_of(4)
        && d.cout >= 8
}

/// How well `v` runs a layer writing `cout` channels of `out`, on the scale of [`px_fit`]:
/// its rate times the share of its computed pixels (along x and y), lanes and block channels
/// that are outputs (a 24x40 map: 48 columns computed for 40 on 18 cells for 24 lanes, 0.63).
pub fn winograd_fit(v: &winograd::Variant, out: Size, cout: usize) -> f64 {
    let (m, wide) = (winograd::M, winograd::M * v.tiles);
    let (xblocks, yblocks) = (out.w.div_ceil(wide), out.h.div_ceil(m));
    let pixels = (out.w * out.h) as f64 / (xblocks * wide * yblocks * m) as f64;
    v.rate * pixels * lane_share(xblocks * yblocks) * channel_share(cout, v.block)
}

/// The Winograd variant to run `d` writing `out` instead of a direct kernel of fit `direct`:
/// the variant of the narrowest block that holds the outputs (the widest where none does),
/// as the px tiles go, if its [`winograd_fit`] beats `direct` (or whatever `direct` is where
/// `forced`), `None` where no variant fits the layer. By block, not by best fit: the rates are
/// each against the direct tile of their layers (8x8 for 8 outputs), which 16-output layers
/// do not share.
pub fn winograd_variant(
    d: ConvDims,
    channels: (usize, usize),
    out: Size,
    direct: f64,
    forced: bool,
) -> Option<&'static winograd::Variant> {
    if !winograd_fits(d, channels) {
        return None;
    }
    let all = winograd::VARIANTS.iter().copied();
    let holds = all
        .clone()
        .filter(|v| v.block >= d.cout)
        .min_by_key(|v| v.block);
    let v = holds.or_else(|| all.max_by_key(|v| v.block))?;
    (forced || winograd_fit(v, out, d.cout) > direct).then_some(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn conv(k: usize, stride: usize, cout: usize) -> ConvDims {
        ConvDims {
            kh: k,
            kw: k,
            stride,
            cout,
        }
    }

    /// The plain family (no subgroups) has no tile of more than 10 input columns a row, so
    /// layers fall back: 8x16 or 4x16 for 3x3 stride 1 (concats too), 4x16 at stride 2 (8
    /// outputs too), 8x8 for 1 to 8 outputs at stride 1, 8x32 for wide 1x1 layers.
    #[test]
    fn choose_picks_plain_twins_without_subgroups() {
        // (conv, input channels, output map, variant)
        #[rustfmt::skip]
        let cases = [
            (conv(3, 1, 64), (16, 0), (192, 320), "conv2d_px8c16_k3s1_plain"),
            (conv(3, 1, 64), (16, 8), (192, 320), "conv2d_px8c16_k3s1_plain"),
            (conv(3, 1, 64), (16, 0), (6, 10), "conv2d_px4c16_k3s1_plain"),
            (conv(3, 2, 32), (16, 0), (96, 160), "conv2d_px4c16_k3s2_plain"),
            (conv(3, 2, 8), (16, 0), (96, 160), "conv2d_px4c16_k3s2_plain"),
            (conv(3, 2, 16), (3, 0), (96, 160), "conv2d_px4c16_k3s2_c1_plain"),
            (conv(3, 1, 8), (16, 0), (96, 160), "conv2d_px8c8_k3s1_plain"),
            (conv(3, 1, 1), (16, 0), (96, 160), "conv2d_px8c8_k3s1_plain"),
            (conv(2, 1, 8), (8, 0), (96, 160), "conv2d_px8c8_k2s1_plain"),
            (conv(1, 1, 1), (16, 0), (112, 112), "conv2d_px8c8_k1s1_plain"),
            (conv(1, 1, 56), (16, 0), (7, 7), "conv2d_px8c32_k1s1_vec4_plain"),
        ];
        for (d, channels, (h, w), want) in cases {
            let got =
                px_variant(d, channels, Size { w, h }, None, false, Workload::Frames).unwrap();
            assert_eq!(got.kernel.name, want, "{d:?} over {channels:?}, {h}x{w}");
        }
        // No plain twin reads 7x7 at stride 2: the stem runs on the generic kernel there.
        assert!(!px_fits(conv(7, 2, 64), (3, 0), false));
        for v in conv_px::VARIANTS.iter().filter(|v| !v.subgroups) {
            let cols = (v.tile.pixels - 1) * v.stride + v.k;
            assert!(cols <= 10, "{} reads {cols} columns a row", v.kernel.name);
        }
    }

    /// The tiles layers get (the measured reason is in `px_fit`'s docs): for 3x3, 10 pixels
    /// on PyDNet's maps (widths 320 to 10), 16 for its concats on maps a multiple of 16 wide
    /// and for single inputs on widths 16 fits much better (64), the wider of two equal fits
    /// at stride 2; 8x8 and 32x4 for the narrow layers; 8x32 for 1x1 convs of more than 16
    /// outputs (a multiple of 4), else the width rule; scalar loads for 3 input channels.
    #[test]
    fn choose_picks_the_tile_that_fits_the_map() {
        // (conv, input channels (a concat where the second is not 0), output map, variant).
        // At stride 2, blocks of 32 waste too much of 16 or 48 outputs; 33 has no vec4 store.
        #[rustfmt::skip]
        let cases = [
            (conv(3, 1, 64), (16, 0), (192, 320), "conv2d_px10c16_k3s1_vec4"),
            (conv(3, 1, 64), (16, 8), (192, 320), "conv2d_px16c16_k3s1_vec4"),
            (conv(3, 1, 64), (16, 0), (48, 64), "conv2d_px16c16_k3s1_vec4"),
            (conv(3, 1, 64), (16, 0), (24, 40), "conv2d_px10c16_k3s1_vec4"),
            (conv(3, 1, 64), (16, 8), (24, 40), "conv2d_px10c16_k3s1_vec4"),
            (conv(3, 1, 64), (16, 0), (6, 10), "conv2d_px10c16_k3s1_vec4"),
            (conv(3, 1, 64), (16, 0), (8, 8), "conv2d_px8c16_k3s1"),
            (conv(3, 1, 64), (16, 0), (8, 4), "conv2d_px4c16_k3s1"),
            (conv(3, 2, 32), (16, 0), (96, 160), "conv2d_px5c32_k3s2_vec4"),
            (conv(3, 2, 32), (16, 0), (6, 10), "conv2d_px5c32_k3s2_vec4"),
            (conv(3, 2, 32), (16, 0), (8, 24), "conv2d_px5c32_k3s2_vec4"),
            (conv(3, 2, 16), (16, 0), (96, 160), "conv2d_px10c16_k3s2_vec4"),
            (conv(3, 2, 48), (16, 0), (6, 10), "conv2d_px10c16_k3s2_vec4"),
            (conv(3, 2, 16), (16, 0), (8, 24), "conv2d_px8c16_k3s2"),
            (conv(3, 2, 33), (16, 0), (96, 160), "conv2d_px8c16_k3s2"),
            (conv(3, 2, 32), (3, 0), (192, 320), "conv2d_px8c16_k3s2_c1"),
            (conv(7, 2, 64), (3, 0), (96, 320), "conv2d_px8c16_k7s2_c1"),
            (conv(7, 2, 64), (3, 0), (6, 11), "conv2d_px4c16_k7s2_c1"),
            (conv(7, 2, 8), (3, 0), (96, 320), "conv2d_px8c8_k7s2_c1"),
            (conv(3, 1, 8), (16, 0), (192, 320), "conv2d_px8c8_k3s1"),
            (conv(3, 1, 1), (16, 0), (192, 320), "conv2d_px32c4_k3s1"),
            (conv(1, 1, 32), (16, 0), (56, 56), "conv2d_px8c32_k1s1_vec4"),
            (conv(1, 1, 56), (16, 0), (7, 7), "conv2d_px8c32_k1s1_vec4"),
            (conv(1, 1, 16), (16, 0), (56, 56), "conv2d_px8c16_k1s1_vec4"),
            (conv(1, 1, 16), (16, 0), (28, 28), "conv2d_px4c16_k1s1_vec4"),
            (conv(1, 1, 18), (16, 0), (56, 56), "conv2d_px8c16_k1s1"),
        ];
        for (d, channels, (h, w), want) in cases {
            let got = px_variant(d, channels, Size { w, h }, None, true, Workload::Frames).unwrap();
            assert_eq!(got.kernel.name, want, "{d:?} over {channels:?}, {h}x{w}");
        }
        // A forced tile without a variant for the layer falls back.
        let forced = px_variant(
            conv(1, 1, 32),
            (16, 0),
            Size { w: 56, h: 56 },
            Some(PX16C16),
            true,
            Workload::Frames,
        );
        assert_eq!(forced.unwrap().kernel.name, "conv2d_px4c16_k1s1");
    }

    /// Winograd on maps it fills (PyDNet's 24x40 and up), not from 12x20 down (the direct
    /// 10x16 kernel's fit there is 1): the measured choices (see the docs of `VARIANTS`).
    #[test]
    fn choose_takes_winograd_where_it_measured_faster() {
        let pick = |cout, h, w| {
            winograd_variant(conv(3, 1, cout), (16, 0), Size { w, h }, 1.0, false)
                .map(|v| v.kernel.name)
        };
        assert_eq!(pick(64, 192, 320), Some("conv2d_winograd_t4c32"));
        assert_eq!(pick(32, 48, 80), Some("conv2d_winograd_t4c32"));
        assert_eq!(pick(96, 24, 40), Some("conv2d_winograd_t4c32"));
        assert_eq!(pick(64, 12, 20), None);
        assert_eq!(pick(192, 6, 10), None);
        // 8 outputs on their own block, where it fills the map (the direct 8x8 tile's fit is
        // 0.92); a 16-output layer stays direct (conv1b 6.7-7.1 ms direct against 7.4-8.2 ms
        // on 32 channels and 7.0-7.2 on 8).
        let narrow = |h, w| {
            let d = px_fit(PX8C8, 1, false, Size { w, h }, 8);
            winograd_variant(conv(3, 1, 8), (16, 0), Size { w, h }, d, false).map(|v| v.kernel.name)
        };
        assert_eq!(narrow(192, 320), Some("conv2d_winograd_t4c8"));
        assert_eq!(narrow(48, 80), Some("conv2d_winograd_t4c8"));
        assert_eq!(narrow(24, 40), None);
        assert_eq!(pick(16, 192, 320), None);
        // Odd and 3-channel layers stay direct.
        assert_eq!(pick(18, 192, 320), None);
        assert!(
            winograd_variant(conv(3, 1, 64), (3, 0), Size { w: 320, h: 192 }, 1.0, false).is_none()
        );
        // Forced, the variant runs even where the direct kernel fits better.
        let forced = winograd_variant(conv(3, 1, 64), (16, 0), Size { w: 10, h: 6 }, 1.0, true);
        assert_eq!(forced.map(|v| v.tiles), Some(4));
    }

    /// For one image the 3x3 layers take fewer tiles: 8x8 up to 8 outputs (not 32x4), 10x16,
    /// 8x16 or 4x16 above (not 16x16 or 5x32), the 3-channel input's 8x16 as before; a
    /// forced tile still wins, and other kernel sizes keep the frame rules.
    #[test]
    fn one_image_plans_take_fewer_tiles() {
        let caps = super::super::tests::lavapipe();
        #[rustfmt::skip]
        let cases = [
            // (conv, input channels, output map, frames, one image)
            (conv(3, 1, 1), (16, 0), (192, 320), "conv2d_px32c4_k3s1", "conv2d_px8c8_k3s1"),
            (conv(3, 1, 64), (16, 8), (192, 320), "conv2d_px16c16_k3s1_vec4", "conv2d_px10c16_k3s1_vec4"),
            (conv(3, 2, 64), (16, 0), (24, 40), "conv2d_px5c32_k3s2_vec4", "conv2d_px10c16_k3s2_vec4"),
            (conv(3, 2, 16), (3, 0), (96, 160), "conv2d_px8c16_k3s2_c1", "conv2d_px8c16_k3s2_c1"),
            (conv(3, 1, 16), (16, 0), (6, 10), "conv2d_px10c16_k3s1_vec4", "conv2d_px10c16_k3s1_vec4"),
            (conv(1, 1, 32), (16, 0), (56, 56), "conv2d_px8c32_k1s1_vec4", "conv2d_px8c32_k1s1_vec4"),
        ];
        for (d, (c0, c1), (h, w), frames, one) in cases {
            let shapes = [
                crate::Shape {
                    h: 2 * h,
                    w: 2 * w,
                    c: c0,
                },
                crate::Shape {
                    h: 2 * h,
                    w: 2 * w,
                    c: c1,
                },
            ];
            let layer = Layer {
                inputs: &shapes[..1 + (c1 > 0) as usize],
                output: crate::Shape { h, w, c: d.cout },
                adjacent: false,
            };
            for (workload, want) in [(Workload::Frames, frames), (Workload::OneImage, one)] {
                let opts = GpuOptions {
                    workload,
                    winograd: Some(false),
                    ..Default::default()
                };
                let policy = Policy::new(&caps, &opts).unwrap();
                let got = plan(d, &layer, &policy, &opts).kernel().name;
                assert_eq!(got, want, "{d:?} over {c0}+{c1} to {h}x{w}, {workload:?}");
            }
        }
        let forced = GpuOptions {
            workload: Workload::OneImage,
            conv_tile: Some(PX16C16),
            ..Default::default()
        };
        let shapes = [crate::Shape {
            h: 192,
            w: 320,
            c: 16,
        }];
        let layer = Layer {
            inputs: &shapes,
            output: crate::Shape {
                h: 192,
                w: 320,
                c: 64,
            },
            adjacent: false,
        };
        let policy = Policy::new(&caps, &forced).unwrap();
        let got = plan(conv(3, 1, 64), &layer, &policy, &forced).kernel().name;
        assert_eq!(got, "conv2d_px16c16_k3s1_vec4");
    }

    /// The whole rule on lavapipe: Winograd for a big 3x3 layer by default, not for one
    /// image (the workload hint), not where a tile is forced, and not for a concat whose
    /// inputs do not share one binding; the generic kernel on a GPU.
    #[test]
    fn plans_follow_the_workload_the_forced_tile_and_the_placement() {
        let caps = super::super::tests::lavapipe();
        let shapes = [crate::Shape {
            h: 192,
            w: 320,
            c: 16,
        }];
        let out = crate::Shape {
            h: 192,
            w: 320,
            c: 64,
        };
        let layer = Layer {
            inputs: &shapes,
            output: out,
            adjacent: false,
        };
        let run = |layer: &Layer, opts: GpuOptions| {
            let policy = Policy::new(&caps, &opts).unwrap();
            plan(conv(3, 1, 64), layer, &policy, &opts).kernel().name
        };
        let frames = GpuOptions::default();
        assert_eq!(run(&layer, frames), "conv2d_winograd_t4c32");
        let one = GpuOptions {
            workload: Workload::OneImage,
            ..frames
        };
        assert_eq!(run(&layer, one), "conv2d_px10c16_k3s1_vec4");
        let tile = GpuOptions {
            conv_tile: Some(PX8C16),
            ..frames
        };
        assert_eq!(run(&layer, tile), "conv2d_px8c16_k3s1");
        let two = [shapes[0], crate::Shape { c: 8, ..shapes[0] }];
        let concat = Layer {
            inputs: &two,
            ..layer
        };
        assert_eq!(run(&concat, frames), "conv2d_px16c16_k3s1_vec4");
        let adjacent = Layer {
            adjacent: true,
            ..concat
        };
        assert_eq!(run(&adjacent, frames), "conv2d_winograd_t4c32");
        let generic = GpuOptions {
            conv_kernel: Some(super::super::ConvKernel::Generic),
            ..frames
        };
        assert_eq!(run(&layer, generic), "conv2d_subgroup");
    }
}
