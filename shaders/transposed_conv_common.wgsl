// The parameters and kernel constants shared by transposed_conv.wgsl, transposed_conv_vec4.wgsl
// and transposed_conv_bcast.wgsl (prepended to each): output pixel (oy, ox) takes tap (ky, kx)
// of input pixel (iy, ix) where iy * STRIDE + ky = oy + crop_top (the same along x); source()
// finds iy.

struct Params {
    in_h: u32,
    in_w: u32,
    cin: u32,
    cout: u32,
    out_h: u32,
    out_w: u32,
    crop_top: u32,
    crop_left: u32,
    total: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

override KH: u32 = 2u;
override KW: u32 = 2u;
override STRIDE: u32 = 2u;

// The input row (or column) whose tap k reaches output row (or column) o, of n input rows,
// or -1 where none does.
fn source(o: u32, crop: u32, k: u32, n: u32) -> i32 {
    let t = o + crop;
    if (t < k || (t - k) % STRIDE != 0u || (t - k) / STRIDE >= n) {
        return -1;
    }
    return i32((t - k) / STRIDE);
}
