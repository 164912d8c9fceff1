// out = a * (1 - w) + b * w per element, one weight w per pixel of C-channel images.

// `Params` (the uniform p) is declared from the Rust `BlendParams` in src/gpu/kernels/image.rs.

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> a: array<f32>;
@group(0) @binding(2) var<storage, read> b: array<f32>;
@group(0) @binding(3) var<storage, read> wt: array<f32>;
@group(0) @binding(4) var<storage, read_write> dst: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= p.total) {
        return;
    }
    let t = wt[i / p.c];
    dst[i] = a[i] * (1.0 - t) + b[i] * t;
}
