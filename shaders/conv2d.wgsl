// Dense 2D convolution, HWC activations, HWIO weights with cout padded to a multiple of
// 4 * COB. One invocation computes one output pixel for 4 * COB consecutive output channels
// (COB vec4 accumulators), so each input value it loads feeds 4 * COB FMAs; the cout block
// comes from workgroup_id, so the weights it loads are the same across the workgroup.
// The input is the channel concat of in0 (c0 channels) and in1 (c1 channels, 0 when there is
// no concat): the decoder's concat is read, never copied. Inputs are bound as vec4 arrays:
// with VEC4_IN (c0 and c1 multiples of 4) each load brings 4 channels, otherwise single
// channels are read out of the vec4s.
// Control flow stays uniform up to the stores (no early return, padding taps read a clamped
// address and select zero), which keeps the weight loads uniform.
// Requires epilogue.wgsl and one weight-loading prelude: conv2d_weights.wgsl (each
// invocation loads the weights it uses) or conv2d_weights_subgroup.wgsl (a subgroup loads each
// weight row once, cooperatively, and shares it by shuffles).

// `Params` (the uniform p) is declared from the Rust `Conv2dParams` in src/gpu/kernels/conv.rs.

override KH: u32 = 3u;
override KW: u32 = 3u;
override STRIDE: u32 = 1u;
// vec4 output groups per invocation (1..4).
override COB: u32 = 4u;
override VEC4_IN: bool = false;

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> in0: array<st4>;
@group(0) @binding(2) var<storage, read> in1: array<st4>;
@group(0) @binding(3) var<storage, read> wts: array<st4>;
@group(0) @binding(4) var<storage, read> bias: array<st4>;
@group(0) @binding(5) var<storage, read_write> dst: array<st>;

// Accumulators; the weight prelude (conv2d_weights*.wgsl) defines weights_init, fma_row and
// fma_rows4, which add weight rows into them.
var<private> acc: array<vec4<f32>, 4>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    weights_init();
    let npix = p.out_h * p.out_w;
    let pix_raw = gid.x + wid.z * p.pix_per_row;
    let pix = min(pix_raw, npix - 1u);
    let g0 = wid.y * COB;
    let oy = pix / p.out_w;
    let ox = pix % p.out_w;
    let cin = p.c0 + p.c1;
    for (var j = 0u; j < COB; j++) {
        acc[j] = vec4<f32>(bias[g0 + j]);
    }
    for (var ky = 0u; ky < KH; ky++) {
        let iy = i32(oy * STRIDE + ky) - i32(p.pad_top);
        let y_ok = tap_inside(iy, p.in_h);
        let cy = tap_source(iy, p.in_h);
        for (var kx = 0u; kx < KW; kx++) {
            let ix = i32(ox * STRIDE + kx) - i32(p.pad_left);
            // Zero-padding taps read a valid clamped address and select zero (never NaN * 0).
            let ok = y_ok && tap_inside(ix, p.in_w);
            let ipix = cy * p.in_w + tap_source(ix, p.in_w);
            var wi = (ky * KW + kx) * cin * p.groups4 + g0;
            if (VEC4_IN) {
                let b0 = ipix * (p.c0 / 4u);
                for (var c = 0u; c < p.c0 / 4u; c++) {
                    fma_rows4(select(vec4<f32>(0.0), vec4<f32>(in0[b0 + c]), ok), wi);
                    wi += 4u * p.groups4;
                }
                let b1 = ipix * (p.c1 / 4u);
                for (var c = 0u; c < p.c1 / 4u; c++) {
                    fma_rows4(select(vec4<f32>(0.0), vec4<f32>(in1[b1 + c]), ok), wi);
                    wi += 4u * p.groups4;
                }
            } else {
                let b0 = ipix * p.c0;
                for (var ci = 0u; ci < p.c0; ci++) {
                    let e = b0 + ci;
                    fma_row(select(0.0, f32(in0[e / 4u][e % 4u]), ok), wi);
                    wi += p.groups4;
                }
                let b1 = ipix * p.c1;
                for (var ci = 0u; ci < p.c1; ci++) {
                    let e = b1 + ci;
                    fma_row(select(0.0, f32(in1[e / 4u][e % 4u]), ok), wi);
                    wi += p.groups4;
                }
            }
        }
    }
    if (pix_raw >= npix) {
        return;
    }
    for (var j = 0u; j < COB; j++) {
        let r = activate4(acc[j]);
        let co = (g0 + j) * 4u;
        let o = pix * p.cout + co;
        for (var l = 0u; l < 4u; l++) {
            if (co + l < p.cout) {
                dst[o + l] = st(r[l]);
            }
        }
    }
}
