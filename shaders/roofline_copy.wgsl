// Roofline microbenchmark: attainable memory bandwidth, a streaming vec4 copy of a buffer
// much larger than any cache. Bytes moved = 2 * buffer size (read + write).

// `Params` (the uniform p) is declared from the Rust `CopyParams` in src/gpu/kernels/roofline.rs.

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> dst: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i < p.count) {
        dst[i] = src[i];
    }
}
