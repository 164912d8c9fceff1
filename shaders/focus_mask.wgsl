// Depth-of-field mask: the weight of the blurred photo at each pixel of a 1-channel map,
// from its near-high value normalised over [lo, hi] and clamped to [0, 1] (see
// src/ops/image.rs, FocusMask).

// `Params` (the uniform p) is declared from the Rust `FocusMaskParams` in src/gpu/kernels/image.rs.

// SENSE: 0 larger = nearer (v), 1 larger = farther (1 / max(v, 1e-6)), 2 negated nearer (-v).
override SENSE: u32 = 0u;

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<f32>;
@group(0) @binding(2) var<storage, read> range: array<f32>;
@group(0) @binding(3) var<storage, read_write> dst: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= p.n) {
        return;
    }
    var v = src[i];
    if (SENSE == 1u) {
        v = 1.0 / max(v, 1e-6);
    } else if (SENSE == 2u) {
        v = -v;
    }
    let lo = range[0];
    let span = range[1] - lo;
    var t = 1.0;
    if (span > 0.0) {
        t = clamp((v - lo) / span, 0.0, 1.0);
    }
    var w = 0.0;
    if (p.focus >= 1.0) {
        w = 1.0;
    } else if (p.feather > 0.0) {
        w = clamp((p.focus - t) / p.feather, 0.0, 1.0);
    } else if (t < p.focus) {
        w = 1.0;
    }
    dst[i] = w;
}
