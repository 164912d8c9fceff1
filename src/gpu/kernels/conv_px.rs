//! The px conv family: the 3x3, 2x2 and 1x1 convs for CPU adapters whose subgroups are 8
//! lanes (lavapipe), generated at run time. On such adapters every storage load and shuffle
//! is a loop over the SIMD lanes, so the kernels are built around loads per FMA:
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
//! body is unrolled by the generator here ([`source`]); `wgdepth shaders --dump DIR` writes
//! what it makes. Which variant runs a layer is the plan's (`gpu::plan::conv`).

use super::conv;
use super::emit::Wgsl;
use crate::gpu::shader::Kernel;

/// The subgroup size the kernels are generated for.
pub const LANES: u32 = 8;
/// Accumulators updated together through a kernel row's taps (see the module docs).
const GROUP: usize = 2;
/// One subgroup (one job) per workgroup: lavapipe hands workgroups to its threads, so small
/// maps (6x10, 36 jobs) balance better over the cores than with 8 jobs a workgroup
/// (PyDNet's 6x10 layers 20-40% faster, the big ones unchanged).
pub const WORKGROUP: usize = LANES as usize;

/// What one invocation computes: `pixels` output pixels along x times `block` output
/// channels, `pixels * block / 4` named vec4 accumulators.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tile {
    /// Output pixels along x.
    pub pixels: usize,
    /// Output channels (a block; the weights are repacked per block).
    pub block: usize,
}

/// Declares each tile once, and [`Tile::ALL`].
macro_rules! tiles {
    ($($(#[$doc:meta])* $id:ident = $pixels:literal x $block:literal;)*) => {
        $(
            $(#[$doc])*
            pub const $id: Tile = Tile { pixels: $pixels, block: $block };
        )*
        impl Tile {
            /// Every tile there are kernels for, in the order the CLI lists them.
            pub const ALL: &'static [Tile] = &[$($id),*];
        }
    };
}

tiles! {
    /// 16 pixels x 16 channels (64 accumulators): 3x3 stride-1 layers over a concat (PyDNet's
    /// disp-3), and over one input where 16 pixels fit the width much better than 10.
    PX16C16 = 16 x 16;
    /// 10 pixels x 16 channels (40 accumulators): the other 3x3 layers on maps 10 fits (all
    /// of PyDNet's, 320 to 10 wide: a 6x10 map is 6 cells, not 18 of 4 pixels), at stride 2
    /// those whose outputs fill blocks of 32 badly (16, 48).
    PX10C16 = 10 x 16;
    /// 8 pixels x 32 channels (64 accumulators): 1x1 layers of more than 16 outputs, a
    /// multiple of 4. A 1x1 conv reuses an input load only across the block's channels (there
    /// are no taps to share it), so the wider block halves its input loads per FMA: every
    /// FastDepth pointwise layer of 56-512 outputs 10-32% faster than on 8x16 or 4x16.
    PX8C32 = 8 x 32;
    /// 5 pixels x 32 channels (40 accumulators): 3x3 stride-2 layers of more than 16 outputs.
    /// At stride 2 the input columns cost most (11 a row for 5 pixels, 21 for 10), and the
    /// wider block halves them per FMA for twice the broadcasts: PyDNet's conv2a..conv6a in
    /// 5-23% less time than on 10x16 (ABBA; conv2a 47-48% -> 61-63% of the roof). At stride 1
    /// it is 5-15% slower than 10x16 on every PyDNet layer, so it has no stride-1 kernel.
    PX5C32 = 5 x 32;
    /// 8 pixels x 16 channels: 1x1 layers of 9-16 outputs and 2x2 layers of more than 8 on
    /// maps at least 40 wide, 3x3 ones on maps 8 fits better than 10 or 16.
    PX8C16 = 8 x 16;
    /// 4 pixels x 16 channels: layers of more than 8 outputs on narrow maps the wider tiles
    /// fit badly (FastDepth's 1x1 convs on 28, 14 and 7), and the fallback tile.
    PX4C16 = 4 x 16;
    /// 8 pixels x 8 channels: layers of 5 to 8 outputs (PyDNet's last estimator convs and
    /// upsamplers) without padded channels.
    PX8C8 = 8 x 8;
    /// 32 pixels x 4 channels: layers of up to 4 outputs (PyDNet's 1-output head), each
    /// broadcast weight feeding 32 FMAs.
    PX32C4 = 32 x 4;
}

impl std::fmt::Display for Tile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.pixels, self.block)
    }
}

