//! Driver and generator of `shaders/conv2d_px*.wgsl`: the 3x3, 2x2 and 1x1 convs for CPU
//! adapters whose subgroups are 8 lanes (lavapipe). On such adapters every storage load and
//! shuffle is a loop over the SIMD lanes, so the kernels are built around loads per FMA:
//!
//! - one invocation computes a [`Tile`] of output pixels along x times output channels (a
//!   block), in named vec4 accumulators;
//! - per kernel row and group of 4 input channels it loads the input columns the tile's
//!   pixels share once and reuses each for every tap and channel;
//! - weights are repacked at load per block as `[block][tap][cin][block]`, so a subgroup's
//!   lanes share one block: the subgroup loads a tap's vec4s for 4 input channels with one or
//!   two loads (lane l takes vec4 l and l + 8) and hands each vec4 out with
//!   `subgroupBroadcast(v, constant lane)`, an extract and a splat, each feeding one FMA per
//!   pixel of the tile;
//! - the FMAs are ordered two accumulators at a time through every tap of the row, so a pair
//!   stays in registers while the broadcast weights and input columns are read from the
//!   stack (about 5% faster than tap by tap on llvmpipe, and what lets 32 accumulators beat
//!   16: PyDNet 640x384 500 -> 430 ms).
//!
//! CPU adapters without 8-lane subgroups (the browser's SwiftShader) get plain twins of the
//! narrower tiles (`_plain`): every lane loads the block's weight vec4s itself.
//!
//! WGSL wants the broadcast lane as a constant, and llvmpipe does not unroll loops, so the
//! unrolled body is generated here; the files in `shaders/` are its output, checked by a test.

use super::conv2d::{BINDINGS, Conv2dParams, ConvLaunch, PARAMS_WGSL, launch_conv};
use super::{Dispatch, KernelFactory, TensorRef};
use crate::error::Result;
use crate::gpu::shader::{EPILOGUE, Kernel, STORAGE, UniformParams};
use crate::ops::Conv2d;
use crate::tensor::Size;
use crate::wgsl;

/// The subgroup size the kernels are generated for.
pub const LANES: u32 = 8;
/// Accumulators updated together through a kernel row's taps (see the module docs).
const GROUP: usize = 2;
/// One subgroup (one job) per workgroup: lavapipe hands workgroups to its threads, so small
/// maps (6x10, 36 jobs) balance better over the cores than with 8 jobs a workgroup
/// (PyDNet's 6x10 layers 20-40% faster, the big ones unchanged).
const WORKGROUP: usize = LANES as usize;

/// What one invocation computes: `pixels` output pixels along x times `block` output
/// channels, `pixels * block / 4` named vec4 accumulators.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tile {
    /// Output pixels along x.
    pub pixels: usize,
    /// Output channels (a block; the weights are repacked per block).
    pub block: usize,
}

impl Tile {
    /// The tiles there are kernels for.
    pub const ALL: [Tile; 8] = [
        PX16C16, PX10C16, PX8C32, PX5C32, PX8C16, PX4C16, PX8C8, PX32C4,
    ];
}

impl std::fmt::Display for Tile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.pixels, self.block)
    }
}

impl std::str::FromStr for Tile {
    type Err = String;

    /// `PIXELSxCHANNELS`, one of [`Tile::ALL`].
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Tile::ALL
            .into_iter()
            .find(|t| t.to_string() == s)
            .ok_or_else(|| {
                let all: Vec<String> = Tile::ALL.iter().map(Tile::to_string).collect();
                format!("expected one of {} (pixels x channels)", all.join(", "))
            })
    }
}

/// 16 pixels x 16 channels (64 accumulators): 3x3 stride-1 layers over a concat (PyDNet's
/// disp-3), and over one input where 16 pixels fit the width much better than 10.
pub const PX16C16: Tile = Tile {
    pixels: 16,
    block: 16,
};
/// 10 pixels x 16 channels (40 accumulators): the other 3x3 layers on maps 10 fits (all of
/// PyDNet's, 320 to 10 wide: a 6x10 map is 6 cells, not 18 of 4 pixels), at stride 2 those
/// whose outputs fill blocks of 32 badly (16, 48).
pub const PX10C16: Tile = Tile {
    pixels: 10,
    block: 16,
};
/// 8 pixels x 32 channels (64 accumulators): 1x1 layers of more than 16 outputs, a multiple
/// of 4. A 1x1 conv reuses an input load only across the block's channels (there are no
/// taps to share it), so the wider block halves its input loads per FMA: every FastDepth
/// pointwise layer of 56-512 outputs 10-32% faster than on 8x16 or 4x16.
pub const PX8C32: Tile = Tile {
    pixels: 8,
    block: 32,
};
/// 5 pixels x 32 channels (40 accumulators): 3x3 stride-2 layers of more than 16 outputs.
/// At stride 2 the input columns cost most (11 a row for 5 pixels, 21 for 10), and the wider
/// block halves them per FMA for twice the broadcasts: PyDNet's conv2a..conv6a in 5-23% less
/// time than on 10x16 (ABBA; conv2a 47-48% -> 61-63% of the roof). At stride 1 it is 5-15%
/// slower than 10x16 on every PyDNet layer, so it has no stride-1 kernel.
pub const PX5C32: Tile = Tile {
    pixels: 5,
    block: 32,
};
/// 8 pixels x 16 channels: 1x1 layers of 9-16 outputs and 2x2 layers of more than 8 on maps
/// at least 40 wide, 3x3 ones on maps 8 fits better than 10 or 16.
pub const PX8C16: Tile = Tile {
    pixels: 8,
    block: 16,
};
/// 4 pixels x 16 channels: layers of more than 8 outputs on narrow maps the wider tiles
/// fit badly (FastDepth's 1x1 convs on 28, 14 and 7), and the fallback tile.
pub const PX4C16: Tile = Tile {
    pixels: 4,
    block: 16,
};
/// 8 pixels x 8 channels: layers of 5 to 8 outputs (PyDNet's last estimator convs and
/// upsamplers) without padded channels.
pub const PX8C8: Tile = Tile {
    pixels: 8,
    block: 8,
};
/// 32 pixels x 4 channels: layers of up to 4 outputs (PyDNet's 1-output head), each
/// broadcast weight feeding 32 FMAs.
pub const PX32C4: Tile = Tile {
    pixels: 32,
    block: 4,
};

