// Resize of an HWC tensor to any size, one invocation per output element, with an optional
// skip tensor added (out = resize(x) + skip) so FastDepth's upsample-and-add is one pass.
// Requires resize_common.wgsl (Params, MODE, HAS_SKIP, the coordinate rule).

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<st>;
@group(0) @binding(2) var<storage, read> skip: array<st>;
@group(0) @binding(3) var<storage, read_write> dst: array<st>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= p.total) {
        return;
    }
    let ch = i % p.c;
    let pix = i / p.c;
    let y = pix / p.out_w;
    let x = pix % p.out_w;
    let sy = source(y, p.in_h, p.scale_y);
    let sx = source(x, p.in_w, p.scale_x);
    let y0 = u32(sy.x);
    let y1 = u32(sy.y);
    let x0 = u32(sx.x);
    let x1 = u32(sx.y);
    let tx = sx.z;
    let ty = sy.z;
    let top = (1.0 - tx) * f32(src[(y0 * p.in_w + x0) * p.c + ch]) + tx * f32(src[(y0 * p.in_w + x1) * p.c + ch]);
    let bottom = (1.0 - tx) * f32(src[(y1 * p.in_w + x0) * p.c + ch]) + tx * f32(src[(y1 * p.in_w + x1) * p.c + ch]);
    var v = (1.0 - ty) * top + ty * bottom;
    if (HAS_SKIP) {
        v += f32(skip[i]);
    }
    dst[i] = st(v);
}
