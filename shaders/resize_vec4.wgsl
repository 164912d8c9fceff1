// resize.wgsl for channels in multiples of 4, one invocation per output pixel and group of 4
// channels, every load a vec4: for CPU adapters (lavapipe), where each storage load is a loop
// over the SIMD lanes whatever its width. The same arithmetic per component as resize.wgsl;
// nearest reads one source pixel instead of blending four.
// Requires resize_common.wgsl.

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<st4>;
@group(0) @binding(2) var<storage, read> skip: array<st4>;
@group(0) @binding(3) var<storage, read_write> dst: array<st4>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= p.total) {
        return;
    }
    let c4 = p.c / 4u;
    let g = i % c4;
    let pix = i / c4;
    let y = pix / p.out_w;
    let x = pix % p.out_w;
    let sy = source(y, p.in_h, p.scale_y);
    let sx = source(x, p.in_w, p.scale_x);
    let y0 = u32(sy.x);
    let y1 = u32(sy.y);
    let x0 = u32(sx.x);
    let x1 = u32(sx.y);
    var v: vec4<f32>;
    if (MODE == 2u) {
        v = vec4<f32>(src[(y0 * p.in_w + x0) * c4 + g]);
    } else {
        let tx = sx.z;
        let ty = sy.z;
        let top = (1.0 - tx) * vec4<f32>(src[(y0 * p.in_w + x0) * c4 + g]) + tx * vec4<f32>(src[(y0 * p.in_w + x1) * c4 + g]);
        let bottom = (1.0 - tx) * vec4<f32>(src[(y1 * p.in_w + x0) * c4 + g]) + tx * vec4<f32>(src[(y1 * p.in_w + x1) * c4 + g]);
        v = (1.0 - ty) * top + ty * bottom;
    }
    if (HAS_SKIP) {
        v += vec4<f32>(skip[i]);
    }
    dst[i] = st4(v);
}
