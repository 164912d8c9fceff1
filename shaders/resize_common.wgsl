// The coordinate rule shared by resize.wgsl and resize_vec4.wgsl (prepended to both).
// MODE: 0 TF legacy bilinear (s = d * scale), 1 PyTorch half-pixel bilinear
// (s = max((d + 0.5) * scale - 0.5, 0)), 2 nearest (s = floor(d * scale)), 3 bilinear with
// align_corners (s = d * scale again; only the scale differs).
// scale = in / out, or (in - 1) / (out - 1) for MODE 3, computed in f32 on the host exactly
// as the CPU reference does (ops::ResizeMode::scale).

// `Params` (the uniform p) is declared from the Rust `ResizeParams` in src/gpu/kernels/resize.rs.

override MODE: u32 = 0u;
override HAS_SKIP: bool = false;

// Returns (i0, i1) and the blend weight t of output coordinate d along one axis.
fn source(d: u32, in_size: u32, scale: f32) -> vec3<f32> {
    let last = in_size - 1u;
    if (MODE == 2u) {
        let i = min(u32(floor(f32(d) * scale)), last);
        return vec3<f32>(f32(i), f32(i), 0.0);
    }
    var s = f32(d) * scale;
    if (MODE == 1u) {
        s = max((f32(d) + 0.5) * scale - 0.5, 0.0);
    }
    let i0 = min(u32(floor(s)), last);
    let i1 = min(i0 + 1u, last);
    return vec3<f32>(f32(i0), f32(i1), s - f32(i0));
}
