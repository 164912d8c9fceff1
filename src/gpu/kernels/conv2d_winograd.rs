//! Driver and generator of `shaders/conv2d_winograd_t4c32.wgsl` (and `_t4c8` for 8-output
//! layers): Winograd F(4x4,3x3) for 3x3 stride-1 convs on CPU adapters with 8-lane subgroups
//! (lavapipe), fused in one pass in the px kernels' style.
//!
//! One invocation computes 4 (`tiles`) 4x4 output tiles side by side along x for a block of 32
//! (`block`; 8 in the narrow variant) output channels. Per group of 4 input channels it loads
//! the 6 x (4 * tiles + 2) input vec4s once, transforms each 6x6 patch (`B^T d B`, adds and
//! constant multiplies), and multiplies it element-wise with the weights, transformed on the
//! CPU at load (`G g G^T`, 36 per input and output channel, in f64) and broadcast by the
//! subgroup as in the px convs; each broadcast weight feeds one FMA per tile, each accumulator
//! takes its 4 input channels in a row (so it stays in a register). After the last group the
//! output transform (`A^T m A`) and the bias give the 4x4 outputs. 36 products per 4x4 outputs
//! and pair of channels stand for 144 MACs, so on the maps it fills it does the direct kernel's
//! work in about half the time on lavapipe (see `fit`), at a larger rounding error (see the
//! README).
//! On llvmpipe the input loads are the dearest part (every storage load is a loop over the
//! lanes: loading a third of the patch, the rest aliased, took 22% off), so the block is as
//! wide as the compile allows: 32 channels share each loaded patch. The generated body is
//! large (1152 accumulators), so it costs compile time: PyDNet 640x384's load 1.6 -> 3.4 s
//! against 16 channels, and its first frame with Mesa's shader cache empty 17.5 -> 43.1 s. A
//! concat is read through one binding over both inputs, which the executor places side by
//! side, in the same loop as one input, so one pipeline serves every layer (a second loop for
//! the second input cost 10-16% on the concat layers and, as a pipeline of its own for them,
//! 1.8 s of load).

use super::conv2d::{BINDINGS, Conv2dParams, ConvLaunch, PARAMS_WGSL, launch_conv};
use super::{Dispatch, KernelFactory, TensorRef};
use crate::error::Result;
use crate::gpu::shader::{EPILOGUE, Kernel, STORAGE, UniformParams};
use crate::ops::Conv2d;
use crate::tensor::Size;
use crate::wgsl;

/// The subgroup size the kernels are generated for (they broadcast the weights).
const LANES: usize = 8;
/// Input patch side (F(4x4,3x3): 4 + 3 - 1).
const N: usize = 6;
/// Output tile side.
const M: usize = 4;

/// `B^T` of F(4x4,3x3) (Lavin and Gray's points 0, 1, -1, 2, -2).
const BT: [[f64; 6]; 6] = [
    [4.0, 0.0, -5.0, 0.0, 1.0, 0.0],
    [0.0, -4.0, -4.0, 1.0, 1.0, 0.0],
    [0.0, 4.0, -4.0, -1.0, 1.0, 0.0],
    [0.0, -2.0, -1.0, 2.0, 1.0, 0.0],
    [0.0, 2.0, -1.0, -2.0, 1.0, 0.0],
    [0.0, 4.0, 0.0, -5.0, 0.0, 1.0],
];
/// `G`, the weight transform.
const G: [[f64; 3]; 6] = [
    [1.0 / 4.0, 0.0, 0.0],
    [-1.0 / 6.0, -1.0 / 6.0, -1.0 / 6.0],
    [-1.0 / 6.0, 1.0 / 6.0, -1.0 / 6.0],
    [1.0 / 24.0, 1.0 / 12.0, 1.0 / 6.0],
    [1.0 / 24.0, -1.0 / 12.0, 1.0 / 6.0],
    [0.0, 0.0, 1.0],
];
/// `A^T`, the output transform.
const AT: [[f64; 6]; 4] = [
    [1.0, 1.0, 1.0, 1.0, 1.0, 0.0],
    [0.0, 1.0, -1.0, 2.0, -2.0, 0.0],
    [0.0, 1.0, 1.0, 4.0, 4.0, 0.0],
    [0.0, 1.0, -1.0, 8.0, -8.0, 1.0],
];

