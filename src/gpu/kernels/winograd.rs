//! The Winograd family: F(4x4,3x3) for 3x3 stride-1 convs on CPU adapters with 8-lane
//! subgroups (lavapipe), fused in one pass in the px kernels' style, generated at run time.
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
//! work in about half the time on lavapipe, at a larger rounding error (see the trained-network
//! test's bound).
//!
//! On llvmpipe the input loads are the dearest part (every storage load is a loop over the
//! lanes: loading a third of the patch, the rest aliased, took 22% off), so the block is as
//! wide as the compile allows: 32 channels share each loaded patch. The generated body is
//! large (1152 accumulators), so it costs compile time: PyDNet 640x384's load 1.6 -> 3.4 s
//! against 16 channels, and its first frame with Mesa's shader cache empty 17.5 -> 43.1 s. A
//! concat is read through one binding over both inputs, which the executor places side by
//! side, in the same loop as one input, so one pipeline serves every layer (a second loop for
//! the second input cost 10-16% on the concat layers and, as a pipeline of its own for them,
//! 1.8 s of load). When it runs is the plan's (`gpu::plan::conv`).

use super::conv;
use super::emit::Wgsl;
use crate::gpu::shader::Kernel;

/// The subgroup size the kernels are generated for (they broadcast the weights).
pub const LANES: usize = 8;
/// Input patch side (F(4x4,3x3): 4 + 3 - 1).
const N: usize = 6;
/// Output tile side.
pub const M: usize = 4;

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

/// One generated kernel: tiles and output channels per invocation.
#[derive(Debug)]
pub struct Variant {
    /// 4x4 output tiles along x per invocation.
    pub tiles: usize,
    /// Output channels per invocation, a block (the weights are laid out per block).
    pub block: usize,
    /// Its speed relative to the direct kernel of its layers on maps both fill, measured
    /// (see [`VARIANTS`]); the plan scales it by how well the variant fills a map.
    pub rate: f64,
    /// The kernel.
    pub kernel: &'static Kernel,
}

