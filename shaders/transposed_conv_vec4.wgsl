// transposed_conv.wgsl for channels in multiples of 4, one invocation per output pixel and
// group of 4 output channels, every load a vec4: for CPU adapters (lavapipe), where each
// storage load is a loop over the SIMD lanes whatever its width. Per tap that reaches the
// pixel, each input vec4 (4 input channels) meets the 4 weight vec4s of those channels, so a
// tap of 8 input channels is 2 + 8 loads for 4 outputs instead of 16 loads for each.
// Requires epilogue.wgsl and transposed_conv_common.wgsl.

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<st4>;
@group(0) @binding(2) var<storage, read> wts: array<st4>;
@group(0) @binding(3) var<storage, read> bias: array<st4>;
@group(0) @binding(4) var<storage, read_write> dst: array<st4>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= p.total) {
        return;
    }
    let co4 = p.cout / 4u;
    let ci4 = p.cin / 4u;
    let g = i % co4;
    let pix = i / co4;
    let oy = pix / p.out_w;
    let ox = pix % p.out_w;
    var acc = vec4<f32>(bias[g]);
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
            let x0 = (iy * p.in_w + ix) * ci4;
            // Weights [ky][kx][cin][cout]: input channel c's output vec4 g.
            let w0 = (ky * KW + kx) * p.cin * co4 + g;
            for (var c = 0u; c < ci4; c++) {
                let x = vec4<f32>(src[x0 + c]);
                let w = w0 + 4u * c * co4;
                acc = fma(vec4<f32>(x.x), vec4<f32>(wts[w]), acc);
                acc = fma(vec4<f32>(x.y), vec4<f32>(wts[w + co4]), acc);
                acc = fma(vec4<f32>(x.z), vec4<f32>(wts[w + 2u * co4]), acc);
                acc = fma(vec4<f32>(x.w), vec4<f32>(wts[w + 3u * co4]), acc);
            }
        }
    }
    dst[i] = st4(activate4(acc));
}