/// One generated kernel: what it computes and where its WGSL is.
#[derive(Clone, Copy, Debug)]
pub struct Variant {
    /// Pixels x output channels per invocation.
    pub tile: Tile,
    /// Kernel size (square).
    pub k: usize,
    /// Stride.
    pub stride: usize,
    /// Writes whole vec4s (layers whose outputs are a multiple of 4), not one float per
    /// channel: a lane loop per vec4 instead of per float (FastDepth's 1x1 convs ~10%).
    pub vec4_out: bool,
    /// Reads one input channel per load (inputs whose channels are not a multiple of 4, the
    /// networks' 3-channel images), not a vec4 of 4.
    pub scalar_in: bool,
    /// Shares the weights by subgroup broadcasts (adapters with 8-lane subgroups), not by
    /// every lane loading them itself (the plain twins, for CPU adapters without them: the
    /// browser's SwiftShader).
    pub subgroups: bool,
    /// The kernel.
    pub kernel: &'static Kernel,
    /// Its file in `shaders/`.
    pub file: &'static str,
}

macro_rules! px_kernels {
    ($($id:ident: $name:literal, $file:literal, $tile:ident, $k:literal, $s:literal, $v4:literal, $sc:literal, $sg:literal;)*) => {
        $(
            #[doc = concat!("`shaders/", $file, "`: ", stringify!($k), "x", stringify!($k),
                " stride ", stringify!($s), " on the [`", stringify!($tile), "`] tile.")]
            pub static $id: Kernel = Kernel {
                name: $name,
                parts: &[STORAGE, EPILOGUE, wgsl!($file)],
                bindings: BINDINGS,
                params: Some(Conv2dParams::LAYOUT),
                subgroups: $sg,
            };
        )*
        /// The generated variants.
        pub const VARIANTS: &[Variant] = &[
            $(Variant {
                tile: $tile, k: $k, stride: $s, vec4_out: $v4, scalar_in: $sc, subgroups: $sg,
                kernel: &$id, file: $file,
            },)*
        ];
    };
}