impl Tile {
    /// Every tile as "16x16, 10x16, ... or 32x4", for help text and errors.
    pub fn names() -> String {
        crate::choice::join_names(Tile::ALL.iter().map(Tile::to_string))
    }
}

impl std::str::FromStr for Tile {
    type Err = String;

    /// `PIXELSxCHANNELS`, one of [`Tile::ALL`].
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Tile::ALL
            .iter()
            .copied()
            .find(|t| t.to_string() == s)
            .ok_or_else(|| format!("expected {} (pixels x channels)", Tile::names()))
    }
}

/// One generated kernel: what it computes.
#[derive(Debug)]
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
}

/// Declares every variant in one line (its kernel name, tile, kernel size, stride, vec4
/// stores, scalar loads, subgroups) and [`VARIANTS`].
macro_rules! px_kernels {
    ($($id:ident: $name:literal, $tile:ident, $k:literal, $s:literal, $v4:literal, $sc:literal, $sg:literal;)*) => {
        $(
            static $id: Variant = Variant {
                tile: $tile,
                k: $k,
                stride: $s,
                vec4_out: $v4,
                scalar_in: $sc,
                subgroups: $sg,
                kernel: &conv::generated($name, || source(&$id), $sg),
            };
        )*
        /// Every variant.
        pub static VARIANTS: &[&Variant] = &[$(&$id),*];
    };
}

