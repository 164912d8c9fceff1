// Dense 2D convolution, HWC activations, HWIO weights with cout padded to a multiple of
// 4 * COB. One invocation computes one output pixel for 4 * COB consecutive output channels
// (COB vec4 accumulators), so each input value it loads feeds 4 * COB FMAs; the weights it
// reads are the same across the workgroup, so they are broadcast, not gathered. The input is the channel concat of in0 (c0 channels) and in1
// (c1 channels, 0 when there is no concat): the decoder's concat is read, never copied.
// Requires epilogue.wgsl.

struct Params {
    in_h: u32,
    in_w: u32,
    c0: u32,
    c1: u32,
    out_h: u32,
    out_w: u32,
    cout: u32,
    groups4: u32,   // padded cout / 4
    pad_top: u32,
    pad_left: u32,
    pix_per_row: u32, // invocations per dispatch row along x (folding past 65535 workgroups)
    _pad: u32,
}

override KH: u32 = 3u;
override KW: u32 = 3u;
override STRIDE: u32 = 1u;
// vec4 output groups per invocation (1..4).
override COB: u32 = 4u;

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> in0: array<f32>;
@group(0) @binding(2) var<storage, read> in1: array<f32>;
@group(0) @binding(3) var<storage, read> wts: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> bias: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> dst: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let pix = gid.x + gid.z * p.pix_per_row;
    let g0 = gid.y * COB;
    if (pix >= p.out_h * p.out_w) {
        return;
    }
    let oy = pix / p.out_w;
    let ox = pix % p.out_w;
    let cin = p.c0 + p.c1;
    var acc: array<vec4<f32>, 4>;
    for (var j = 0u; j < COB; j++) {
        acc[j] = bias[g0 + j];
    }
    for (var ky = 0u; ky < KH; ky++) {
        let iy = i32(oy * STRIDE + ky) - i32(p.pad_top);
        if (iy < 0 || iy >= i32(p.in_h)) {
            continue;
        }
        for (var kx = 0u; kx < KW; kx++) {
            let ix = i32(ox * STRIDE + kx) - i32(p.pad_left);
            if (ix < 0 || ix >= i32(p.in_w)) {
                continue;
            }
            let ipix = u32(iy) * p.in_w + u32(ix);
            var wi = (ky * KW + kx) * cin * p.groups4 + g0;
            let b0 = ipix * p.c0;
            for (var ci = 0u; ci < p.c0; ci++) {
                let v = in0[b0 + ci];
                for (var j = 0u; j < COB; j++) {
                    acc[j] += v * wts[wi + j];
                }
                wi += p.groups4;
            }
            let b1 = ipix * p.c1;
            for (var ci = 0u; ci < p.c1; ci++) {
                let v = in1[b1 + ci];
                for (var j = 0u; j < COB; j++) {
                    acc[j] += v * wts[wi + j];
                }
                wi += p.groups4;
            }
        }
    }
    for (var j = 0u; j < COB; j++) {
        let r = activate4(acc[j]);
        let co = (g0 + j) * 4u;
        let o = pix * p.cout + co;
        for (var l = 0u; l < 4u; l++) {
            if (co + l < p.cout) {
                dst[o + l] = r[l];
            }
        }
    }
}