/// One generated kernel: tiles and output channels per invocation and where its WGSL is.
#[derive(Clone, Copy, Debug)]
pub struct Variant {
    /// 4x4 output tiles along x per invocation.
    pub tiles: usize,
    /// Output channels per invocation, a block (the weights are laid out per block).
    pub block: usize,
    /// Its speed relative to the direct 10x16 kernel on maps both fill (see [`fit`]).
    pub rate: f64,
    /// The kernel.
    pub kernel: &'static Kernel,
    /// Its file in `shaders/`.
    pub file: &'static str,
}

/// Declares each generated kernel and its [`Variant`] in one line, and `VARIANTS`, the list
/// `choose` picks from, with the doc comment given.
macro_rules! winograd_kernels {
    ($(#[$doc:meta])* $all:ident; $($id:ident: $name:literal, $file:literal, $tiles:literal tiles, $block:literal channels, rate $rate:literal;)*) => {
        $(
            #[doc = concat!("`shaders/", $file, "`: ", stringify!($tiles), " tiles of 4x4 outputs x ",
                stringify!($block), " channels.")]
            pub static $id: Kernel = Kernel {
                name: $name,
                parts: &[STORAGE, EPILOGUE, wgsl!($file)],
                bindings: BINDINGS,
                params: Some(Conv2dParams::LAYOUT),
                subgroups: true,
            };
        )*
        $(#[$doc])*
        pub const $all: &[Variant] = &[
            $(Variant { tiles: $tiles, block: $block, rate: $rate, kernel: &$id, file: $file },)*
        ];
    };
}

winograd_kernels! {
    /// The generated variants. Rate: PyDNet 640x384, same sitting, against the direct kernels
    /// (`--winograd off`): L1's disp-4 (192x320, 96 -> 64) 117.8-126.0 ms direct, 61.2-62.0 ms
    /// on 4 tiles of 32 channels (1.9x; L2's 1.9x, L3's at 48x80 1.75x). Measured and not kept,
    /// in interleaved rounds of PyDNet on every layer the fit chose: 4 tiles of 16 channels
    /// 1.29x the time of 4 of 32 on L1's disp-4 (the frame 1.14x), 3 tiles of 32 1.11x (1.08x);
    /// both cheaper to compile (first frame with an empty shader cache 17.5 and 28.7 s against
    /// 43.1 s). Earlier: 1 tile of 4, 8 or 32 channels 0.6-0.97x the direct kernel, 2 tiles of
    /// 16 1.21x. For the 8-output layers, 4 tiles of 8 channels against the direct 8x8 tile
    /// (whose fit is 0.92): L1's disp-6 (192x320, 32 -> 8) 8.1 -> 5.2-5.5 ms (1.5x, so rate
    /// 1.4), L2's 2.1 -> 1.5-1.7 ms, L3's (48x80) 0.63 -> 0.57-0.59 ms; it lost on conv1b (16
    /// outputs) to the direct 10x16 tile, 7.0-7.2 against 6.7 ms, so [`choose`] takes it only
    /// for 8 outputs. It adds 3.2 s to PyDNet's first frame with an empty shader cache.
    VARIANTS;
    T4C32: "conv2d_winograd_t4c32", "conv2d_winograd_t4c32.wgsl", 4 tiles, 32 channels, rate 1.9;
    T4C8: "conv2d_winograd_t4c8", "conv2d_winograd_t4c8.wgsl", 4 tiles, 8 channels, rate 1.4;
}

/// True when a Winograd kernel can run `p` over inputs of `c0` and `c1` channels: 3x3 stride
/// 1, input channels in multiples of 4 (vec4 loads), outputs a multiple of 4 (vec4 stores)
/// and at least 8 (narrower layers waste most of a block).
pub fn fits(p: &Conv2d, (c0, c1): (usize, usize)) -> bool {
    p.kh == 3
        && p.kw == 3
        && p.stride == 1
        && c0.is_multiple_of(4)
        && c1.is_multiple_of(4)
        && p.cout.is_multiple_of(4)
        && p.cout >= 8
}

/// How well `v` runs a layer writing `cout` channels of `out`, on the scale of
/// [`super::conv2d_px4::fit`]: its rate times the share of its computed pixels (along x and
/// y), lanes and block channels that are outputs (a 24x40 map: 48 columns computed for 40 on
/// 18 cells for 24 lanes, 0.63).
pub fn fit(v: &Variant, out: Size, cout: usize) -> f64 {
    let wide = M * v.tiles;
    let (xblocks, yblocks) = (out.w.div_ceil(wide), out.h.div_ceil(M));
    let pixels = (out.w * out.h) as f64 / (xblocks * wide * yblocks * M) as f64;
    let cells = xblocks * yblocks;
    let lanes = cells as f64 / cells.next_multiple_of(LANES) as f64;
    let channels = cout as f64 / cout.next_multiple_of(v.block) as f64;
    v.rate * pixels * lanes * channels
}

