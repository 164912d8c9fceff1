// The parameters and kernel constants shared by transposed_conv.wgsl, transposed_conv_vec4.wgsl
// and transposed_conv_bcast.wgsl (prepended to each): output pixel (oy, ox) takes tap (ky, kx)
// of input pixel (iy, ix) where iy * STRIDE_Y + ky = oy + crop_top (the same along x with
// STRIDE_X); source() finds iy.

// `Params` (the uniform p) is declared from the Rust `TransposedConvParams` in src/gpu/kernels/transposed_conv.rs.

override KH: u32 = 2u;
override KW: u32 = 2u;
override STRIDE_Y: u32 = 2u;
override STRIDE_X: u32 = 2u;

// The input row (or column) whose tap k reaches output row (or column) o, of n input rows at
// `stride`, or -1 where none does.
fn source(o: u32, crop: u32, k: u32, n: u32, stride: u32) -> i32 {
    let t = o + crop;
    if (t < k || (t - k) % stride != 0u || (t - k) / stride >= n) {
        return -1;
    }
    return i32((t - k) / stride);
}
