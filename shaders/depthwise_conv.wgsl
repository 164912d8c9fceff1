// Depthwise convolution, HWC activations, weights [KH][KW][C]. One invocation per output
// element; neighbouring invocations take neighbouring channels so loads coalesce.
// Requires epilogue.wgsl.

struct Params {
    in_h: u32,
    in_w: u32,
    c: u32,
    total: u32,      // out_h * out_w * c
    out_h: u32,
    out_w: u32,
    pad_top: u32,
    pad_left: u32,
}

override KH: u32 = 3u;
override KW: u32 = 3u;
override STRIDE: u32 = 1u;

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<f32>;
@group(0) @binding(2) var<storage, read> wts: array<f32>;
@group(0) @binding(3) var<storage, read> bias: array<f32>;
@group(0) @binding(4) var<storage, read_write> dst: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= p.total) {
        return;
    }
    let ch = i % p.c;
    let pix = i / p.c;
    let oy = pix / p.out_w;
    let ox = pix % p.out_w;
    var acc = bias[ch];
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
            acc += src[(u32(iy) * p.in_w + u32(ix)) * p.c + ch] * wts[(ky * KW + kx) * p.c + ch];
        }
    }
    dst[i] = activate(acc);
}
