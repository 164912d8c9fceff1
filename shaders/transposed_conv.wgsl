// Transposed 2D convolution, HWC activations, weights [KH][KW][cin][cout], gathered: one
// invocation per output element (pixel, channel) sums x[iy, ix, ci] * w[ky, kx, ci, co] over
// the taps that reach it, iy * STRIDE_Y + ky - crop_top = oy (the same along x). PyDNet's
// upsamplers are 8 -> 8 channels, 2x2 stride 2: one tap per output, so the loop is short.
// Requires epilogue.wgsl and transposed_conv_common.wgsl.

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
    let co = i % p.cout;
    let pix = i / p.cout;
    let oy = pix / p.out_w;
    let ox = pix % p.out_w;
    var acc = f32(bias[co]);
    for (var ky = 0u; ky < KH; ky++) {
        let sy = source(oy, p.crop_top, ky, p.in_h, STRIDE_Y);
        if (sy < 0) {
            continue;
        }
        let iy = u32(sy);
        for (var kx = 0u; kx < KW; kx++) {
            let sx = source(ox, p.crop_left, kx, p.in_w, STRIDE_X);
            if (sx < 0) {
                continue;
            }
            let ix = u32(sx);
            let x0 = (iy * p.in_w + ix) * p.cin;
            let w0 = (ky * KW + kx) * p.cin;
            for (var ci = 0u; ci < p.cin; ci++) {
                acc += f32(src[x0 + ci]) * f32(wts[(w0 + ci) * p.cout + co]);
            }
        }
    }
    dst[i] = st(activate(acc));
}
