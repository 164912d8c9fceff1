//! A plain CPU tensor: one image-like feature map stored height x width x channels (HWC,
//! channels fastest), batch size 1. This is also the layout of every GPU buffer, so uploads
//! and readbacks are straight copies.

/// A feature map of `h * w * c` f32 values in HWC order.
#[derive(Clone, Debug, PartialEq)]
pub struct Tensor {
    /// Height in pixels.
    pub h: usize,
    /// Width in pixels.
    pub w: usize,
    /// Channels per pixel.
    pub c: usize,
    /// `h * w * c` values, channels fastest.
    pub data: Vec<f32>,
}

impl Tensor {
    /// Wraps `data`; panics if its length is not `h * w * c` (a programming error).
    pub fn new(h: usize, w: usize, c: usize, data: Vec<f32>) -> Self {
        assert_eq!(
            data.len(),
            h * w * c,
            "tensor data length does not match {h}x{w}x{c}"
        );
        Tensor { h, w, c, data }
    }

    /// An all-zero tensor.
    pub fn zeros(h: usize, w: usize, c: usize) -> Self {
        Tensor::new(h, w, c, vec![0.0; h * w * c])
    }

    /// The value at row `y`, column `x`, channel `ch`.
    #[inline]
    pub fn at(&self, y: usize, x: usize, ch: usize) -> f32 {
        self.data[(y * self.w + x) * self.c + ch]
    }

    /// `[h, w, c]`.
    pub fn shape(&self) -> [usize; 3] {
        [self.h, self.w, self.c]
    }
}