/// The variant to run `p` writing `out` instead of a direct kernel of fit `direct`: the
/// variant of the narrowest block that holds the outputs (the widest where none does), as the
/// px tiles go, if its [`fit`] beats `direct` (or whatever `direct` is where `forced`), `None`
/// where no variant fits the layer. By block, not by best fit: the rates are each against
/// the direct tile of their layers (8x8 for 8 outputs), which 16-output layers do not share.
pub fn choose(
    p: &Conv2d,
    channels: (usize, usize),
    out: Size,
    direct: f64,
    forced: bool,
) -> Option<&'static Variant> {
    if !fits(p, channels) {
        return None;
    }
    let holds = VARIANTS
        .iter()
        .filter(|v| v.block >= p.cout)
        .min_by_key(|v| v.block);
    let v = holds.or_else(|| VARIANTS.iter().max_by_key(|v| v.block))?;
    (forced || fit(v, out, p.cout) > direct).then_some(v)
}

/// `sum_k coefs[k] * terms[k]` in WGSL, without the zero terms.
fn lin(coefs: &[f64], terms: &[String]) -> String {
    let mut out = String::new();
    for (&c, t) in coefs.iter().zip(terms) {
        if c == 0.0 {
            continue;
        }
        let term = if c.abs() == 1.0 {
            t.clone()
        } else {
            format!("{:?} * {t}", c.abs())
        };
        out = match (out.is_empty(), c < 0.0) {
            (true, false) => term,
            (true, true) => format!("-{term}"),
            (false, false) => format!("{out} + {term}"),
            (false, true) => format!("{out} - {term}"),
        };
    }
    out
}

