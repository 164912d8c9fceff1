// Padding of an HWC tensor's height and width, one invocation per output element; the index
// rule is src/ops/pad.rs's `Pad::source`. MODE: 0 constant (VALUE), 1 reflect, 2 edge, 3 wrap. The
// input is the channel concat of src (c0 channels) and src1 (c1, 0 when there is one input).

// `Params` (the uniform p) is declared from the Rust `PadParams` in src/gpu/kernels/pad.rs.

override MODE: u32 = 0u;
override VALUE: f32 = 0.0;

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<st>;
@group(0) @binding(2) var<storage, read> src1: array<st>;
@group(0) @binding(3) var<storage, read_write> dst: array<st>;

// The input index along an axis of n for output index o padded `before`, or -1 for VALUE.
fn source(o: u32, n: u32, before: u32) -> i32 {
    let i = i32(o) - i32(before);
    let last = i32(n) - 1;
    if (i >= 0 && i <= last) {
        return i;
    }
    if (MODE == 0u) {
        return -1;
    }
    if (MODE == 2u) {
        return clamp(i, 0, last);
    }
    if (MODE == 3u) {
        // i mod n, non-negative (WGSL's % keeps the dividend's sign).
        let r = i % i32(n);
        return select(r, r + i32(n), r < 0);
    }
    return select(2 * last - i, -i, i < 0);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= p.total) {
        return;
    }
    let c = p.c0 + p.c1;
    let ch = i % c;
    let pix = i / c;
    let iy = source(pix / p.out_w, p.in_h, p.pad_top);
    let ix = source(pix % p.out_w, p.in_w, p.pad_left);
    if (iy < 0 || ix < 0) {
        dst[i] = st(VALUE);
        return;
    }
    let at = u32(iy) * p.in_w + u32(ix);
    if (ch < p.c0) {
        dst[i] = src[at * p.c0 + ch];
    } else {
        dst[i] = src1[at * p.c1 + ch - p.c0];
    }
}