px_kernels! {
    PX8C16_K3S1: "conv2d_px8c16_k3s1", "conv2d_px8c16_k3s1.wgsl", PX8C16, 3, 1, false, false, true;
    PX8C16_K3S2: "conv2d_px8c16_k3s2", "conv2d_px8c16_k3s2.wgsl", PX8C16, 3, 2, false, false, true;
    PX8C16_K2S1: "conv2d_px8c16_k2s1", "conv2d_px8c16_k2s1.wgsl", PX8C16, 2, 1, false, false, true;
    PX8C16_K1S1: "conv2d_px8c16_k1s1", "conv2d_px8c16_k1s1.wgsl", PX8C16, 1, 1, false, false, true;
    PX8C16_K1S1_VEC4: "conv2d_px8c16_k1s1_vec4", "conv2d_px8c16_k1s1_vec4.wgsl", PX8C16, 1, 1, true, false, true;
    PX4C16_K3S1: "conv2d_px4c16_k3s1", "conv2d_px4c16_k3s1.wgsl", PX4C16, 3, 1, false, false, true;
    PX4C16_K3S2: "conv2d_px4c16_k3s2", "conv2d_px4c16_k3s2.wgsl", PX4C16, 3, 2, false, false, true;
    PX4C16_K2S1: "conv2d_px4c16_k2s1", "conv2d_px4c16_k2s1.wgsl", PX4C16, 2, 1, false, false, true;
    PX4C16_K1S1: "conv2d_px4c16_k1s1", "conv2d_px4c16_k1s1.wgsl", PX4C16, 1, 1, false, false, true;
    PX4C16_K1S1_VEC4: "conv2d_px4c16_k1s1_vec4", "conv2d_px4c16_k1s1_vec4.wgsl", PX4C16, 1, 1, true, false, true;
    PX8C8_K3S1: "conv2d_px8c8_k3s1", "conv2d_px8c8_k3s1.wgsl", PX8C8, 3, 1, false, false, true;
    PX8C8_K3S2: "conv2d_px8c8_k3s2", "conv2d_px8c8_k3s2.wgsl", PX8C8, 3, 2, false, false, true;
    PX8C8_K2S1: "conv2d_px8c8_k2s1", "conv2d_px8c8_k2s1.wgsl", PX8C8, 2, 1, false, false, true;
    PX8C8_K1S1: "conv2d_px8c8_k1s1", "conv2d_px8c8_k1s1.wgsl", PX8C8, 1, 1, false, false, true;
    PX8C8_K1S1_VEC4: "conv2d_px8c8_k1s1_vec4", "conv2d_px8c8_k1s1_vec4.wgsl", PX8C8, 1, 1, true, false, true;
    PX32C4_K3S1: "conv2d_px32c4_k3s1", "conv2d_px32c4_k3s1.wgsl", PX32C4, 3, 1, false, false, true;
    PX32C4_K1S1: "conv2d_px32c4_k1s1", "conv2d_px32c4_k1s1.wgsl", PX32C4, 1, 1, false, false, true;
    PX8C16_K3S2_C1: "conv2d_px8c16_k3s2_c1", "conv2d_px8c16_k3s2_c1.wgsl", PX8C16, 3, 2, false, true, true;
    PX4C16_K3S2_C1: "conv2d_px4c16_k3s2_c1", "conv2d_px4c16_k3s2_c1.wgsl", PX4C16, 3, 2, false, true, true;
    PX8C8_K3S2_C1: "conv2d_px8c8_k3s2_c1", "conv2d_px8c8_k3s2_c1.wgsl", PX8C8, 3, 2, false, true, true;
    PX16C16_K3S1_VEC4: "conv2d_px16c16_k3s1_vec4", "conv2d_px16c16_k3s1_vec4.wgsl", PX16C16, 3, 1, true, false, true;
    PX10C16_K3S1_VEC4: "conv2d_px10c16_k3s1_vec4", "conv2d_px10c16_k3s1_vec4.wgsl", PX10C16, 3, 1, true, false, true;
    PX10C16_K3S2_VEC4: "conv2d_px10c16_k3s2_vec4", "conv2d_px10c16_k3s2_vec4.wgsl", PX10C16, 3, 2, true, false, true;
    PX8C32_K1S1_VEC4: "conv2d_px8c32_k1s1_vec4", "conv2d_px8c32_k1s1_vec4.wgsl", PX8C32, 1, 1, true, false, true;
    PX5C32_K3S2_VEC4: "conv2d_px5c32_k3s2_vec4", "conv2d_px5c32_k3s2_vec4.wgsl", PX5C32, 3, 2, true, false, true;
    // The plain twins: only tiles of at most 10 input columns a row. SwiftShader's compiler
    // (Subzero) ran out of memory (over 12 GB) on every px kernel of 17 or more, and took
    // 7.4 s to compile a 10x16 twin (12 columns) against 1.0 s for 8x16, for 11% more speed.
    PX8C16_K3S1_PLAIN: "conv2d_px8c16_k3s1_plain", "conv2d_px8c16_k3s1_plain.wgsl", PX8C16, 3, 1, false, false, false;
    PX8C16_K2S1_PLAIN: "conv2d_px8c16_k2s1_plain", "conv2d_px8c16_k2s1_plain.wgsl", PX8C16, 2, 1, false, false, false;
    PX8C16_K1S1_PLAIN: "conv2d_px8c16_k1s1_plain", "conv2d_px8c16_k1s1_plain.wgsl", PX8C16, 1, 1, false, false, false;
    PX8C16_K1S1_VEC4_PLAIN: "conv2d_px8c16_k1s1_vec4_plain", "conv2d_px8c16_k1s1_vec4_plain.wgsl", PX8C16, 1, 1, true, false, false;
    PX4C16_K3S1_PLAIN: "conv2d_px4c16_k3s1_plain", "conv2d_px4c16_k3s1_plain.wgsl", PX4C16, 3, 1, false, false, false;
    PX4C16_K3S2_PLAIN: "conv2d_px4c16_k3s2_plain", "conv2d_px4c16_k3s2_plain.wgsl", PX4C16, 3, 2, false, false, false;
    PX4C16_K2S1_PLAIN: "conv2d_px4c16_k2s1_plain", "conv2d_px4c16_k2s1_plain.wgsl", PX4C16, 2, 1, false, false, false;
    PX4C16_K1S1_PLAIN: "conv2d_px4c16_k1s1_plain", "conv2d_px4c16_k1s1_plain.wgsl", PX4C16, 1, 1, false, false, false;
    PX4C16_K1S1_VEC4_PLAIN: "conv2d_px4c16_k1s1_vec4_plain", "conv2d_px4c16_k1s1_vec4_plain.wgsl", PX4C16, 1, 1, true, false, false;
    PX4C16_K3S2_C1_PLAIN: "conv2d_px4c16_k3s2_c1_plain", "conv2d_px4c16_k3s2_c1_plain.wgsl", PX4C16, 3, 2, false, true, false;
    PX8C8_K3S1_PLAIN: "conv2d_px8c8_k3s1_plain", "conv2d_px8c8_k3s1_plain.wgsl", PX8C8, 3, 1, false, false, false;
    PX8C8_K2S1_PLAIN: "conv2d_px8c8_k2s1_plain", "conv2d_px8c8_k2s1_plain.wgsl", PX8C8, 2, 1, false, false, false;
    PX8C8_K1S1_PLAIN: "conv2d_px8c8_k1s1_plain", "conv2d_px8c8_k1s1_plain.wgsl", PX8C8, 1, 1, false, false, false;
    PX8C8_K1S1_VEC4_PLAIN: "conv2d_px8c8_k1s1_vec4_plain", "conv2d_px8c8_k1s1_vec4_plain.wgsl", PX8C8, 1, 1, true, false, false;
    PX8C32_K1S1_VEC4_PLAIN: "conv2d_px8c32_k1s1_vec4_plain", "conv2d_px8c32_k1s1_vec4_plain.wgsl", PX8C32, 1, 1, true, false, false;
}