px_kernels! {
    PX8C16_K3S1: "conv2d_px8c16_k3s1", PX8C16, 3, 1, false, false, true;
    PX8C16_K3S2: "conv2d_px8c16_k3s2", PX8C16, 3, 2, false, false, true;
    PX8C16_K2S1: "conv2d_px8c16_k2s1", PX8C16, 2, 1, false, false, true;
    PX8C16_K1S1: "conv2d_px8c16_k1s1", PX8C16, 1, 1, false, false, true;
    PX8C16_K1S1_VEC4: "conv2d_px8c16_k1s1_vec4", PX8C16, 1, 1, true, false, true;
    PX4C16_K3S1: "conv2d_px4c16_k3s1", PX4C16, 3, 1, false, false, true;
    PX4C16_K3S2: "conv2d_px4c16_k3s2", PX4C16, 3, 2, false, false, true;
    PX4C16_K2S1: "conv2d_px4c16_k2s1", PX4C16, 2, 1, false, false, true;
    PX4C16_K1S1: "conv2d_px4c16_k1s1", PX4C16, 1, 1, false, false, true;
    PX4C16_K1S1_VEC4: "conv2d_px4c16_k1s1_vec4", PX4C16, 1, 1, true, false, true;
    PX8C8_K3S1: "conv2d_px8c8_k3s1", PX8C8, 3, 1, false, false, true;
    PX8C8_K3S2: "conv2d_px8c8_k3s2", PX8C8, 3, 2, false, false, true;
    PX8C8_K2S1: "conv2d_px8c8_k2s1", PX8C8, 2, 1, false, false, true;
    PX8C8_K1S1: "conv2d_px8c8_k1s1", PX8C8, 1, 1, false, false, true;
    PX8C8_K1S1_VEC4: "conv2d_px8c8_k1s1_vec4", PX8C8, 1, 1, true, false, true;
    PX32C4_K3S1: "conv2d_px32c4_k3s1", PX32C4, 3, 1, false, false, true;
    PX32C4_K1S1: "conv2d_px32c4_k1s1", PX32C4, 1, 1, false, false, true;
    PX8C16_K3S2_C1: "conv2d_px8c16_k3s2_c1", PX8C16, 3, 2, false, true, true;
    PX4C16_K3S2_C1: "conv2d_px4c16_k3s2_c1", PX4C16, 3, 2, false, true, true;
    PX8C8_K3S2_C1: "conv2d_px8c8_k3s2_c1", PX8C8, 3, 2, false, true, true;
    // The ResNet stem (MonoDepth2's encoder): 7x7 at stride 2 over the 3-channel image.
    PX8C16_K7S2_C1: "conv2d_px8c16_k7s2_c1", PX8C16, 7, 2, false, true, true;
    PX4C16_K7S2_C1: "conv2d_px4c16_k7s2_c1", PX4C16, 7, 2, false, true, true;
    PX8C8_K7S2_C1: "conv2d_px8c8_k7s2_c1", PX8C8, 7, 2, false, true, true;
    PX16C16_K3S1_VEC4: "conv2d_px16c16_k3s1_vec4", PX16C16, 3, 1, true, false, true;
    PX10C16_K3S1_VEC4: "conv2d_px10c16_k3s1_vec4", PX10C16, 3, 1, true, false, true;
    PX10C16_K3S2_VEC4: "conv2d_px10c16_k3s2_vec4", PX10C16, 3, 2, true, false, true;
    PX8C32_K1S1_VEC4: "conv2d_px8c32_k1s1_vec4", PX8C32, 1, 1, true, false, true;
    PX5C32_K3S2_VEC4: "conv2d_px5c32_k3s2_vec4", PX5C32, 3, 2, true, false, true;
    // The plain twins: only tiles of at most 10 input columns a row. SwiftShader's compiler
    // (Subzero) ran out of memory (over 12 GB) on every px kernel of 17 or more, and took
    // 7.4 s to compile a 10x16 twin (12 columns) against 1.0 s for 8x16, for 11% more speed.
    PX8C16_K3S1_PLAIN: "conv2d_px8c16_k3s1_plain", PX8C16, 3, 1, false, false, false;
    PX8C16_K2S1_PLAIN: "conv2d_px8c16_k2s1_plain", PX8C16, 2, 1, false, false, false;
    PX8C16_K1S1_PLAIN: "conv2d_px8c16_k1s1_plain", PX8C16, 1, 1, false, false, false;
    PX8C16_K1S1_VEC4_PLAIN: "conv2d_px8c16_k1s1_vec4_plain", PX8C16, 1, 1, true, false, false;
    PX4C16_K3S1_PLAIN: "conv2d_px4c16_k3s1_plain", PX4C16, 3, 1, false, false, false;
    PX4C16_K3S2_PLAIN: "conv2d_px4c16_k3s2_plain", PX4C16, 3, 2, false, false, false;
    PX4C16_K2S1_PLAIN: "conv2d_px4c16_k2s1_plain", PX4C16, 2, 1, false, false, false;
    PX4C16_K1S1_PLAIN: "conv2d_px4c16_k1s1_plain", PX4C16, 1, 1, false, false, false;
    PX4C16_K1S1_VEC4_PLAIN: "conv2d_px4c16_k1s1_vec4_plain", PX4C16, 1, 1, true, false, false;
    PX4C16_K3S2_C1_PLAIN: "conv2d_px4c16_k3s2_c1_plain", PX4C16, 3, 2, false, true, false;
    PX8C8_K3S1_PLAIN: "conv2d_px8c8_k3s1_plain", PX8C8, 3, 1, false, false, false;
    PX8C8_K2S1_PLAIN: "conv2d_px8c8_k2s1_plain", PX8C8, 2, 1, false, false, false;
    PX8C8_K1S1_PLAIN: "conv2d_px8c8_k1s1_plain", PX8C8, 1, 1, false, false, false;
    PX8C8_K1S1_VEC4_PLAIN: "conv2d_px8c8_k1s1_vec4_plain", PX8C8, 1, 1, true, false, false;
    PX8C32_K1S1_VEC4_PLAIN: "conv2d_px8c32_k1s1_vec4_plain", PX8C32, 1, 1, true, false, false;
}

