// Depth to space of an HWC tensor, one invocation per output element; the channel rule is
// src/ops/depth_to_space.rs's `DepthToSpace::source_channel`. CRD: 1 for column-row-depth,
// 0 for depth-column-row.

// `Params` (the uniform p) is declared from the Rust `DepthToSpaceParams` in
// src/gpu/kernels/pad.rs.

override CRD: bool = false;

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<st>;
@group(0) @binding(2) var<storage, read_write> dst: array<st>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= p.total) {
        return;
    }
    let c = i % p.c_out;
    let pix = i / p.c_out;
    let y = pix / p.out_w;
    let x = pix % p.out_w;
    let b = p.block;
    var ch = ((y % b) * b + x % b) * p.c_out + c;
    if (CRD) {
        ch = (c * b + y % b) * b + x % b;
    }
    dst[i] = src[((y / b) * (p.out_w / b) + x / b) * p.c_out * b * b + ch];
}
