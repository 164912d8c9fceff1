// Where a conv tap reads along one side, shared by the dense conv kernels (conv2d.wgsl, and
// the px and Winograd kernels written at run time; see src/ops/conv2d.rs `reflect`). REFLECT
// is a pipeline override constant: false, a tap in the padding reads a clamped valid address
// that the kernel selects away (zero padding); true, it reads its mirror (-i, or 2(n-1) - i
// past the end), so a reflection pad before the conv is never written out.
override REFLECT: bool = false;

// The row or column that tap `i` reads along a side of `n`.
fn tap_source(i: i32, n: u32) -> u32 {
    let last = i32(n) - 1;
    if (REFLECT) {
        return u32(last - abs(last - abs(i)));
    }
    return u32(clamp(i, 0, last));
}

// True where tap `i` reads the input (always, mirrored), false in zero padding.
fn tap_inside(i: i32, n: u32) -> bool {
    return REFLECT || (i >= 0 && i < i32(n));
}
