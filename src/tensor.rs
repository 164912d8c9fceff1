//! A plain CPU tensor: one image-like feature map stored height x width x channels (HWC,
//! channels fastest), batch size 1. This is also the layout of every GPU buffer, so uploads
//! and readbacks are straight copies. Also the two ways sizes are spoken of: a tensor's
//! [`Shape`] and an image's [`Size`].

use std::fmt;
use std::str::FromStr;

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
    /// A `c`-channel `h x w` tensor from values in NCHW order of batch 1 (ONNX's layout).
    pub fn from_nchw(c: usize, h: usize, w: usize, v: &[f32]) -> Tensor {
        let mut data = vec![0.0; c * h * w];
        for ch in 0..c {
            for p in 0..h * w {
                data[p * c + ch] = v[ch * h * w + p];
            }
        }
        Tensor::new(h, w, c, data)
    }

    /// The values in NCHW order of batch 1.
    pub fn to_nchw(&self) -> Vec<f32> {
        let (hw, c) = (self.h * self.w, self.c);
        let mut out = vec![0.0; self.data.len()];
        for ch in 0..c {
            for p in 0..hw {
                out[ch * hw + p] = self.data[p * c + ch];
            }
        }
        out
    }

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

    /// An all-zero tensor of `shape`.
    pub fn zeros_of(shape: Shape) -> Self {
        Tensor::zeros(shape.h, shape.w, shape.c)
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

    /// Its width and height.
    pub fn size(&self) -> Size {
        Size {
            w: self.w,
            h: self.h,
        }
    }
}

/// Shape of a feature map (HWC, batch 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shape {
    /// Height.
    pub h: usize,
    /// Width.
    pub w: usize,
    /// Channels.
    pub c: usize,
}

impl Shape {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.h * self.w * self.c
    }

    /// True when the tensor holds no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Its width and height.
    pub fn size(&self) -> Size {
        Size {
            w: self.w,
            h: self.h,
        }
    }

    /// `[h, w, c]`.
    pub fn dims(&self) -> [usize; 3] {
        [self.h, self.w, self.c]
    }
}

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}x{}", self.h, self.w, self.c)
    }
}

/// An image or network input size. Written `WIDTHxHEIGHT` (e.g. `640x384`), as on the
/// command line; tensors and shapes are height first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Size {
    /// Width in pixels.
    pub w: usize,
    /// Height in pixels.
    pub h: usize,
}

impl Size {
    /// `w x h`.
    pub const fn new(w: usize, h: usize) -> Self {
        Size { w, h }
    }

    /// A `c`-channel shape of this size.
    pub fn with_channels(self, c: usize) -> Shape {
        Shape {
            h: self.h,
            w: self.w,
            c,
        }
    }

    /// Twice as wide and twice as high.
    pub fn doubled(self) -> Size {
        Size::new(2 * self.w, 2 * self.h)
    }
}

impl fmt::Display for Size {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.w, self.h)
    }
}

impl FromStr for Size {
    type Err = String;

    /// Parses `WIDTHxHEIGHT` (`x` or `X`, spaces allowed around the numbers).
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("'{s}' is not WIDTHxHEIGHT (e.g. 640x384)");
        let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
        Ok(Size::new(
            w.trim().parse().map_err(|_| bad())?,
            h.trim().parse().map_err(|_| bad())?,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::Tensor;

    /// Channel planes (NCHW) `[a0 a1 | b0 b1]` are pixels (HWC) `[a0 b0, a1 b1]`, and back.
    #[test]
    fn nchw_round_trips_hand_worked() {
        let t = Tensor::from_nchw(2, 1, 2, &[1.0, 2.0, 10.0, 20.0]);
        assert_eq!((t.h, t.w, t.c), (1, 2, 2));
        assert_eq!(t.data, vec![1.0, 10.0, 2.0, 20.0]);
        assert_eq!(t.to_nchw(), vec![1.0, 2.0, 10.0, 20.0]);
    }
}
