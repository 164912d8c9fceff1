//! EXPERIMENT: fused Winograd F(2x2,3x3) for 3x3 stride-1 convs on CPU adapters with 8-lane
//! subgroups, in the px kernels' style (named accumulators, broadcast weights).

use super::conv2d::{Conv2dParams, ConvLaunch, launch_conv};
use super::{Dispatch, KernelFactory, TensorRef};
use crate::error::Result;
use crate::gpu::shader::{Binding, EPILOGUE, Kernel, STORAGE, UniformParams};
use crate::ops::Conv2d;
use crate::wgsl;

/// Tiles (2x2 outputs each) along x per invocation.
pub const TILES: usize = 2;
/// vec4s of output channels per invocation.
pub const QUADS: usize = 2;
const LANES: usize = 8;

/// The experimental kernel.
pub static KERNEL: Kernel = Kernel {
    name: "conv2d_wino",
    parts: &[STORAGE, EPILOGUE, wgsl!("conv2d_wino.wgsl")],
    bindings: &[
        Binding::Uniform,
        Binding::Read,
        Binding::Read,
        Binding::Read,
        Binding::Read,
        Binding::ReadWrite,
    ],
    params: Some(Conv2dParams::LAYOUT),
    subgroups: true,
};

/// The WGSL.
pub fn source() -> String {
    let (t_n, q_n) = (TILES, QUADS);
    let cols = 2 * t_n + 2;
    let block = 4 * q_n;
    // weight vec4s per group of 4 input channels: 16 positions x 4 cin x quads
    let wvecs = 16 * 4 * q_n;
    let loads = wvecs / LANES;
    let mut s = String::new();
    let mut line = |t: &str| {
        s.push_str(t);
        s.push('\n');
    };
    line("// GENERATED (experiment) by src/gpu/kernels/winograd.rs");
    line(
        "struct Params {\n    in_h: u32,\n    in_w: u32,\n    c0: u32,\n    c1: u32,\n    out_h: u32,\n    out_w: u32,\n    cout: u32,\n    groups4: u32,\n    pad_top: u32,\n    pad_left: u32,\n    pix_per_row: u32,\n    _pad: u32,\n}\n",
    );
    line("@group(0) @binding(0) var<uniform> p: Params;");
    line("@group(0) @binding(1) var<storage, read> in0: array<st4>;");
    line("@group(0) @binding(2) var<storage, read> in1: array<st4>;");
    line("@group(0) @binding(3) var<storage, read> wts: array<st4>;");
    line("@group(0) @binding(4) var<storage, read> bias: array<st4>;");
    line("@group(0) @binding(5) var<storage, read_write> dst: array<st>;\n");
    for t in 0..t_n {
        for pos in 0..16 {
            for j in 0..q_n {
                line(&format!("var<private> m{t}_{pos}_{j}: vec4<f32>;"));
            }
        }
    }
    line("var<private> wstride: u32;\n");
    for (name, c) in [("in0", "p.c0"), ("in1", "p.c1")] {
        line(&format!(
            "fn taps_{name}(lane: u32, y_start: i32, x_start: i32, g: u32, wbase: u32) {{"
        ));
        line(&format!("    let c4 = {c} / 4u;"));
        for r in 0..4 {
            line(&format!("    let iy{r} = y_start + {r};"));
            line(&format!(
                "    let row{r} = u32(clamp(iy{r}, 0, i32(p.in_h) - 1)) * p.in_w;"
            ));
            line(&format!(
                "    let y{r}ok = iy{r} >= 0 && iy{r} < i32(p.in_h);"
            ));
            for c in 0..cols {
                line(&format!(
                    "    let d{r}_{c} = select(vec4<f32>(0.0), vec4<f32>({name}[(row{r} + u32(clamp(x_start + {c}, 0, i32(p.in_w) - 1))) * c4 + g]), y{r}ok && x_start + {c} >= 0 && x_start + {c} < i32(p.in_w));"
                ));
            }
        }
        // B^T d B per tile.
        for t in 0..t_n {
            for c in 0..4 {
                let cc = 2 * t + c;
                line(&format!("    let b{t}_0_{c} = d0_{cc} - d2_{cc};"));
                line(&format!("    let b{t}_1_{c} = d1_{cc} + d2_{cc};"));
                line(&format!("    let b{t}_2_{c} = d2_{cc} - d1_{cc};"));
                line(&format!("    let b{t}_3_{c} = d1_{cc} - d3_{cc};"));
            }
            for i in 0..4 {
                line(&format!(
                    "    let v{t}_{} = b{t}_{i}_0 - b{t}_{i}_2;",
                    i * 4
                ));
                line(&format!(
                    "    let v{t}_{} = b{t}_{i}_1 + b{t}_{i}_2;",
                    i * 4 + 1
                ));
                line(&format!(
                    "    let v{t}_{} = b{t}_{i}_2 - b{t}_{i}_1;",
                    i * 4 + 2
                ));
                line(&format!(
                    "    let v{t}_{} = b{t}_{i}_1 - b{t}_{i}_3;",
                    i * 4 + 3
                ));
            }
        }
        for l in 0..loads {
            line(&format!(
                "    let w{l} = vec4<f32>(wts[wbase + {}u + lane]);",
                l * LANES
            ));
        }
        // weight vec4 index within the group: (pos * 4 + c) * quads + j
        for pos in 0..16 {
            for c in 0..4 {
                for j in 0..q_n {
                    let v = (pos * 4 + c) * q_n + j;
                    line(&format!(
                        "    let u{pos}_{c}_{j} = subgroupBroadcast(w{}, {}u);",
                        v / LANES,
                        v % LANES
                    ));
                }
            }
        }
        let comp = [".x", ".y", ".z", ".w"];
        for t in 0..t_n {
            for pos in 0..16 {
                for (c, cm) in comp.iter().enumerate() {
                    for j in 0..q_n {
                        line(&format!(
                            "    m{t}_{pos}_{j} = fma(vec4<f32>(v{t}_{pos}{cm}), u{pos}_{c}_{j}, m{t}_{pos}_{j});"
                        ));
                    }
                }
            }
        }
        line("}\n");
    }
    line("@compute @workgroup_size(8)");
    line(
        "fn main(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {",
    );
    line("    let lane = subgroupExclusiveAdd(1u);");
    line(&format!(
        "    let xblocks = (p.out_w + {}u) / {}u;",
        2 * t_n - 1,
        2 * t_n
    ));
    line("    let cells = ((p.out_h + 1u) / 2u) * xblocks;");
    line("    let groups = (cells + 7u) / 8u;");
    line(&format!("    let jobs = groups * (p.groups4 / {q_n}u);"));
    line("    let job_raw = wid.x + wid.z * nwg.x;");
    line("    let job = min(job_raw, jobs - 1u);");
    line("    let block = job / groups;");
    line("    let cell_raw = (job % groups) * 8u + lane;");
    line("    let cell = min(cell_raw, cells - 1u);");
    line("    let oy0 = (cell / xblocks) * 2u;");
    line(&format!("    let ox0 = (cell % xblocks) * {}u;", 2 * t_n));
    line(&format!("    wstride = {wvecs}u;"));
    for t in 0..t_n {
        for pos in 0..16 {
            for j in 0..q_n {
                line(&format!("    m{t}_{pos}_{j} = vec4<f32>(0.0);"));
            }
        }
    }
    line("    let iy0 = i32(oy0) - i32(p.pad_top);");
    line("    let x_start = i32(ox0) - i32(p.pad_left);");
    line("    let cin4 = (p.c0 + p.c1) / 4u;");
    line("    let base = block * cin4 * wstride;");
    line("    for (var g = 0u; g < p.c0 / 4u; g++) {");
    line("        taps_in0(lane, iy0, x_start, g, base + g * wstride);");
    line("    }");
    line("    for (var g = 0u; g < p.c1 / 4u; g++) {");
    line("        taps_in1(lane, iy0, x_start, g, base + (p.c0 / 4u + g) * wstride);");
    line("    }");
    line("    if (job_raw >= jobs || cell_raw >= cells) {");
    line("        return;");
    line("    }");
    // A^T M A
    for t in 0..t_n {
        for j in 0..q_n {
            let m = |i: usize, c: usize| format!("m{t}_{}_{j}", i * 4 + c);
            for c in 0..4 {
                line(&format!(
                    "    let a{t}_{j}_0_{c} = {} + {} + {};",
                    m(0, c),
                    m(1, c),
                    m(2, c)
                ));
                line(&format!(
                    "    let a{t}_{j}_1_{c} = {} - {} - {};",
                    m(1, c),
                    m(2, c),
                    m(3, c)
                ));
            }
            line(&format!("    let bias{t}_{j} = vec4<f32>(bias[block * {q_n}u + {j}u]);"));
            for r in 0..2 {
                line(&format!(
                    "    let y{t}_{j}_{r}_0 = a{t}_{j}_{r}_0 + a{t}_{j}_{r}_1 + a{t}_{j}_{r}_2 + bias{t}_{j};"
                ));
                line(&format!(
                    "    let y{t}_{j}_{r}_1 = a{t}_{j}_{r}_1 - a{t}_{j}_{r}_2 - a{t}_{j}_{r}_3 + bias{t}_{j};"
                ));
                for x in 0..2 {
                    line(&format!(
                        "    if (oy0 + {r}u < p.out_h && ox0 + {}u < p.out_w) {{",
                        2 * t + x
                    ));
                    line(&format!(
                        "        store((((oy0 + {r}u) * p.out_w) + ox0 + {}u) * p.cout, block * {block}u + {}u, activate4(y{t}_{j}_{r}_{x}));",
                        2 * t + x,
                        4 * j
                    ));
                    line("    }");
                }
            }
        }
    }
    line("}\n");
    line("fn store(o: u32, co: u32, r: vec4<f32>) {");
    line("    for (var l = 0u; l < 4u; l++) {");
    line("        if (co + l < p.cout) {");
    line("            dst[o + co + l] = st(r[l]);");
    line("        }");
    line("    }");
    line("}");
    s
}