/// True when the kernels of one family (broadcast by `subgroups` of [`LANES`] lanes, or the
/// plain twins) run `p` over inputs of `c0` and `c1` channels.
pub fn fits(p: &Conv2d, channels: (usize, usize), subgroups: bool) -> bool {
    // Any map size will do: every (kernel size, stride, input loads) of a family has the 4x16
    // fallback tile (a test below), so a layer that fits at one size fits at all.
    p.kh == p.kw && choose(p, channels, Size { w: 1, h: 1 }, None, subgroups).is_some()
}

/// The variant of the family (`subgroups` or plain) for the conv `p` over inputs of `c0` and
/// `c1` channels writing a map of `out`, if one fits: `forced` tile where it has a variant for
/// the kernel size and stride,
/// else by the rules measured on lavapipe (PyDNet 640x384, same sitting, see the README): the
/// narrowest block that holds the outputs; for 3x3 layers of more than 8 outputs the tile of
/// best [`fit`] (16, 10 or 8 pixels of 16 channels, 5 of 32 at stride 2), for 1x1 layers of
/// more than 16 [`PX8C32`], for the others 8 pixels on maps at least 40 wide; vec4 stores
/// where the outputs are a multiple of 4, scalar input loads where the inputs are not; a tile
/// the family lacks falls back to 8x8 (up to 8 outputs), then 4x16.
pub fn choose(
    p: &Conv2d,
    (c0, c1): (usize, usize),
    out: Size,
    forced: Option<Tile>,
    subgroups: bool,
) -> Option<&'static Variant> {
    let scalar_in = !(c0.is_multiple_of(4) && c1.is_multiple_of(4));
    let vec4 = p.cout.is_multiple_of(4);
    let variant = |tile: Tile, vec4_out: bool| {
        VARIANTS.iter().find(|v| {
            (v.tile, v.k, v.stride, v.vec4_out, v.scalar_in, v.subgroups)
                == (tile, p.kw, p.stride, vec4_out, scalar_in, subgroups)
        })
    };
    let exists = |tile: Tile| {
        variant(tile, vec4)
            .or_else(|| variant(tile, false))
            .is_some()
    };
    let preferred = if let Some(tile) = forced {
        tile
    } else if p.cout <= 4 {
        PX32C4
    } else if p.cout <= 8 {
        PX8C8
    } else if p.kw == 3 {
        [PX16C16, PX10C16, PX5C32, PX8C16, PX4C16]
            .into_iter()
            .filter(|&t| exists(t))
            .map(|t| (t, fit(t, p.stride, c1 > 0, out, p.cout)))
            // The first of equals: the wider tile.
            .fold(None, |best: Option<(Tile, f64)>, c| match best {
                Some(b) if b.1 >= c.1 => Some(b),
                _ => Some(c),
            })
            .map_or(PX4C16, |(t, _)| t)
    } else if p.kw == 1 && p.cout > 16 && vec4 {
        PX8C32
    } else if out.w >= 40 {
        PX8C16
    } else {
        PX4C16
    };
    let fallback = if p.cout <= 8 { PX8C8 } else { PX4C16 };
    [
        (preferred, vec4),
        (preferred, false),
        (fallback, false),
        (PX4C16, false),
    ]
    .into_iter()
    .find_map(|(tile, vec4_out)| variant(tile, vec4_out))
}

/// How well `tile` runs a 3x3 layer at `stride` (over two inputs where `concat`) writing
/// `cout` channels of `out`: its rate on maps and channel counts it divides (relative,
/// measured on PyDNet 640x384 with each tile forced, same sitting: stride 1 over one input
/// 10x16 / 16x16 / 8x16 / 4x16 at about 1 / 0.96 / 0.92 / 0.8, over a concat 16x16 1.06;
/// stride 2 5x32 1.15 (1.13-1.20 on conv2a..conv5a), 8x16 and 10x16 1, 4x16 0.8) times the
/// share of its pixels, lanes and channels that are outputs (a 6x10 map is 18 cells of 4
/// pixels for 24 lanes, 12 pixels a row computed for 10: 0.63; one cell of 10 a row: 6 cells
/// for 8 lanes, 0.75; 48 outputs on blocks of 32: 0.75).
pub fn fit(tile: Tile, stride: usize, concat: bool, out: Size, cout: usize) -> f64 {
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
    let lanes = cells as f64 / cells.next_multiple_of(LANES as usize) as f64;
    let channels = cout as f64 / cout.next_multiple_of(tile.block) as f64;
    rate * pixels * lanes * channels
}