crate::gpu::shader::family!(Variant, "px conv tiles", VARIANTS, source);

impl Variant {
    /// Jobs (workgroups of one subgroup) for `cout` outputs over an `out_h x out_w` map: one
    /// per `LANES` cells (a lane each) and block.
    pub fn jobs(&self, (out_h, out_w): (usize, usize), cout: usize) -> usize {
        let cells = out_h * out_w.div_ceil(self.tile.pixels);
        cells.div_ceil(LANES as usize) * cout.div_ceil(self.tile.block)
    }

    /// Weights `[taps][cin][cout]` repacked as `[block][tap][cin][block]`, cout padded by zero
    /// weights to whole blocks.
    pub fn weights(&self, weights: &[f32], (taps, cin, cout): (usize, usize, usize)) -> Vec<f32> {
        let block = self.tile.block;
        let blocks = cout.div_ceil(block);
        let mut w = vec![0.0f32; blocks * taps * cin * block];
        for t in 0..taps {
            for ci in 0..cin {
                for co in 0..cout {
                    let (b, j) = (co / block, co % block);
                    w[((b * taps + t) * cin + ci) * block + j] =
                        weights[(t * cin + ci) * cout + co];
                }
            }
        }
        w
    }
}

/// The WGSL of `v`, unrolled over taps, pixels and channels.
pub fn source(v: &Variant) -> String {
    let g = Generator::new(v);
    let mut w = Wgsl::default();
    g.declarations(&mut w);
    for input in [("in0", "p.c0"), ("in1", "p.c1")] {
        g.taps(&mut w, input);
    }
    g.main(&mut w);
    g.store(&mut w);
    w.finish()
}

/// What the generator derives from a variant.
struct Generator<'a> {
    v: &'a Variant,
    /// Input channels read per load: a vec4, or one float where the channels are not a
    /// multiple of 4 (3-channel images).
    cg: usize,
    /// The f32 type computed in, the storage alias of storage.wgsl, its components.
    in_ty: &'static str,
    in_st: &'static str,
    comps: &'static [&'static str],
    /// vec4 accumulators per pixel.
    quads: usize,
    /// Weight vec4s per tap and group of input channels, which the subgroup loads with
    /// `loads` loads (lane l takes vec4 l, l + 8, ...).
    wvecs: usize,
    loads: usize,
    /// The lane's weight vec4: fewer than 8 a tap (a block of 4, or one input channel) and the
    /// lanes past them load a copy of the last.
    lane_ix: String,
    /// Input columns a row of the tile reads.
    cols: usize,
}

impl<'a> Generator<'a> {
    fn new(v: &'a Variant) -> Self {
        let cg = if v.scalar_in { 1 } else { 4 };
        let (in_ty, in_st, comps): (&str, &str, &[&str]) = if v.scalar_in {
            ("f32", "st", &[""])
        } else {
            ("vec4<f32>", "st4", &[".x", ".y", ".z", ".w"])
        };
        let (quads, wvecs) = (v.tile.block / 4, cg * v.tile.block / 4);
        let lane_ix = if wvecs < LANES as usize {
            format!("min(lane, {}u)", wvecs - 1)
        } else {
            "lane".to_string()
        };
        Generator {
            v,
            cg,
            in_ty,
            in_st,
            comps,
            quads,
            wvecs,
            loads: wvecs.div_ceil(LANES as usize),
            lane_ix,
            cols: (v.tile.pixels - 1) * v.stride + v.k,
        }
    }

