// AR occlusion: an RGBA sprite over an RGB photo, top-left at (x0, y0), hidden where the
// scene's metric depth is nearer than the sprite's. One invocation per output element.

// `Params` (the uniform p) is declared from the Rust `OccludeParams` in src/gpu/kernels/image.rs.

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> photo: array<f32>;
@group(0) @binding(2) var<storage, read> sprite: array<f32>;
@group(0) @binding(3) var<storage, read> scene: array<f32>;
@group(0) @binding(4) var<storage, read_write> dst: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= p.total) {
        return;
    }
    let c = i % 3u;
    let pix = i / 3u;
    let y = i32(pix / p.w);
    let x = i32(pix % p.w);
    let sx = x - p.x0;
    let sy = y - p.y0;
    var v = photo[i];
    if (sx >= 0 && sy >= 0 && sx < i32(p.sw) && sy < i32(p.sh)) {
        let s = (u32(sy) * p.sw + u32(sx)) * 4u;
        var a = sprite[s + 3u];
        // Hidden where the scene is nearer (a NaN depth hides nothing, as on the CPU).
        if (scene[pix] < p.depth) {
            a = 0.0;
        }
        v = v * (1.0 - a) + sprite[s + c] * a;
    }
    dst[i] = v;
}
