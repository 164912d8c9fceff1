//! Transposed 2D convolution (TensorFlow's `conv2d_transpose`, TFLite's `TRANSPOSE_CONV`):
//! every input pixel scatters `x * W` over a `kh x kw` window of the output, windows `stride`
//! apart. With `kernel == stride` (PyDNet v1's 2x2 stride-2 upsamplers) windows do not
//! overlap.

use super::reference;
use super::{Activation, Operation, Padding, check_weighted, expect_inputs};
use crate::tensor::{Shape, Tensor};

/// A transposed convolution with fused bias and activation.
#[derive(Clone, Debug, PartialEq)]
pub struct TransposedConv {
    /// Kernel height.
    pub kh: usize,
    /// Kernel width.
    pub kw: usize,
    /// Stride along both axes (the upsampling factor).
    pub stride: usize,
    /// `Same`: output = input * stride, TF's padding; `Explicit(p)`: PyTorch's
    /// `ConvTranspose2d(padding=p)`, output = (input - 1) * stride + k - 2p.
    pub padding: Padding,
    /// Input channels.
    pub cin: usize,
    /// Output channels.
    pub cout: usize,
    /// Weights `[kh][kw][cin][cout]`.
    pub weights: Vec<f32>,
    /// One bias per output channel.
    pub bias: Vec<f32>,
    /// Fused epilogue.
    pub act: Activation,
}

/// Output size and the number of output rows (columns) cropped before the first, along one
/// axis: `out[o] = sum over i, k with i * stride + k - pad = o of x[i] * w[k]`.
pub fn transposed_axis(
    padding: Padding,
    input: usize,
    k: usize,
    stride: usize,
) -> std::result::Result<(usize, usize), String> {
    super::check_window("transposed convolution", input, k, stride)?;
    let full = (input - 1) * stride + k;
    match padding {
        Padding::Same => {
            // The padding of the forward SAME conv from the output size back to the input.
            let out = input * stride;
            Ok((out, full.saturating_sub(out) / 2))
        }
        Padding::Explicit(p) if full > 2 * p => Ok((full - 2 * p, p)),
        Padding::Explicit(p) => Err(format!(
            "padding {p} crops all of size {full} (input {input}, kernel {k}, stride {stride})"
        )),
    }
}

impl TransposedConv {
    /// Output (height, width) and cropping (top, left) for an `h x w` input.
    pub fn geometry(&self, h: usize, w: usize) -> ((usize, usize), (usize, usize)) {
        let y = transposed_axis(self.padding, h, self.kh, self.stride);
        let x = transposed_axis(self.padding, w, self.kw, self.stride);
        let ((oh, top), (ow, left)) = (
            y.expect("shapes were checked when the node was added"),
            x.expect("shapes were checked when the node was added"),
        );
        ((oh, ow), (top, left))
    }
}

impl Operation for TransposedConv {
    fn label(&self) -> &'static str {
        "transposed_conv"
    }

    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String> {
        expect_inputs(inputs, 1, "transposed_conv")?;
        let s = inputs[0];
        check_weighted(
            (s.c, self.cin),
            (self.weights.len(), self.bias.len()),
            (self.kh * self.kw * self.cin * self.cout, self.cout),
        )?;
        let (h, _) = transposed_axis(self.padding, s.h, self.kh, self.stride)?;
        let (w, _) = transposed_axis(self.padding, s.w, self.kw, self.stride)?;
        Ok(Shape { h, w, c: self.cout })
    }

    fn macs(&self, out: Shape) -> u64 {
        // Every input pixel meets every tap once; the input size follows from the output's.
        let input = |o: usize, k: usize| match self.padding {
            Padding::Same => o / self.stride,
            Padding::Explicit(p) => (o + 2 * p - k) / self.stride + 1,
        };
        let pixels = input(out.h, self.kh) * input(out.w, self.kw);
        pixels as u64 * (self.kh * self.kw * self.cin * self.cout) as u64
    }

    fn param_count(&self) -> usize {
        self.weights.len() + self.bias.len()
    }

    fn run_cpu(&self, inputs: &[&Tensor], out: Shape) -> Tensor {
        reference::transposed_conv(inputs[0], self, out)
    }
}
