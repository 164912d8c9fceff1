// Resize by per-axis tap tables (src/ops/resize.rs `Resample`): one invocation per output
// element. `taps` holds [i0, i1, bits of t] per output row, then per output column; the
// tables carry every coordinate rule and rounding, so the kernel only blends, in the CPU
// reference's order.

// `Params` (the uniform p) is declared from the Rust `ResampleParams` in src/gpu/kernels/resize.rs.

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<st>;
@group(0) @binding(2) var<storage, read> taps: array<u32>;
@group(0) @binding(3) var<storage, read_write> dst: array<st>;

fn at(y: u32, x: u32, ch: u32) -> f32 {
    return f32(src[(y * p.in_w + x) * p.c + ch]);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= p.total) {
        return;
    }
    let ch = i % p.c;
    let pix = i / p.c;
    let r = 3u * (pix / p.out_w);
    let q = 3u * (p.out_h + pix % p.out_w);
    let y0 = taps[r];
    let y1 = taps[r + 1u];
    let ty = bitcast<f32>(taps[r + 2u]);
    let x0 = taps[q];
    let x1 = taps[q + 1u];
    let tx = bitcast<f32>(taps[q + 2u]);
    let top = (1.0 - tx) * at(y0, x0, ch) + tx * at(y0, x1, ch);
    let bottom = (1.0 - tx) * at(y1, x0, ch) + tx * at(y1, x1, ch);
    dst[i] = st((1.0 - ty) * top + ty * bottom);
}
