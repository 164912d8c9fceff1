// Elementwise arithmetic of two HWC tensors, one invocation per output element (src/ops/binary.rs).
// KIND: 0 add, 1 sub, 2 mul, 3 div. A_PIXEL / B_PIXEL: that input is one pixel of p.c channels,
// read at the element's channel.

// `Params` (the uniform p) is declared from the Rust `BinaryParams` in src/gpu/kernels/pad.rs.

override KIND: u32 = 0u;
override A_PIXEL: bool = false;
override B_PIXEL: bool = false;

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> a: array<st>;
@group(0) @binding(2) var<storage, read> b: array<st>;
@group(0) @binding(3) var<storage, read_write> dst: array<st>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= p.total) {
        return;
    }
    let x = f32(a[select(i, i % p.c, A_PIXEL)]);
    let y = f32(b[select(i, i % p.c, B_PIXEL)]);
    var v = x + y;
    if (KIND == 1u) {
        v = x - y;
    } else if (KIND == 2u) {
        v = x * y;
    } else if (KIND == 3u) {
        v = x / y;
    }
    dst[i] = st(v);
}
