// Elementwise arithmetic of two HWC tensors, one invocation per output element (src/ops/binary.rs).
// KIND: 0 add, 1 sub, 2 mul, 3 div. BROADCAST: an input is read at strides other than the
// output's (0 along each axis it has size 1: a pixel of channels, one channel, a row); without
// it both are read at the element's own index, with no division to find its coordinates.

// `Params` (the uniform p) is declared from the Rust `BinaryParams` in src/gpu/kernels/pad.rs.

override KIND: u32 = 0u;
override BROADCAST: bool = false;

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
    var ia = i;
    var ib = i;
    if (BROADCAST) {
        let c = i % p.c;
        let px = i / p.c;
        let x = px % p.w;
        let y = px / p.w;
        ia = y * p.a_y + x * p.a_x + c * p.a_c;
        ib = y * p.b_y + x * p.b_x + c * p.b_c;
    }
    let u = f32(a[ia]);
    let v = f32(b[ib]);
    var r = u + v;
    if (KIND == 1u) {
        r = u - v;
    } else if (KIND == 2u) {
        r = u * v;
    } else if (KIND == 3u) {
        r = u / v;
    }
    dst[i] = st(r);
}
