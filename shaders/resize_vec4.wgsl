// resize.wgsl for channels in multiples of 4, one invocation per output pixel and group of 4
// channels, every load a vec4: for CPU adapters (lavapipe), where each storage load is a loop
// over the SIMD lanes whatever its width. The same arithmetic per component as resize.wgsl;
// nearest reads one source pixel instead of blending four.
// MODE: 0 TF legacy bilinear (s = d * scale), 1 PyTorch half-pixel bilinear
// (s = max((d + 0.5) * scale - 0.5, 0)), 2 nearest (s = floor(d * scale)), 3 bilinear with
// align_corners (s = d * scale again; only the scale differs).
// scale = in / out, or (in - 1) / (out - 1) for MODE 3, computed in f32 on the host exactly
// as the CPU reference does (ops::ResizeMode::scale).

struct Params {
    in_h: u32,
    in_w: u32,
    c: u32,
    total: u32,
    out_h: u32,
    out_w: u32,
    scale_y: f32,
    scale_x: f32,
}

override MODE: u32 = 0u;
override HAS_SKIP: bool = false;

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> skip: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> dst: array<vec4<f32>>;

// Returns (i0, i1) and the blend weight t of output coordinate d along one axis.
fn source(d: u32, in_size: u32, scale: f32) -> vec3<f32> {
    let last = in_size - 1u;
    if (MODE == 2u) {
        let i = min(u32(floor(f32(d) * scale)), last);
        return vec3<f32>(f32(i), f32(i), 0.0);
    }
    var s = f32(d) * scale;
    if (MODE == 1u) {
        s = max((f32(d) + 0.5) * scale - 0.5, 0.0);
    }
    let i0 = min(u32(floor(s)), last);
    let i1 = min(i0 + 1u, last);
    return vec3<f32>(f32(i0), f32(i1), s - f32(i0));
}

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
        v = src[(y0 * p.in_w + x0) * c4 + g];
    } else {
        let tx = sx.z;
        let ty = sy.z;
        let top = (1.0 - tx) * src[(y0 * p.in_w + x0) * c4 + g] + tx * src[(y0 * p.in_w + x1) * c4 + g];
        let bottom = (1.0 - tx) * src[(y1 * p.in_w + x0) * c4 + g] + tx * src[(y1 * p.in_w + x1) * c4 + g];
        v = (1.0 - ty) * top + ty * bottom;
    }
    if (HAS_SKIP) {
        v += skip[i];
    }
    dst[i] = v;
}