/// The WGSL of the `k x k` kernel at `stride` for `tile`, unrolled over taps, pixels, channels.
pub fn source(v: &Variant) -> String {
    let Variant {
        tile: Tile { pixels, block },
        k,
        stride,
        vec4_out,
        scalar_in,
        subgroups,
        ..
    } = *v;
    // Input channels read per load: a vec4, or one float where the channels are not a
    // multiple of 4 (3-channel images).
    let cg = if scalar_in { 1 } else { 4 };
    // (the f32 type computed in, the storage alias of storage.wgsl, components).
    let (in_ty, in_st, comps): (&str, &str, &[&str]) = if scalar_in {
        ("f32", "st", &[""])
    } else {
        ("vec4<f32>", "st4", &[".x", ".y", ".z", ".w"])
    };
    // vec4 accumulators per pixel, and weight vec4s per tap and group of input channels,
    // which the subgroup loads with `loads` loads (lane l takes vec4 l, l + 8, ...).
    let (quads, wvecs) = (block / 4, cg * block / 4);
    let loads = wvecs.div_ceil(LANES as usize);
    // Fewer than 8 weight vec4s a tap (a block of 4, or one input channel): the lanes past
    // them load a copy of the last.
    let lane_ix = if wvecs < LANES as usize {
        format!("min(lane, {}u)", wvecs - 1)
    } else {
        "lane".to_string()
    };
    let cols = (pixels - 1) * stride + k;
    let mut s = String::new();
    let mut line = |t: &str| {
        s.push_str(t);
        s.push('\n');
    };
    let (adapters, shared) = if subgroups {
        (
            "adapters with 8-lane subgroups",
            "loaded once per subgroup and broadcast",
        )
    } else {
        (
            "CPU adapters without 8-lane subgroups",
            "loaded by each lane itself",
        )
    };
    line(&format!(
        "// GENERATED by src/gpu/kernels/conv2d_px4.rs (`source` of the {} variant); do not edit:\n\
         // a test checks this file against the generator (WGDEPTH_BLESS=1 cargo test rewrites it).\n\
         // {k}x{k} conv, stride {stride}, for {adapters}: {pixels} output pixels\n\
         // along x times {block} output channels per invocation, input columns shared by the taps,\n\
         // weights [block][tap][cin][{block}] {shared}. Requires\n\
         // epilogue.wgsl.\n",
        v.kernel.name
    ));
    line(
        "// False where the layer reads one input: the loop over the second input's channels is\n\
         // then compiled out (an empty loop still cost 19% of a 16-channel layer on llvmpipe).\n\
         override CONCAT: bool = true;\n",
    );
    line(PARAMS_WGSL);
    line("@group(0) @binding(0) var<uniform> p: Params;");
    line(&format!(
        "@group(0) @binding(1) var<storage, read> in0: array<{in_st}>;"
    ));
    line(&format!(
        "@group(0) @binding(2) var<storage, read> in1: array<{in_st}>;"
    ));
    line("@group(0) @binding(3) var<storage, read> wts: array<st4>;");
    line("@group(0) @binding(4) var<storage, read> bias: array<st4>;");
    line(&format!(
        "@group(0) @binding(5) var<storage, read_write> dst: array<{}>;\n",
        if vec4_out { "st4" } else { "st" }
    ));
    let accs: Vec<String> = (0..pixels)
        .flat_map(|px| (0..quads).map(move |j| format!("a{px}_{j}")))
        .collect();
    line(&format!(
        "var<private> {}: vec4<f32>;\n",
        accs.join(": vec4<f32>;\nvar<private> ")
    ));
    // The weight vec4s between taps: the block's vec4s per input channel group times the
    // groups of both inputs; a per-dispatch value the tap functions read.
    line("var<private> tap_stride: u32;\n");
    // One group of 4 input channels of `src` for kernel row ky: load the shared columns,
    // then every tap.
    line(
        "// Adds the taps of kernel row ky for input-channel group g of src into the accumulators.",
    );
    for (name, c) in [("in0", "p.c0"), ("in1", "p.c1")] {
        let c4 = format!("{c} / {cg}u");
        line(&format!(
            "fn taps_{name}(lane: u32, row: u32, y_ok: bool, x_start: i32, g: u32, wbase: u32) {{"
        ));
        line(&format!("    let c4 = {c4};"));
        for c in 0..cols {
            line(&format!(
                "    let ix{c} = x_start + {c};\n    let x{c} = select({in_ty}(0.0), {in_ty}({name}[(row + u32(clamp(ix{c}, 0, i32(p.in_w) - 1))) * c4 + g]), y_ok && ix{c} >= 0 && ix{c} < i32(p.in_w));"
            ));
        }
        // Every broadcast first, then the FMAs accumulator pair by accumulator pair, so
        // each pair stays in registers through its taps.
        for kx in 0..k {
            if !subgroups {
                // The plain twins: every lane loads each weight vec4 itself.
                for n in 0..cg * quads {
                    let (c, j) = (n / quads, n % quads);
                    line(&format!(
                        "    let v{kx}{c}_{j} = vec4<f32>(wts[wbase + {kx}u * tap_stride + {n}u]);"
                    ));
                }
                continue;
            }
            for l in 0..loads {
                line(&format!(
                    "    let w{kx}_{l} = vec4<f32>(wts[wbase + {kx}u * tap_stride + {}u + {lane_ix}]);",
                    l * LANES as usize
                ));
            }
            for c in 0..cg {
                for j in 0..quads {
                    let v = c * quads + j;
                    let (l, lane) = (v / LANES as usize, v % LANES as usize);
                    line(&format!(
                        "    let v{kx}{c}_{j} = subgroupBroadcast(w{kx}_{l}, {lane}u);"
                    ));
                }
            }
        }
        for px in 0..pixels {
            for jp in (0..quads).step_by(GROUP) {
                for kx in 0..k {
                    let col = px * stride + kx;
                    for (c, comp) in comps.iter().enumerate() {
                        for j in jp..(jp + GROUP).min(quads) {
                            line(&format!(
                                "    a{px}_{j} = fma(vec4<f32>(x{col}{comp}), v{kx}{c}_{j}, a{px}_{j});"
                            ));
                        }
                    }
                }
            }
        }
        line("}\n");
    }
    line(&format!("@compute @workgroup_size({WORKGROUP})"));
    line(
        "fn main(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {",
    );
    if subgroups {
        line(
            "    // All invocations are active here, so the exclusive count is the subgroup lane.",
        );
        line("    let lane = subgroupExclusiveAdd(1u);");
    } else {
        line(&format!(
            "    // A workgroup of {LANES} invocations takes one job, a cell each."
        ));
        line("    let lane = li;");
    }
    line(&format!(
        "    // Each subgroup takes one job: {LANES} cells (a lane each) for one block of {block} output\n    // channels, so its lanes share the block's weights, and a small map (7x7: 14 cells)\n    // leaves no lanes of the workgroup idle. The subgroup's index comes from its first lane."
    ));
    if subgroups {
        line(&format!(
            "    let sg = subgroupBroadcastFirst(li) / {LANES}u;"
        ));
    } else {
        line("    let sg = 0u;");
    }
    line(&format!(
        "    let xblocks = (p.out_w + {}u) / {pixels}u;",
        pixels - 1
    ));
    line("    let cells = p.out_h * xblocks;");
    line(&format!(
        "    let groups = (cells + {}u) / {LANES}u;",
        LANES - 1
    ));
    line(&format!("    let jobs = groups * (p.groups4 / {quads}u);"));
    line(&format!(
        "    let job_raw = (wid.x + wid.z * nwg.x) * {}u + sg;",
        WORKGROUP as u32 / LANES
    ));
    line("    let job = min(job_raw, jobs - 1u);");
    line("    let block = job / groups;");
    line(&format!(
        "    let cell_raw = (job % groups) * {LANES}u + lane;"
    ));
    line("    let cell = min(cell_raw, cells - 1u);");
    line("    let oy = cell / xblocks;");
    line(&format!("    let ox0 = (cell % xblocks) * {pixels}u;"));
    line(&format!("    tap_stride = (p.c0 + p.c1) * {quads}u;"));
    for px in 0..pixels {
        for j in 0..quads {
            line(&format!(
                "    a{px}_{j} = vec4<f32>(bias[block * {quads}u + {j}u]);"
            ));
        }
    }
    line(&format!(
        "    let ix0 = i32(ox0 * {stride}u) - i32(p.pad_left);"
    ));
    line(&format!("    for (var ky = 0u; ky < {k}u; ky++) {{"));
    line(&format!(
        "        let iy = i32(oy * {stride}u + ky) - i32(p.pad_top);"
    ));
    line("        let y_ok = iy >= 0 && iy < i32(p.in_h);");
    line("        let row = u32(clamp(iy, 0, i32(p.in_h) - 1)) * p.in_w;");
    line(&format!(
        "        // Taps of row ky start at (block * {} + ky * {k}) * tap_stride vec4s.",
        k * k
    ));
    line(&format!(
        "        let tap0 = (block * {}u + ky * {k}u) * tap_stride;",
        k * k
    ));
    line(&format!(
        "        for (var g = 0u; g < p.c0 / {cg}u; g++) {{"
    ));
    line(&format!(
        "            taps_in0(lane, row, y_ok, ix0, g, tap0 + g * {wvecs}u);"
    ));
    line("        }");
    line("        if (CONCAT) {");
    line(&format!(
        "            for (var g = 0u; g < p.c1 / {cg}u; g++) {{"
    ));
    line(&format!(
        "                taps_in1(lane, row, y_ok, ix0, g, tap0 + (p.c0 / {cg}u + g) * {wvecs}u);"
    ));
    line("            }");
    line("        }");
    line("    }");
    line("    if (job_raw >= jobs || cell_raw >= cells) {");
    line("        return;");
    line("    }");
    for px in 0..pixels {
        line(&format!("    if (ox0 + {px}u < p.out_w) {{"));
        line(&format!(
            "        let o = (oy * p.out_w + ox0 + {px}u) * p.cout;"
        ));
        for j in 0..quads {
            line(&format!(
                "        store(o, block * {block}u + {}u, activate4(a{px}_{j}));",
                j * 4
            ));
        }
        line("    }");
    }
    line("}\n");
    if vec4_out {
        line(&format!(
            "// Stores r if its channels exist (cout is a multiple of 4, maybe not of {block})."
        ));
        line("fn store(o: u32, co: u32, r: vec4<f32>) {");
        line("    if (co < p.cout) {");
        line("        dst[(o + co) / 4u] = st4(r);");
        line("    }");
        line("}");
        return s;
    }
    line(&format!(
        "// Stores the channels of r that exist (cout need not be a multiple of {block})."
    ));
    line("fn store(o: u32, co: u32, r: vec4<f32>) {");
    line("    for (var l = 0u; l < 4u; l++) {");
    line("        if (co + l < p.cout) {");
    line("            dst[o + co + l] = st(r[l]);");
    line("        }");
    line("    }");
    line("}");
    s
}