/// The WGSL of `v`, unrolled over the patch, tiles and channels.
// Indexed loops: the transforms read as their matrix formulas.
#[allow(clippy::needless_range_loop)]
pub fn source(v: &Variant) -> String {
    let tiles = v.tiles;
    let (block, quads) = (v.block, v.block / 4);
    let positions = N * N;
    // Weight vec4s per group of 4 input channels: positions x 4 input channels x quads.
    let wvecs = positions * 4 * quads;
    let loads = wvecs / LANES;
    let cols = M * (tiles - 1) + N;
    let mut s = String::new();
    let mut line = |t: &str| {
        s.push_str(t);
        s.push('\n');
    };
    line(&format!(
        "// GENERATED by src/gpu/kernels/conv2d_winograd.rs (`source` of the {} variant); do not\n\
         // edit: a test checks this file against the generator (WGDEPTH_BLESS=1 cargo test rewrites\n\
         // it). 3x3 stride-1 conv as Winograd F(4x4,3x3), for adapters with 8-lane subgroups:\n\
         // {tiles} 4x4 output tiles along x times {block} output channels per invocation, the input\n\
         // patch transformed per group of 4 input channels, weights transformed at load and laid\n\
         // out [block][cin / 4][position][cin % 4][{block}], loaded once per subgroup and\n\
         // broadcast. Requires epilogue.wgsl.\n",
        v.kernel.name
    ));
    line(PARAMS_WGSL);
    line("@group(0) @binding(0) var<uniform> p: Params;");
    line("@group(0) @binding(1) var<storage, read> in0: array<st4>;");
    line(
        "// Unused: a concat's second input is read through in0, which the executor binds over\n\
         // both (they lie side by side, the second at p.in1_offset).",
    );
    line("@group(0) @binding(2) var<storage, read> in1: array<st4>;");
    line("@group(0) @binding(3) var<storage, read> wts: array<st4>;");
    line("@group(0) @binding(4) var<storage, read> bias: array<st4>;");
    line("@group(0) @binding(5) var<storage, read_write> dst: array<st4>;\n");
    for t in 0..tiles {
        for pos in 0..positions {
            for j in 0..quads {
                line(&format!("var<private> m{t}_{pos}_{j}: vec4<f32>;"));
            }
        }
    }
    line("");
    line(
        "// Adds input-channel group g of the input at vec4 `base` of in0 (c4 vec4s a pixel), its\n\
         // patch at (y_start, x_start), into the products.",
    );
    {
        line(
            "fn group(lane: u32, y_start: i32, x_start: i32, base: u32, c4: u32, g: u32, wbase: u32) {",
        );
        for r in 0..N {
            line(&format!("    let iy{r} = y_start + {r};"));
            line(&format!(
                "    let row{r} = u32(clamp(iy{r}, 0, i32(p.in_h) - 1)) * p.in_w;"
            ));
            line(&format!(
                "    let y{r}_ok = iy{r} >= 0 && iy{r} < i32(p.in_h);"
            ));
        }
        // Column by column: its 6 loads, then its rows' transform (t = B^T d), shared by the
        // tiles that overlap there; the columns' transform (v = t B) comes per position below.
        for c in 0..cols {
            for r in 0..N {
                line(&format!(
                    "    let d{r}_{c} = select(vec4<f32>(0.0), vec4<f32>(in0[base + (row{r} + u32(clamp(x_start + {c}, 0, i32(p.in_w) - 1))) * c4 + g]), y{r}_ok && x_start + {c} >= 0 && x_start + {c} < i32(p.in_w));"
                ));
            }
            for i in 0..N {
                let terms: Vec<String> = (0..N).map(|r| format!("d{r}_{c}")).collect();
                line(&format!("    let t{i}_{c} = {};", lin(&BT[i], &terms)));
            }
        }
        // Each position's transformed inputs (v = t B) and weights are made right before its
        // products: on llvmpipe every storage load is a loop over the lanes, which nothing is
        // moved across, so what is made early stays live (and spilled) until used. PyDNet
        // 640x384's first frame with Mesa's shader cache disabled: 33.2 s with the loads and
        // transforms all up front, 22.7 s with v and the weights per position (same speed);
        // in another sitting 19.1 s with that, 17.1 s with the loads column by column (the
        // Winograd layers 4% faster).
        let comps = [".x", ".y", ".z", ".w"];
        let per_pos = loads / positions;
        assert_eq!(
            per_pos * positions,
            loads,
            "whole weight vec4s per position"
        );
        for pos in 0..positions {
            let (row, col) = (pos / N, pos % N);
            for t in 0..tiles {
                let terms: Vec<String> = (0..N).map(|c| format!("t{row}_{}", M * t + c)).collect();
                line(&format!("    let v{t}_{pos} = {};", lin(&BT[col], &terms)));
            }
            for l in pos * per_pos..(pos + 1) * per_pos {
                line(&format!(
                    "    let w{l} = vec4<f32>(wts[wbase + {}u + lane]);",
                    l * LANES
                ));
            }
            for j in 0..quads {
                for c in 0..4 {
                    let w = (pos * 4 + c) * quads + j;
                    line(&format!(
                        "    let u{pos}_{j}_{c} = subgroupBroadcast(w{}, {}u);",
                        w / LANES,
                        w % LANES
                    ));
                }
                for t in 0..tiles {
                    for (c, comp) in comps.iter().enumerate() {
                        line(&format!(
                            "    m{t}_{pos}_{j} = fma(vec4<f32>(v{t}_{pos}{comp}), u{pos}_{j}_{c}, m{t}_{pos}_{j});"
                        ));
                    }
                }
            }
        }
        line("}\n");
    }
    line(&format!("@compute @workgroup_size({LANES})"));
    line(
        "fn main(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {",
    );
    line("    // All invocations are active here, so the exclusive count is the subgroup lane.");
    line("    let lane = subgroupExclusiveAdd(1u);");
    line("    // Each workgroup (one subgroup) takes one job: 8 cells (a lane each) of one block.");
    line(&format!(
        "    let xblocks = (p.out_w + {}u) / {}u;",
        M * tiles - 1,
        M * tiles
    ));
    line(&format!(
        "    let cells = ((p.out_h + {}u) / {M}u) * xblocks;",
        M - 1
    ));
    line(&format!(
        "    let groups = (cells + {}u) / {LANES}u;",
        LANES - 1
    ));
    line(&format!("    let jobs = groups * (p.groups4 / {quads}u);"));
    line("    let job_raw = wid.x + wid.z * nwg.x;");
    line("    let job = min(job_raw, jobs - 1u);");
    line("    let block = job / groups;");
    line(&format!(
        "    let cell_raw = (job % groups) * {LANES}u + lane;"
    ));
    line("    let cell = min(cell_raw, cells - 1u);");
    line(&format!("    let oy0 = (cell / xblocks) * {M}u;"));
    line(&format!("    let ox0 = (cell % xblocks) * {}u;", M * tiles));
    for t in 0..tiles {
        for pos in 0..positions {
            for j in 0..quads {
                line(&format!("    m{t}_{pos}_{j} = vec4<f32>(0.0);"));
            }
        }
    }
    line("    let y_start = i32(oy0) - i32(p.pad_top);");
    line("    let x_start = i32(ox0) - i32(p.pad_left);");
    line(&format!(
        "    let base = block * ((p.c0 + p.c1) / 4u) * {wvecs}u;"
    ));
    // One loop over both inputs' channels: a second loop for a concat's second input cost
    // 10-16% on the concat layers, and 9-30% on one-input layers where it ran no iteration.
    line("    let g0 = p.c0 / 4u;");
    line("    for (var g = 0u; g < g0 + p.c1 / 4u; g++) {");
    line("        let second = g >= g0;");
    line(&format!(
        "        group(lane, y_start, x_start, select(0u, p.in1_offset, second), select(g0, p.c1 / 4u, second), select(g, g - g0, second), base + g * {wvecs}u);"
    ));
    line("    }");
    line("    if (job_raw >= jobs || cell_raw >= cells) {");
    line("        return;");
    line("    }");
    // Per tile and quad: rows (a = A^T m), then columns (y = a A), plus the bias.
    for j in 0..quads {
        line(&format!("    let co{j} = block * {block}u + {}u;", 4 * j));
        line(&format!(
            "    let bias{j} = vec4<f32>(bias[block * {quads}u + {j}u]);"
        ));
        for t in 0..tiles {
            for i in 0..M {
                for c in 0..N {
                    let terms: Vec<String> =
                        (0..N).map(|r| format!("m{t}_{}_{j}", r * N + c)).collect();
                    line(&format!(
                        "    let a{t}_{j}_{i}_{c} = {};",
                        lin(&AT[i], &terms)
                    ));
                }
            }
            for r in 0..M {
                for x in 0..M {
                    let terms: Vec<String> = (0..N).map(|c| format!("a{t}_{j}_{r}_{c}")).collect();
                    let xx = M * t + x;
                    line(&format!(
                        "    if (co{j} < p.cout && oy0 + {r}u < p.out_h && ox0 + {xx}u < p.out_w) {{"
                    ));
                    line(&format!(
                        "        dst[((oy0 + {r}u) * p.out_w + ox0 + {xx}u) * (p.cout / 4u) + co{j} / 4u] = st4(activate4({} + bias{j}));",
                        lin(&AT[x], &terms)
                    ));
                    line("    }");
                }
            }
        }
    }
    line("}");
    s
}