    /// The header, the `CONCAT` constant, the bindings and the private accumulators.
    fn declarations(&self, w: &mut Wgsl) {
        let Variant { k, stride, .. } = *self.v;
        let Tile { pixels, block } = self.v.tile;
        let (adapters, shared) = if self.v.subgroups {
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
        w.line(&format!(
            "// {}: generated by src/gpu/kernels/conv_px.rs when it is compiled.\n\
             // {k}x{k} conv, stride {stride}, for {adapters}: {pixels} output pixels\n\
             // along x times {block} output channels per invocation, input columns shared by the taps,\n\
             // weights [block][tap][cin][{block}] {shared}.\n",
            self.v.kernel.name
        ));
        w.line(
            "// False where the layer reads one input: the loop over the second input's channels is\n\
             // then compiled out (an empty loop still cost 19% of a 16-channel layer on llvmpipe).\n\
             override CONCAT: bool = true;\n",
        );
        let reads = [
            ("in0", self.in_st),
            ("in1", self.in_st),
            ("wts", "st4"),
            ("bias", "st4"),
        ];
        w.bindings(&reads, ("dst", if self.v.vec4_out { "st4" } else { "st" }));
        let accs: Vec<String> = (0..pixels)
            .flat_map(|px| (0..self.quads).map(move |j| format!("a{px}_{j}")))
            .collect();
        w.line(&format!(
            "var<private> {}: vec4<f32>;\n",
            accs.join(": vec4<f32>;\nvar<private> ")
        ));
        // The weight vec4s between taps: the block's vec4s per input channel group times the
        // groups of both inputs; a per-dispatch value the tap functions read.
        w.line("var<private> tap_stride: u32;\n");
        w.line(
            "// Adds the taps of kernel row ky for input-channel group g of src into the accumulators.",
        );
    }

    /// `taps_{name}`: one group of input channels of one input (`name`, of `c` channels) for
    /// one kernel row: the shared columns loaded, the weights, then every FMA.
    fn taps(&self, w: &mut Wgsl, (name, c): (&str, &str)) {
        let (cg, in_ty) = (self.cg, self.in_ty);
        w.line(&format!(
            "fn taps_{name}(lane: u32, row: u32, y_ok: bool, x_start: i32, g: u32, wbase: u32) {{"
        ));
        w.line(&format!("    let c4 = {c} / {cg}u;"));
        for c in 0..self.cols {
            w.line(&format!(
                "    let ix{c} = x_start + {c};\n    let x{c} = select({in_ty}(0.0), {in_ty}({name}[(row + tap_source(ix{c}, p.in_w)) * c4 + g]), y_ok && tap_inside(ix{c}, p.in_w));"
            ));
        }
        // Every broadcast first, then the FMAs accumulator pair by accumulator pair, so
        // each pair stays in registers through its taps.
        for kx in 0..self.v.k {
            self.tap_weights(w, kx);
        }
        self.fmas(w);
        w.line("}\n");
    }

    /// The weight vec4s `v{kx}{c}_{j}` of tap `kx`: broadcast from the subgroup's loads, or,
    /// in the plain twins, loaded by every lane itself.
    fn tap_weights(&self, w: &mut Wgsl, kx: usize) {
        let (cg, quads) = (self.cg, self.quads);
        if !self.v.subgroups {
            for n in 0..cg * quads {
                let (c, j) = (n / quads, n % quads);
                w.line(&format!(
                    "    let v{kx}{c}_{j} = vec4<f32>(wts[wbase + {kx}u * tap_stride + {n}u]);"
                ));
            }
            return;
        }
        for l in 0..self.loads {
            w.line(&format!(
                "    let w{kx}_{l} = vec4<f32>(wts[wbase + {kx}u * tap_stride + {}u + {}]);",
                l * LANES as usize,
                self.lane_ix
            ));
        }
        for c in 0..cg {
            for j in 0..quads {
                let v = c * quads + j;
                let (l, lane) = (v / LANES as usize, v % LANES as usize);
                w.line(&format!(
                    "    let v{kx}{c}_{j} = subgroupBroadcast(w{kx}_{l}, {lane}u);"
                ));
            }
        }
    }

    /// Every FMA of a kernel row, `GROUP` accumulators at a time through all its taps.
    fn fmas(&self, w: &mut Wgsl) {
        let Variant { k, stride, .. } = *self.v;
        for px in 0..self.v.tile.pixels {
            for jp in (0..self.quads).step_by(GROUP) {
                for kx in 0..k {
                    let col = px * stride + kx;
                    for (c, comp) in self.comps.iter().enumerate() {
                        for j in jp..(jp + GROUP).min(self.quads) {
                            w.line(&format!(
                                "    a{px}_{j} = fma(vec4<f32>(x{col}{comp}), v{kx}{c}_{j}, a{px}_{j});"
                            ));
                        }
                    }
                }
            }
        }
    }

    /// `main`: the job's cell and block, the bias, the loop over kernel rows and input
    /// channel groups, then the stores.
    fn main(&self, w: &mut Wgsl) {
        w.line(&format!("@compute @workgroup_size({WORKGROUP})"));
        w.line(
            "fn main(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {",
        );
        self.job(w);
        self.rows(w);
        w.line("    if (job_raw >= jobs || cell_raw >= cells) {");
        w.line("        return;");
        w.line("    }");
        let (pixels, block, quads) = (self.v.tile.pixels, self.v.tile.block, self.quads);
        for px in 0..pixels {
            w.line(&format!("    if (ox0 + {px}u < p.out_w) {{"));
            w.line(&format!(
                "        let o = (oy * p.out_w + ox0 + {px}u) * p.cout;"
            ));
            for j in 0..quads {
                w.line(&format!(
                    "        store(o, block * {block}u + {}u, activate4(a{px}_{j}));",
                    j * 4
                ));
            }
            w.line("    }");
        }
        w.line("}\n");
    }

    /// The lane, the subgroup's job, its block and its cell (output row and first pixel).
    fn job(&self, w: &mut Wgsl) {
        let (pixels, block, quads) = (self.v.tile.pixels, self.v.tile.block, self.quads);
        if self.v.subgroups {
            w.line(
                "    // All invocations are active here, so the exclusive count is the subgroup lane.",
            );
            w.line("    let lane = subgroupExclusiveAdd(1u);");
        } else {
            w.line(&format!(
                "    // A workgroup of {LANES} invocations takes one job, a cell each."
            ));
            w.line("    let lane = li;");
        }
        w.line(&format!(
            "    // Each subgroup takes one job: {LANES} cells (a lane each) for one block of {block} output\n    // channels, so its lanes share the block's weights, and a small map (7x7: 14 cells)\n    // leaves no lanes of the workgroup idle. The subgroup's index comes from its first lane."
        ));
        if self.v.subgroups {
            w.line(&format!(
                "    let sg = subgroupBroadcastFirst(li) / {LANES}u;"
            ));
        } else {
            w.line("    let sg = 0u;");
        }
        w.line(&format!(
            "    let xblocks = (p.out_w + {}u) / {pixels}u;",
            pixels - 1
        ));
        w.line("    let cells = p.out_h * xblocks;");
        w.line(&format!(
            "    let groups = (cells + {}u) / {LANES}u;",
            LANES - 1
        ));
        w.line(&format!("    let jobs = groups * (p.groups4 / {quads}u);"));
        w.line(&format!(
            "    let job_raw = (wid.x + wid.z * nwg.x) * {}u + sg;",
            WORKGROUP as u32 / LANES
        ));
        w.line("    let job = min(job_raw, jobs - 1u);");
        w.line("    let block = job / groups;");
        w.line(&format!(
            "    let cell_raw = (job % groups) * {LANES}u + lane;"
        ));
        w.line("    let cell = min(cell_raw, cells - 1u);");
        w.line("    let oy = cell / xblocks;");
        w.line(&format!("    let ox0 = (cell % xblocks) * {pixels}u;"));
    }

    /// The accumulators set to the bias, then the taps of every kernel row and input channel
    /// group of both inputs.
    fn rows(&self, w: &mut Wgsl) {
        let Variant { k, stride, .. } = *self.v;
        let (cg, quads, wvecs) = (self.cg, self.quads, self.wvecs);
        w.line(&format!("    tap_stride = (p.c0 + p.c1) * {quads}u;"));
        for px in 0..self.v.tile.pixels {
            for j in 0..quads {
                w.line(&format!(
                    "    a{px}_{j} = vec4<f32>(bias[block * {quads}u + {j}u]);"
                ));
            }
        }
        w.line(&format!(
            "    let ix0 = i32(ox0 * {stride}u) - i32(p.pad_left);"
        ));
        w.line(&format!("    for (var ky = 0u; ky < {k}u; ky++) {{"));
        w.line(&format!(
            "        let iy = i32(oy * {stride}u + ky) - i32(p.pad_top);"
        ));
        w.line("        let y_ok = tap_inside(iy, p.in_h);");
        w.line("        let row = tap_source(iy, p.in_h) * p.in_w;");
        w.line(&format!(
            "        // Taps of row ky start at (block * {} + ky * {k}) * tap_stride vec4s.",
            k * k
        ));
        w.line(&format!(
            "        let tap0 = (block * {}u + ky * {k}u) * tap_stride;",
            k * k
        ));
        // `group`: the channel group's index among both inputs' (the weights' order).
        let groups = |w: &mut Wgsl, indent: &str, input: &str, c: &str, group: &str| {
            w.line(&format!(
                "{indent}for (var g = 0u; g < {c} / {cg}u; g++) {{"
            ));
            w.line(&format!(
                "{indent}    taps_{input}(lane, row, y_ok, ix0, g, tap0 + {group} * {wvecs}u);"
            ));
            w.line(&format!("{indent}}}"));
        };
        groups(w, "        ", "in0", "p.c0", "g");
        w.line("        if (CONCAT) {");
        let second = format!("(p.c0 / {cg}u + g)");
        groups(w, "            ", "in1", "p.c1", &second);
        w.line("        }");
        w.line("    }");
    }

    /// `store`: whole vec4s, or the channels that exist one by one.
    fn store(&self, w: &mut Wgsl) {
        let block = self.v.tile.block;
        if self.v.vec4_out {
            w.line(&format!(
                "// Stores r if its channels exist (cout is a multiple of 4, maybe not of {block})."
            ));
            w.line("fn store(o: u32, co: u32, r: vec4<f32>) {");
            w.line("    if (co < p.cout) {");
            w.line("        dst[(o + co) / 4u] = st4(r);");
            w.line("    }");
            w.line("}");
            return;
        }
        w.line(&format!(
            "// Stores the channels of r that exist (cout need not be a multiple of {block})."
        ));
        w.line("fn store(o: u32, co: u32, r: vec4<f32>) {");
        w.line("    for (var l = 0u; l < 4u; l++) {");
        w.line("        if (co + l < p.cout) {");
        w.line("            dst[o + co + l] = st(r[l]);");
        w.line("        }");
        w.line("    }");
        w.line("}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plan falls back last to 4x16 with scalar stores, so it must exist wherever any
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

    /// Every tile has a variant, and the names parse back.
    #[test]
    fn every_tile_has_kernels_and_parses() {
        for &t in Tile::ALL {
            assert!(VARIANTS.iter().any(|v| v.tile == t), "{t} has no kernel");
            assert_eq!(t.to_string().parse::<Tile>(), Ok(t));
        }
        assert_eq!(
            "3x3".parse::<Tile>().unwrap_err(),
            "expected 16x16, 10x16, 8x32, 5x32, 8x16, 4x16, 8x8 or 32x4 (pixels x channels)"
        );
    }

    /// The repacked weights put channel `co` of tap `t` and input `ci` at
    /// `[co / block][t][ci][co % block]`, zeros in the padded channels.
    #[test]
    fn weights_are_repacked_per_block() {
        let (taps, cin, cout) = (2, 3, 5);
        let w: Vec<f32> = (0..taps * cin * cout).map(|i| i as f32 + 1.0).collect();
        let packed = PX8C8_K1S1.weights(&w, (taps, cin, cout));
        assert_eq!(packed.len(), taps * cin * 8);
        // tap 1, input 2, output 4: source (1 * 3 + 2) * 5 + 4 = 29, value 30.
        assert_eq!(packed[(3 + 2) * 8 + 4], 30.0);
        assert_eq!(packed[(3 + 2) * 8 + 5], 0.0, "a padded channel");
    }
}