/// Declares each generated kernel and its [`Variant`] in one line, and `VARIANTS`, with the
/// doc comment given.
macro_rules! winograd_kernels {
    ($(#[$doc:meta])* $all:ident; $($id:ident: $name:literal, $tiles:literal tiles, $block:literal channels, rate $rate:literal;)*) => {
        $(
            static $id: Variant = Variant {
                tiles: $tiles,
                block: $block,
                rate: $rate,
                kernel: &conv::generated($name, || source(&$id), true),
            };
        )*
        $(#[$doc])*
        pub static $all: &[&Variant] = &[$(&$id),*];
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
    /// outputs) to the direct 10x16 tile, 7.0-7.2 against 6.7 ms, so the plan takes it only
    /// for 8 outputs. It adds 3.2 s to PyDNet's first frame with an empty shader cache.
    VARIANTS;
    T4C32: "conv2d_winograd_t4c32", 4 tiles, 32 channels, rate 1.9;
    T4C8: "conv2d_winograd_t4c8", 4 tiles, 8 channels, rate 1.4;
}

crate::gpu::shader::family!(Variant, "Winograd F(4x4,3x3) blocks", VARIANTS, source);

impl Variant {
    /// Jobs (workgroups of one subgroup) for `cout` outputs over an `out_h x out_w` map: one
    /// per `LANES` cells of `tiles` 4x4 tiles and block.
    pub fn jobs(&self, (out_h, out_w): (usize, usize), cout: usize) -> usize {
        let cells = out_h.div_ceil(M) * out_w.div_ceil(M * self.tiles);
        cells.div_ceil(LANES) * cout.div_ceil(self.block)
    }

    /// Weights `[3][3][cin][cout]` transformed (`G g G^T`, in f64) and laid out
    /// `[block][cin / 4][position][cin % 4][channel in block]`, cout padded with zeros to
    /// whole blocks.
    #[allow(clippy::needless_range_loop)]
    pub fn weights(&self, weights: &[f32], (cin, cout): (usize, usize)) -> Vec<f32> {
        let block = self.block;
        let blocks = cout.div_ceil(block);
        let (cin4, positions) = (cin / 4, N * N);
        let mut w = vec![0.0f32; blocks * cin * positions * block];
        for ci in 0..cin {
            for co in 0..cout {
                let g = |ky: usize, kx: usize| weights[((ky * 3 + kx) * cin + ci) * cout + co];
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
pub fn source(v: &Variant) -> String {
    let mut w = Wgsl::default();
    declarations(&mut w, v);
    group(&mut w, v);
    main(&mut w, v);
    w.finish()
}

/// Weight vec4s per group of 4 input channels: positions x 4 input channels x quads.
fn weight_vec4s(v: &Variant) -> usize {
    N * N * 4 * (v.block / 4)
}

/// The header, the bindings and the private products `m{tile}_{position}_{quad}`.
fn declarations(w: &mut Wgsl, v: &Variant) {
    let (tiles, block) = (v.tiles, v.block);
    w.line(&format!(
        "// {}: generated by src/gpu/kernels/winograd.rs when it is compiled.\n\
         // 3x3 stride-1 conv as Winograd F(4x4,3x3), for adapters with 8-lane subgroups:\n\
         // {tiles} 4x4 output tiles along x times {block} output channels per invocation, the input\n\
         // patch transformed per group of 4 input channels, weights transformed at load and laid\n\
         // out [block][cin / 4][position][cin % 4][{block}], loaded once per subgroup and\n\
         // broadcast.\n",
        v.kernel.name
    ));
    w.line(
        "// in1 is unused: a concat's second input is read through in0, which the executor binds\n\
         // over both (they lie side by side, the second at p.in1_offset).",
    );
    let reads = [
        ("in0", "st4"),
        ("in1", "st4"),
        ("wts", "st4"),
        ("bias", "st4"),
    ];
    w.bindings(&reads, ("dst", "st4"));
    for t in 0..tiles {
        for pos in 0..N * N {
            for j in 0..block / 4 {
                w.line(&format!("var<private> m{t}_{pos}_{j}: vec4<f32>;"));
            }
        }
    }
    w.line("");
}

/// `group`: one group of 4 input channels added into the products: the patch loaded and
/// row-transformed column by column, then each position's column transform, weights and
/// products.
fn group(w: &mut Wgsl, v: &Variant) {
    w.line(
        "// Adds input-channel group g of the input at vec4 `base` of in0 (c4 vec4s a pixel), its\n\
         // patch at (y_start, x_start), into the products.",
    );
    w.line(
        "fn group(lane: u32, y_start: i32, x_start: i32, base: u32, c4: u32, g: u32, wbase: u32) {",
    );
    for r in 0..N {
        w.line(&format!("    let iy{r} = y_start + {r};"));
        w.line(&format!(
            "    let row{r} = tap_source(iy{r}, p.in_h) * p.in_w;"
        ));
        w.line(&format!("    let y{r}_ok = tap_inside(iy{r}, p.in_h);"));
    }
    // Column by column: its 6 loads, then its rows' transform (t = B^T d), shared by the
    // tiles that overlap there; the columns' transform (v = t B) comes per position below.
    for c in 0..M * (v.tiles - 1) + N {
        for r in 0..N {
            w.line(&format!(
                "    let d{r}_{c} = select(vec4<f32>(0.0), vec4<f32>(in0[base + (row{r} + tap_source(x_start + {c}, p.in_w)) * c4 + g]), y{r}_ok && tap_inside(x_start + {c}, p.in_w));"
            ));
        }
        let terms: Vec<String> = (0..N).map(|r| format!("d{r}_{c}")).collect();
        for (i, bt) in BT.iter().enumerate() {
            w.line(&format!("    let t{i}_{c} = {};", lin(bt, &terms)));
        }
    }
    // Each position's transformed inputs (v = t B) and weights are made right before its
    // products: on llvmpipe every storage load is a loop over the lanes, which nothing is
    // moved across, so what is made early stays live (and spilled) until used. PyDNet
    // 640x384's first frame with Mesa's shader cache disabled: 33.2 s with the loads and
    // transforms all up front, 22.7 s with v and the weights per position (same speed);
    // in another sitting 19.1 s with that, 17.1 s with the loads column by column (the
    // Winograd layers 4% faster).
    for pos in 0..N * N {
        products(w, v, pos);
    }
    w.line("}\n");
}

/// Position `pos` of every tile: its transformed inputs, its weights broadcast, its FMAs.
fn products(w: &mut Wgsl, v: &Variant, pos: usize) {
    let comps = [".x", ".y", ".z", ".w"];
    let quads = v.block / 4;
    let loads = weight_vec4s(v) / LANES;
    let per_pos = loads / (N * N);
    assert_eq!(per_pos * N * N, loads, "whole weight vec4s per position");
    let (row, col) = (pos / N, pos % N);
    for t in 0..v.tiles {
        let terms: Vec<String> = (0..N).map(|c| format!("t{row}_{}", M * t + c)).collect();
        w.line(&format!("    let v{t}_{pos} = {};", lin(&BT[col], &terms)));
    }
    for l in pos * per_pos..(pos + 1) * per_pos {
        w.line(&format!(
            "    let w{l} = vec4<f32>(wts[wbase + {}u + lane]);",
            l * LANES
        ));
    }
    for j in 0..quads {
        for c in 0..4 {
            let wv = (pos * 4 + c) * quads + j;
            w.line(&format!(
                "    let u{pos}_{j}_{c} = subgroupBroadcast(w{}, {}u);",
                wv / LANES,
                wv % LANES
            ));
        }
        for t in 0..v.tiles {
            for (c, comp) in comps.iter().enumerate() {
                w.line(&format!(
                    "    m{t}_{pos}_{j} = fma(vec4<f32>(v{t}_{pos}{comp}), u{pos}_{j}_{c}, m{t}_{pos}_{j});"
                ));
            }
        }
    }
}

/// `main`: the job's cell and block, the products zeroed, the loop over both inputs'
/// channel groups, then the output transform.
fn main(w: &mut Wgsl, v: &Variant) {
    let (tiles, quads) = (v.tiles, v.block / 4);
    w.line(&format!("@compute @workgroup_size({LANES})"));
    w.line(
        "fn main(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {",
    );
    w.line("    // All invocations are active here, so the exclusive count is the subgroup lane.");
    w.line("    let lane = subgroupExclusiveAdd(1u);");
    w.line(
        "    // Each workgroup (one subgroup) takes one job: 8 cells (a lane each) of one block.",
    );
    w.line(&format!(
        "    let xblocks = (p.out_w + {}u) / {}u;",
        M * tiles - 1,
        M * tiles
    ));
    w.line(&format!(
        "    let cells = ((p.out_h + {}u) / {M}u) * xblocks;",
        M - 1
    ));
    w.line(&format!(
        "    let groups = (cells + {}u) / {LANES}u;",
        LANES - 1
    ));
    w.line(&format!("    let jobs = groups * (p.groups4 / {quads}u);"));
    w.line("    let job_raw = wid.x + wid.z * nwg.x;");
    w.line("    let job = min(job_raw, jobs - 1u);");
    w.line("    let block = job / groups;");
    w.line(&format!(
        "    let cell_raw = (job % groups) * {LANES}u + lane;"
    ));
    w.line("    let cell = min(cell_raw, cells - 1u);");
    w.line(&format!("    let oy0 = (cell / xblocks) * {M}u;"));
    w.line(&format!("    let ox0 = (cell % xblocks) * {}u;", M * tiles));
    channel_loop(w, v);
    w.line("    if (job_raw >= jobs || cell_raw >= cells) {");
    w.line("        return;");
    w.line("    }");
    for j in 0..quads {
        outputs(w, v, j);
    }
    w.line("}");
}

/// The products zeroed, then one loop over both inputs' channel groups.
fn channel_loop(w: &mut Wgsl, v: &Variant) {
    for t in 0..v.tiles {
        for pos in 0..N * N {
            for j in 0..v.block / 4 {
                w.line(&format!("    m{t}_{pos}_{j} = vec4<f32>(0.0);"));
            }
        }
    }
    let wvecs = weight_vec4s(v);
    w.line("    let y_start = i32(oy0) - i32(p.pad_top);");
    w.line("    let x_start = i32(ox0) - i32(p.pad_left);");
    w.line(&format!(
        "    let base = block * ((p.c0 + p.c1) / 4u) * {wvecs}u;"
    ));
    // One loop over both inputs' channels: a second loop for a concat's second input cost
    // 10-16% on the concat layers, and 9-30% on one-input layers where it ran no iteration.
    w.line("    let g0 = p.c0 / 4u;");
    w.line("    for (var g = 0u; g < g0 + p.c1 / 4u; g++) {");
    w.line("        let second = g >= g0;");
    w.line(&format!(
        "        group(lane, y_start, x_start, select(0u, p.in1_offset, second), select(g0, p.c1 / 4u, second), select(g, g - g0, second), base + g * {wvecs}u);"
    ));
    w.line("    }");
}

/// Quad `j` of every tile: rows (a = A^T m), then columns (y = a A), plus the bias, stored
/// where the outputs exist.
fn outputs(w: &mut Wgsl, v: &Variant, j: usize) {
    let (block, quads) = (v.block, v.block / 4);
    w.line(&format!("    let co{j} = block * {block}u + {}u;", 4 * j));
    w.line(&format!(
        "    let bias{j} = vec4<f32>(bias[block * {quads}u + {j}u]);"
    ));
    for t in 0..v.tiles {
        for (i, at) in AT.iter().enumerate() {
            for c in 0..N {
                let terms: Vec<String> =
                    (0..N).map(|r| format!("m{t}_{}_{j}", r * N + c)).collect();
                w.line(&format!("    let a{t}_{j}_{i}_{c} = {};", lin(at, &terms)));
            }
        }
        for r in 0..M {
            for (x, at) in AT.iter().enumerate() {
                let terms: Vec<String> = (0..N).map(|c| format!("a{t}_{j}_{r}_{c}")).collect();
                let xx = M * t + x;
                w.line(&format!(
                    "    if (co{j} < p.cout && oy0 + {r}u < p.out_h && ox0 + {xx}u < p.out_w) {{"
                ));
                w.line(&format!(
                    "        dst[((oy0 + {r}u) * p.out_w + ox0 + {xx}u) * (p.cout / 4u) + co{j} / 4u] = st4(activate4({} + bias{j}));",
                    lin(at, &terms)
                ));
                w.line("    }");
            }
        }
    }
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
}