/// Weights `[3][3][cin][cout]` transformed (G g G^T) and laid out
/// `[block][cin/4][pos 16][c 4][quads][4]`.
fn transform(p: &Conv2d) -> Vec<f32> {
    let block = 4 * QUADS;
    let blocks = p.cout.div_ceil(block);
    let g = [
        [1.0, 0.0, 0.0],
        [0.5, 0.5, 0.5],
        [0.5, -0.5, 0.5],
        [0.0, 0.0, 1.0f32],
    ];
    let cin4 = p.cin / 4;
    let mut w = vec![0.0f32; blocks * cin4 * 16 * 4 * block];
    for ci in 0..p.cin {
        for co in 0..p.cout {
            let k = |ky: usize, kx: usize| p.weights[((ky * 3 + kx) * p.cin + ci) * p.cout + co];
            for i in 0..4 {
                for jj in 0..4 {
                    let mut u = 0.0;
                    for a in 0..3 {
                        for b in 0..3 {
                            u += g[i][a] * k(a, b) * g[jj][b];
                        }
                    }
                    let pos = i * 4 + jj;
                    let (bl, r) = (co / block, co % block);
                    let idx = ((((bl * cin4 + ci / 4) * 16 + pos) * 4 + ci % 4) * block) + r;
                    w[idx] = u;
                }
            }
        }
    }
    w
}

/// Builds the experimental dispatch.
pub fn build(
    f: &mut KernelFactory,
    name: &str,
    p: &Conv2d,
    inputs: &[TensorRef],
    out: TensorRef,
) -> Result<Dispatch> {
    let block = 4 * QUADS;
    let blocks = p.cout.div_ceil(block);
    let mut b = vec![0.0f32; blocks * block];
    b[..p.cout].copy_from_slice(&p.bias);
    let w = transform(p);
    let cells = out.shape.h.div_ceil(2) * out.shape.w.div_ceil(2 * TILES);
    let jobs = cells.div_ceil(LANES) * blocks;
    let [x, _, z] = f.fold(name, jobs)?;
    let constants = p.act.constants();
    let launch = ConvLaunch {
        kernel: &KERNEL,
        constants: &constants,
        weights: &w,
        bias: &b,
        groups4: blocks * QUADS,
        workgroups: [x, 1, z],
    };
    Ok(launch_conv(f, name, p, (inputs, out), launch))
}

#[cfg(test)]
mod tests {
    #[test]
    fn generated_shaders_are_up_to_date() {
        crate::gpu::shader::assert_generated("conv2d_wino.wgsl", &super::source());
    }
}
