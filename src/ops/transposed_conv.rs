//! Transposed 2D convolution (TensorFlow's `conv2d_transpose`, TFLite's `TRANSPOSE_CONV`):
//! every input pixel scatters `x * W` over a `kh x kw` window of the output, windows `stride`
//! apart. With `kernel == stride` (PyDNet v1's 2x2 stride-2 upsamplers) windows do not
//! overlap.

use super::reference;
use super::{Activation, Operation, Padding, check_weighted, expect_inputs};

/// Which part of a transposed conv's full scatter (`(input - 1) * stride + k` along an axis)
/// is its output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransposedPadding {
    /// TF's `SAME`: output = input * stride, the overlap cropped half before (rounded down),
    /// the rest after.
    Same,
    /// ONNX's and PyTorch's: `pads` `[top, left, bottom, right]` cropped from the full scatter,
    /// then `output_padding` `[rows, columns]` added after it (bias and activation only where
    /// no tap reaches): output = full - begin - end + output_padding.
    Explicit {
        /// `[top, left, bottom, right]`.
        pads: [usize; 4],
        /// `[rows, columns]` added at the end.
        output_padding: [usize; 2],
    },
}

impl From<Padding> for TransposedPadding {
    /// `Same` as TF's; `Explicit(p)`, PyTorch's `ConvTranspose2d(padding=p)`, output =
    /// (input - 1) * stride + k - 2p.
    fn from(p: Padding) -> Self {
        match p {
            Padding::Same => TransposedPadding::Same,
            Padding::Explicit(p) => TransposedPadding::Explicit {
                pads: [p; 4],
                output_padding: [0; 2],
            },
        }
    }
}
use crate::tensor::{Shape, Tensor};

/// A transposed convolution with fused bias and activation.
#[derive(Clone, Debug, PartialEq)]
pub struct TransposedConv {
    /// Kernel height.
    pub kh: usize,
    /// Kernel width.
    pub kw: usize,
    /// Stride (height, width): the upsampling factors.
    pub stride: (usize, usize),
    /// Which part of the full scatter is the output.
    pub padding: TransposedPadding,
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
/// axis (`axis` 0 for height, 1 for width): `out[o] = sum over i, k with i * stride + k =
/// o + crop of x[i] * w[k]`.
pub fn transposed_axis(
    padding: TransposedPadding,
    axis: usize,
    input: usize,
    k: usize,
    stride: usize,
) -> std::result::Result<(usize, usize), String> {
    super::check_window("transposed convolution", input, k, stride)?;
    let full = (input - 1) * stride + k;
    match padding {
        TransposedPadding::Same => {
            // The padding of the forward SAME conv from the output size back to the input.
            let out = input * stride;
            Ok((out, full.saturating_sub(out) / 2))
        }
        TransposedPadding::Explicit {
            pads,
            output_padding,
        } => {
            let (begin, end) = (pads[axis], pads[axis + 2]);
            match (full + output_padding[axis]).checked_sub(begin + end) {
                Some(out) if out > 0 => Ok((out, begin)),
                _ => Err(format!(
                    "pads {pads:?} crop all of size {full} (input {input}, kernel {k}, stride {stride})"
                )),
            }
        }
    }
}

impl TransposedConv {
    /// Output (height, width) and cropping (top, left) for an `h x w` input.
    pub fn geometry(&self, h: usize, w: usize) -> ((usize, usize), (usize, usize)) {
        let y = transposed_axis(self.padding, 0, h, self.kh, self.stride.0);
        let x = transposed_axis(self.padding, 1, w, self.kw, self.stride.1);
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
        let (h, _) = transposed_axis(self.padding, 0, s.h, self.kh, self.stride.0)?;
        let (w, _) = transposed_axis(self.padding, 1, s.w, self.kw, self.stride.1)?;
        Ok(Shape { h, w, c: self.cout })
    }

    fn macs(&self, out: Shape) -> u64 {
        // Every input pixel meets every tap once; the input size follows from the output's.
        let input = |axis: usize, o: usize, k: usize, stride: usize| match self.padding {
            TransposedPadding::Same => o / stride,
            TransposedPadding::Explicit {
                pads,
                output_padding,
            } => (o + pads[axis] + pads[axis + 2] - output_padding[axis] - k) / stride + 1,
        };
        let pixels =
            input(0, out.h, self.kh, self.stride.0) * input(1, out.w, self.kw, self.stride.1);
        pixels as u64 * (self.kh * self.kw * self.cin * self.cout) as u64
    }

    fn param_count(&self) -> usize {
        self.weights.len() + self.bias.len()
    }

    fn run_cpu(&self, inputs: &[&Tensor], out: Shape) -> Tensor {
        reference::transposed_conv(inputs[0], self, out)
    }
}