/// Weights `[kh][kw][cin][cout]` repacked as `[block][tap][cin][16]`, cout padded with zero
/// weights to whole blocks of 16.
fn repack(p: &Conv2d, block: usize) -> Vec<f32> {
    let blocks = p.cout.div_ceil(block);
    let taps = p.kh * p.kw;
    let mut w = vec![0.0f32; blocks * taps * p.cin * block];
    for t in 0..taps {
        for ci in 0..p.cin {
            for co in 0..p.cout {
                let (b, j) = (co / block, co % block);
                w[((b * taps + t) * p.cin + ci) * block + j] =
                    p.weights[(t * p.cin + ci) * p.cout + co];
            }
        }
    }
    w
}

/// Builds the dispatch of the conv `p` over `inputs` (one, or two read as a channel concat).
pub fn build(
    f: &mut KernelFactory,
    name: &str,
    p: &Conv2d,
    inputs: &[TensorRef],
    out: TensorRef,
) -> Result<Dispatch> {
    let channels = (inputs[0].shape.c, inputs.get(1).map_or(0, |t| t.shape.c));
    let Variant { tile, kernel, .. } = *choose(
        p,
        channels,
        out.shape.size(),
        f.conv_tile(),
        f.px_subgroups(),
    )
    .expect("fits() was checked");
    // Winograd where it fits better than the direct tile (it broadcasts its weights too);
    // not where a tile is forced for comparing tiles, unless Winograd is forced too.
    // It reads a concat through one binding, so only where the executor placed the inputs
    // side by side.
    let winograd = f
        .winograd()
        .unwrap_or(f.conv_tile().is_none() && f.workload() == super::Workload::Frames)
        && (inputs.len() == 1 || f.one_binding(inputs).is_some());
    if f.px_subgroups() && winograd {
        let direct = fit(tile, p.stride, channels.1 > 0, out.shape.size(), p.cout);
        let forced = f.winograd() == Some(true);
        if let Some(v) =
            super::conv2d_winograd::choose(p, channels, out.shape.size(), direct, forced)
        {
            return super::conv2d_winograd::build(f, name, p, inputs, out, v);
        }
    }
    let blocks = p.cout.div_ceil(tile.block);
    let mut b = vec![0.0f32; blocks * tile.block];
    b[..p.cout].copy_from_slice(&p.bias);
    let w = repack(p, tile.block);
    // One subgroup (a workgroup) per job of LANES cells and one block.
    let cells = out.shape.h * out.shape.w.div_ceil(tile.pixels);
    let jobs = cells.div_ceil(LANES as usize) * blocks;
    let [x, _, z] = f.fold(name, jobs.div_ceil(WORKGROUP / LANES as usize))?;
    let [act, act_param] = p.act.constants();
    let constants = [act, act_param, ("CONCAT", (inputs.len() > 1) as u8 as f64)];
    let launch = ConvLaunch {
        kernel,
        constants: &constants,
        weights: &w,
        bias: &b,
        groups4: blocks * tile.block / 4,
        workgroups: [x, 1, z],
        one_binding: None,
    };
    Ok(launch_conv(f, name, p, (inputs, out), launch))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `choose` falls back last to 4x16 with scalar stores, so it must exist wherever any
    /// variant of that kernel size, stride, input loading and family does; the broadcast
    /// family has every 8x8 one too.
    #[test]
    fn every_kernel_shape_has_its_fallback_tiles() {
        for v in VARIANTS {
            let tiles: &[Tile] = if v.subgroups {
                &[PX4C16, PX8C8]
            } else {
                &[PX4C16]
            };
            for &tile in tiles {
                assert!(
                    VARIANTS.iter().any(|f| (
                        f.tile,
                        f.k,
                        f.stride,
                        f.vec4_out,
                        f.scalar_in,
                        f.subgroups
                    ) == (
                        tile,
                        v.k,
                        v.stride,
                        false,
                        v.scalar_in,
                        v.subgroups
                    )),
                    "{} has no {tile} fallback",
                    v.kernel.name
                );
            }
        }
    }

    /// The plain family (no subgroups) has no tile of more than 10 input columns a row, so
    /// layers fall back: 8x16 or 4x16 for 3x3 stride 1 (concats too), 4x16 at stride 2 (8
    /// outputs too), 8x8 for 1 to 8 outputs at stride 1, 8x32 for wide 1x1 layers.
    #[test]
    fn choose_picks_plain_twins_without_subgroups() {
        let conv = |k, stride, cout| Conv2d {
            kh: k,
            kw: k,
            stride,
            padding: crate::ops::Padding::Same,
            cin: 16,
            cout,
            weights: Vec::new(),
            bias: Vec::new(),
            act: crate::ops::Activation::None,
        };
        let pick = |p: &Conv2d, (c0, c1), h, w| {
            choose(p, (c0, c1), Size { w, h }, None, false)
                .unwrap()
                .kernel
                .name
        };
        let s1 = conv(3, 1, 64);
        assert_eq!(pick(&s1, (16, 0), 192, 320), "conv2d_px8c16_k3s1_plain");
        assert_eq!(pick(&s1, (16, 8), 192, 320), "conv2d_px8c16_k3s1_plain");
        assert_eq!(pick(&s1, (16, 0), 6, 10), "conv2d_px4c16_k3s1_plain");
        assert_eq!(
            pick(&conv(3, 2, 32), (16, 0), 96, 160),
            "conv2d_px4c16_k3s2_plain"
        );
        assert_eq!(
            pick(&conv(3, 2, 8), (16, 0), 96, 160),
            "conv2d_px4c16_k3s2_plain"
        );
        assert_eq!(
            pick(&conv(3, 2, 16), (3, 0), 96, 160),
            "conv2d_px4c16_k3s2_c1_plain"
        );
        assert_eq!(
            pick(&conv(3, 1, 8), (16, 0), 96, 160),
            "conv2d_px8c8_k3s1_plain"
        );
        assert_eq!(
            pick(&conv(3, 1, 1), (16, 0), 96, 160),
            "conv2d_px8c8_k3s1_plain"
        );
        assert_eq!(
            pick(&conv(2, 1, 8), (8, 0), 96, 160),
            "conv2d_px8c8_k2s1_plain"
        );
        assert_eq!(
            pick(&conv(1, 1, 1), (16, 0), 112, 112),
            "conv2d_px8c8_k1s1_plain"
        );
        assert_eq!(
            pick(&conv(1, 1, 56), (16, 0), 7, 7),
            "conv2d_px8c32_k1s1_vec4_plain"
        );
        for v in VARIANTS.iter().filter(|v| !v.subgroups) {
            let cols = (v.tile.pixels - 1) * v.stride + v.k;
            assert!(cols <= 10, "{} reads {cols} columns a row", v.kernel.name);
        }
    }

    /// The tiles layers get (the measured reason is in `fit`'s docs): for 3x3, 10 pixels on
    /// PyDNet's maps (widths 320 to 10), 16 for its concats on maps a multiple of 16 wide and
    /// for single inputs on widths 16 fits much better (64), the wider of two equal fits at
    /// stride 2; 8x8 and 32x4 for the narrow layers; 8x32 for 1x1 convs of more than 16
    /// outputs (a multiple of 4), else the width rule; scalar loads for 3 input channels.
    #[test]
    fn choose_picks_the_tile_that_fits_the_map() {
        let conv = |k, stride, cout| Conv2d {
            kh: k,
            kw: k,
            stride,
            padding: crate::ops::Padding::Same,
            cin: 16,
            cout,
            weights: Vec::new(),
            bias: Vec::new(),
            act: crate::ops::Activation::None,
        };
        let pick = |p: &Conv2d, cin: usize, h, w| {
            choose(p, (cin, 0), Size { w, h }, None, true)
                .unwrap()
                .kernel
                .name
        };
        let concat = |p: &Conv2d, h, w| {
            choose(p, (16, 8), Size { w, h }, None, true)
                .unwrap()
                .kernel
                .name
        };
        let s1 = conv(3, 1, 64);
        assert_eq!(pick(&s1, 16, 192, 320), "conv2d_px10c16_k3s1_vec4");
        assert_eq!(concat(&s1, 192, 320), "conv2d_px16c16_k3s1_vec4");
        assert_eq!(pick(&s1, 16, 48, 64), "conv2d_px16c16_k3s1_vec4");
        assert_eq!(pick(&s1, 16, 24, 40), "conv2d_px10c16_k3s1_vec4");
        assert_eq!(concat(&s1, 24, 40), "conv2d_px10c16_k3s1_vec4");
        assert_eq!(pick(&s1, 16, 6, 10), "conv2d_px10c16_k3s1_vec4");
        assert_eq!(pick(&s1, 16, 8, 8), "conv2d_px8c16_k3s1");
        assert_eq!(pick(&s1, 16, 8, 4), "conv2d_px4c16_k3s1");
        let s2 = conv(3, 2, 32);
        assert_eq!(pick(&s2, 16, 96, 160), "conv2d_px5c32_k3s2_vec4");
        assert_eq!(pick(&s2, 16, 6, 10), "conv2d_px5c32_k3s2_vec4");
        assert_eq!(pick(&s2, 16, 8, 24), "conv2d_px5c32_k3s2_vec4");
        // Blocks of 32 waste too much of 16 or 48 outputs; 33 has no vec4 store.
        assert_eq!(
            pick(&conv(3, 2, 16), 16, 96, 160),
            "conv2d_px10c16_k3s2_vec4"
        );
        assert_eq!(pick(&conv(3, 2, 48), 16, 6, 10), "conv2d_px10c16_k3s2_vec4");
        assert_eq!(pick(&conv(3, 2, 16), 16, 8, 24), "conv2d_px8c16_k3s2");
        assert_eq!(pick(&conv(3, 2, 33), 16, 96, 160), "conv2d_px8c16_k3s2");
        assert_eq!(pick(&s2, 3, 192, 320), "conv2d_px8c16_k3s2_c1");
        assert_eq!(pick(&conv(3, 1, 8), 16, 192, 320), "conv2d_px8c8_k3s1");
        assert_eq!(pick(&conv(3, 1, 1), 16, 192, 320), "conv2d_px32c4_k3s1");
        assert_eq!(pick(&conv(1, 1, 32), 16, 56, 56), "conv2d_px8c32_k1s1_vec4");
        assert_eq!(pick(&conv(1, 1, 56), 16, 7, 7), "conv2d_px8c32_k1s1_vec4");
        assert_eq!(pick(&conv(1, 1, 16), 16, 56, 56), "conv2d_px8c16_k1s1_vec4");
        assert_eq!(pick(&conv(1, 1, 16), 16, 28, 28), "conv2d_px4c16_k1s1_vec4");
        assert_eq!(pick(&conv(1, 1, 18), 16, 56, 56), "conv2d_px8c16_k1s1");
        // A forced tile without a variant for the layer falls back.
        let forced = choose(
            &conv(1, 1, 32),
            (16, 0),
            Size { w: 56, h: 56 },
            Some(PX16C16),
            true,
        );
        assert_eq!(forced.unwrap().kernel.name, "conv2d_px4c16_k1s1");
    }

    /// The committed shaders are the generator's output (WGDEPTH_BLESS=1 rewrites them).
    #[test]
    fn generated_shaders_are_up_to_date() {
        for v in VARIANTS {
            crate::gpu::shader::assert_generated(v.file, &source(v));
        }
    }
}
