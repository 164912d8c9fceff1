// 2-D max or average pooling of an HWC tensor, one invocation per output element; the rules
// (ceil mode, count_include_pad, dilation) are src/ops/pool.rs's, the reference's loop order.
// KIND: 0 max, 1 average. COUNT_PAD: average over the taps inside the padded input.

// `Params` (the uniform p) is declared from the Rust `PoolParams` in src/gpu/kernels/pool.rs.

override KIND: u32 = 0u;
override COUNT_PAD: u32 = 0u;

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<st>;
@group(0) @binding(2) var<storage, read_write> dst: array<st>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= p.total) {
        return;
    }
    let ch = i % p.c;
    let pix = i / p.c;
    let oy = i32(pix / p.out_w);
    let ox = i32(pix % p.out_w);
    // -f32::MAX by its bits: Tint rejects the decimal -3.4028235e38 as out of f32's range.
    var best = bitcast<f32>(0xff7fffffu);
    var sum = 0.0;
    var inside = 0u;
    var padded = 0u;
    for (var ky = 0i; ky < i32(p.kh); ky++) {
        let iy = oy * i32(p.sy) + ky * i32(p.dy) - i32(p.pad_top);
        for (var kx = 0i; kx < i32(p.kw); kx++) {
            let ix = ox * i32(p.sx) + kx * i32(p.dx) - i32(p.pad_left);
            if (iy < i32(p.in_h + p.pad_bottom) && ix < i32(p.in_w + p.pad_right)) {
                padded++;
            }
            if (iy < 0 || ix < 0 || iy >= i32(p.in_h) || ix >= i32(p.in_w)) {
                continue;
            }
            let v = f32(src[(u32(iy) * p.in_w + u32(ix)) * p.c + ch]);
            best = max(best, v);
            sum += v;
            inside++;
        }
    }
    if (KIND == 0u) {
        dst[i] = st(best);
    } else {
        let n = select(inside, padded, COUNT_PAD == 1u);
        dst[i] = st(sum / f32(max(n, 1u)));
    }
}
