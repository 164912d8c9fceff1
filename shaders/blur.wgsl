// One pass of a separable blur of an HWC image along AXIS (0 = x, 1 = y), one invocation per
// output element, borders reflected without repeating the edge (OpenCV's BORDER_REFLECT_101),
// as often as a kernel wider than the image needs.

// `Params` (the uniform p) is declared from the Rust `BlurParams` in src/gpu/kernels/image.rs.

override AXIS: u32 = 0u;

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<f32>;
@group(0) @binding(2) var<storage, read> wts: array<f32>;
@group(0) @binding(3) var<storage, read_write> dst: array<f32>;

fn reflect101(i: i32, n: i32) -> i32 {
    if (n == 1) {
        return 0;
    }
    var j = i;
    while (j < 0 || j >= n) {
        if (j < 0) {
            j = -j;
        } else {
            j = 2 * n - 2 - j;
        }
    }
    return j;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= p.total) {
        return;
    }
    let ch = i % p.c;
    let pix = i / p.c;
    let y = i32(pix / p.w);
    let x = i32(pix % p.w);
    let r = i32(p.taps / 2u);
    var acc = 0.0;
    for (var k = 0u; k < p.taps; k++) {
        let d = i32(k) - r;
        var yy = y;
        var xx = x;
        if (AXIS == 0u) {
            xx = reflect101(x + d, i32(p.w));
        } else {
            yy = reflect101(y + d, i32(p.h));
        }
        acc += wts[k] * src[(u32(yy) * p.w + u32(xx)) * p.c + ch];
    }
    dst[i] = acc;
}
