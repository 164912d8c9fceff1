// Depthwise convolution, HWC activations, weights [KH][KW][C]. One invocation computes PIX
// horizontally adjacent outputs of one channel: per kernel row it loads the input segment
// those outputs share ((PIX - 1) * STRIDE + KW values) and the row's KW weights once, so a
// 5x5 stride-1 layer with PIX = 4 loads 8 + 5 values per row instead of 4 * (5 + 5).
// Neighbouring invocations take neighbouring channels, so loads coalesce.
// Requires epilogue.wgsl.

// `Params` (the uniform p) is declared from the Rust `DepthwiseParams` in src/gpu/kernels/depthwise.rs.

override KH: u32 = 3u;
override KW: u32 = 3u;
override STRIDE: u32 = 1u;
// Outputs per invocation along x (1..4); the segment below holds (PIX - 1) * STRIDE + KW <= 16.
override PIX: u32 = 4u;

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<st>;
@group(0) @binding(2) var<storage, read> wts: array<st>;
@group(0) @binding(3) var<storage, read> bias: array<st>;
@group(0) @binding(4) var<storage, read_write> dst: array<st>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= p.total) {
        return;
    }
    let x_blocks = (p.out_w + PIX - 1u) / PIX;
    let ch = i % p.c;
    let cell = i / p.c;
    let oy = cell / x_blocks;
    let ox0 = (cell % x_blocks) * PIX;
    let seg_len = (PIX - 1u) * STRIDE + KW;
    let ix0 = i32(ox0 * STRIDE) - i32(p.pad_left);
    var acc: array<f32, 4>;
    for (var k = 0u; k < PIX; k++) {
        acc[k] = f32(bias[ch]);
    }
    var seg: array<f32, 16>;
    for (var ky = 0u; ky < KH; ky++) {
        let iy = i32(oy * STRIDE + ky) - i32(p.pad_top);
        if (iy < 0 || iy >= i32(p.in_h)) {
            continue;
        }
        let row = u32(iy) * p.in_w;
        for (var t = 0u; t < seg_len; t++) {
            let ix = ix0 + i32(t);
            var v = 0.0;
            if (ix >= 0 && ix < i32(p.in_w)) {
                v = f32(src[(row + u32(ix)) * p.c + ch]);
            }
            seg[t] = v;
        }
        for (var kx = 0u; kx < KW; kx++) {
            let w = f32(wts[(ky * KW + kx) * p.c + ch]);
            for (var k = 0u; k < PIX; k++) {
                acc[k] += seg[k * STRIDE + kx] * w;
            }
        }
    }
    for (var k = 0u; k < PIX; k++) {
        let ox = ox0 + k;
        if (ox < p.out_w) {
            dst[((oy * p.out_w) + ox) * p.c + ch] = st(activate(acc[k]));
        }
    }
}