/// Weights `[3][3][cin][cout]` transformed (`G g G^T`, in f64) and laid out
/// `[block][cin / 4][position][cin % 4][channel in block]`, cout padded with zeros to whole
/// blocks of `block` channels.
#[allow(clippy::needless_range_loop)]
fn transform(p: &Conv2d, block: usize) -> Vec<f32> {
    let blocks = p.cout.div_ceil(block);
    let (cin4, positions) = (p.cin / 4, N * N);
    let mut w = vec![0.0f32; blocks * p.cin * positions * block];
    for ci in 0..p.cin {
        for co in 0..p.cout {
            let g = |ky: usize, kx: usize| p.weights[((ky * 3 + kx) * p.cin + ci) * p.cout + co];
            for i in 0..N {
                for j in 0..N {
                    let mut u = 0.0f64;
                    for a in 0..3 {
                        for b in 0..3 {
                            u += G[i][a] * g(a, b) as f64 * G[j][b];
                        }
                    }
                    let (b, r) = (co / block, co % block);
                    let pos = i * N + j;
                    w[(((b * cin4 + ci / 4) * positions + pos) * 4 + ci % 4) * block + r] =
                        u as f32;
                }
            }
        }
    }
    w
}

/// Builds the dispatch of the conv `p` over `inputs` (one, or two read as a channel concat)
/// on `v`.
pub fn build(
    f: &mut KernelFactory,
    name: &str,
    p: &Conv2d,
    inputs: &[TensorRef],
    out: TensorRef,
    v: &Variant,
) -> Result<Dispatch> {
    f.count_winograd();
    let blocks = p.cout.div_ceil(v.block);
    let mut b = vec![0.0f32; blocks * v.block];
    b[..p.cout].copy_from_slice(&p.bias);
    let w = transform(p, v.block);
    let cells = out.shape.h.div_ceil(M) * out.shape.w.div_ceil(M * v.tiles);
    let jobs = cells.div_ceil(LANES) * blocks;
    let [x, _, z] = f.fold(name, jobs)?;
    let constants = p.act.constants();
    let launch = ConvLaunch {
        kernel: v.kernel,
        constants: &constants,
        weights: &w,
        bias: &b,
        groups4: blocks * v.block / 4,
        workgroups: [x, 1, z],
        one_binding: f.one_binding(inputs),
    };
    Ok(launch_conv(f, name, p, (inputs, out), launch))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The transforms are F(4x4,3x3)'s: `A^T [(G g G^T) .* (B^T d B)] A` is the 4x4
    /// correlation of a 6x6 patch d with a 3x3 kernel g, checked on integers (exact in f64).
    #[test]
    #[allow(clippy::needless_range_loop)]
    fn transforms_compute_a_3x3_correlation() {
        let d: Vec<Vec<f64>> = (0..N)
            .map(|r| {
                (0..N)
                    .map(|c| ((r * 7 + c * 3) % 11) as f64 - 5.0)
                    .collect()
            })
            .collect();
        let g = [[1.0, -2.0, 3.0], [0.0, 4.0, -1.0], [2.0, 1.0, -3.0f64]];
        let mut u = [[0.0f64; N]; N];
        let mut v = [[0.0f64; N]; N];
        for i in 0..N {
            for j in 0..N {
                for a in 0..3 {
                    for b in 0..3 {
                        u[i][j] += G[i][a] * g[a][b] * G[j][b];
                    }
                }
                for r in 0..N {
                    for c in 0..N {
                        v[i][j] += BT[i][r] * d[r][c] * BT[j][c];
                    }
                }
            }
        }
        for y in 0..M {
            for x in 0..M {
                let mut got = 0.0;
                for i in 0..N {
                    for j in 0..N {
                        got += AT[y][i] * u[i][j] * v[i][j] * AT[x][j];
                    }
                }
                let want: f64 = (0..3)
                    .flat_map(|a| (0..3).map(move |b| (a, b)))
                    .map(|(a, b)| g[a][b] * d[y + a][x + b])
                    .sum();
                assert!(
                    (got - want).abs() < 1e-9,
                    "({y}, {x}): {got} against {want}"
                );
            }
        }
    }

    /// Winograd on maps it fills (PyDNet's 24x40 and up), not from 12x20 down (the direct
    /// 10x16 kernel's fit there is 1): the measured choices (see the README).
    #[test]
    fn choose_takes_winograd_where_it_measured_faster() {
        let conv = |cout| Conv2d {
            kh: 3,
            kw: 3,
            stride: 1,
            padding: crate::ops::Padding::Same,
            cin: 16,
            cout,
            weights: Vec::new(),
            bias: Vec::new(),
            act: crate::ops::Activation::None,
        };
        let pick = |cout, h, w| {
            choose(&conv(cout), (16, 0), Size { w, h }, 1.0, false).map(|v| v.kernel.name)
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
            use crate::gpu::kernels::conv2d_px4::{PX8C8, fit};
            let d = fit(PX8C8, 1, false, Size { w, h }, 8);
            choose(&conv(8), (16, 0), Size { w, h }, d, false).map(|v| v.kernel.name)
        };
        assert_eq!(narrow(192, 320), Some("conv2d_winograd_t4c8"));
        assert_eq!(narrow(48, 80), Some("conv2d_winograd_t4c8"));
        assert_eq!(narrow(24, 40), None);
        assert_eq!(pick(16, 192, 320), None);
        // Odd and 3-channel layers stay direct.
        assert_eq!(pick(18, 192, 320), None);
        assert!(choose(&conv(64), (3, 0), Size { w: 320, h: 192 }, 1.0, false).is_none());
        // Forced, the variant runs even where the direct kernel fits better.
        let forced = choose(&conv(64), (16, 0), Size { w: 10, h: 6 }, 1.0, true);
        assert_eq!(forced.map(|v| v.tiles), Some(4));
    }

    /// The committed shaders are the generator's output (WGDEPTH_BLESS=1 rewrites them).
    #[test]
    fn generated_shaders_are_up_to_date() {
        for v in VARIANTS {
            crate::gpu::shader::assert_generated(v.file, &source(v));
        }
    }
}
