//! The seed paper's depth-of-field ("bokeh") effect, on the GPU like the networks: the depth
//! map resized to the photo (bilinear), normalised to inverse depth in [0, 1] over the frame
//! (1 = nearest), a focus mask, a separable Gaussian blur of the photo (two passes, borders
//! as OpenCV's default, reflect-101) and the blend. Every step is a graph op, appended to
//! the network's graph, so one command buffer runs the network and the effect and one
//! readback returns the finished photo.
//!
//! The paper words the rule as blurring pixels whose "relative inverse depth \[is\] larger than
//! tau", which contradicts its own figure, where the background is blurred: wgdepth blurs
//! the far side, pixels whose normalised inverse depth is below `focus`.

use crate::error::{Error, Result};
use crate::graph::{Graph, TensorId};
use crate::ops::{Axis, Blend, Blur1d, FocusMask, Range, ResizeMode, gaussian_kernel};
use crate::sense::Larger;
use crate::tensor::Size;

/// What shapes the effect.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BokehOptions {
    /// Normalised inverse depth of the focus plane: nearer pixels stay sharp (the paper's
    /// tau, 0.7 for monocular depth). 0 blurs nothing, 1 everything.
    pub focus: f32,
    /// Gaussian kernel size (odd; the paper's 25x25).
    pub kernel: usize,
    /// Gaussian sigma; 0 or less takes OpenCV's rule for the kernel size,
    /// `0.3 * ((k - 1) * 0.5 - 1) + 0.8` (4.1 for 25).
    pub sigma: f64,
    /// Width of the sharp-to-blurred band in normalised inverse depth (0: a hard step), so
    /// edges do not halo.
    pub feather: f32,
}

impl Default for BokehOptions {
    fn default() -> Self {
        BokehOptions {
            focus: 0.7,
            kernel: 25,
            sigma: 0.0,
            feather: 0.0,
        }
    }
}

impl BokehOptions {
    /// Checks the options, naming the flag at fault.
    pub fn check(&self) -> Result<()> {
        if self.kernel == 0 || self.kernel.is_multiple_of(2) {
            return Err(Error::argument(
                "--kernel",
                format!(
                    "--kernel {} must be odd and positive (e.g. 25)",
                    self.kernel
                ),
            ));
        }
        if !(0.0..=1.0).contains(&self.focus) {
            return Err(Error::argument(
                "--focus",
                format!("--focus {} must be in [0, 1]", self.focus),
            ));
        }
        if !(self.feather >= 0.0 && self.feather.is_finite()) {
            return Err(Error::argument(
                "--feather",
                format!("--feather {} must be 0 or more", self.feather),
            ));
        }
        if !self.sigma.is_finite() {
            return Err(Error::argument("--sigma", "--sigma must be finite"));
        }
        Ok(())
    }
}

/// The tensors the effect adds to a graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BokehNodes {
    /// The full-size photo, a new input of the graph (after the existing ones).
    pub photo: TensorId,
    /// The blur weight per photo pixel (0 sharp, 1 blurred).
    pub mask: TensorId,
    /// The finished photo, now the graph's output.
    pub output: TensorId,
}

/// Appends the effect to `graph`, whose output is a 1-channel depth map whose larger values
/// mean `larger`: the photo of `photo` size becomes a new input and the blurred photo the
/// output.
pub fn append(
    graph: &mut Graph,
    photo: Size,
    larger: Larger,
    opts: &BokehOptions,
) -> Result<BokehNodes> {
    opts.check()?;
    let depth = graph.output;
    if graph.shape(depth).c != 1 {
        return Err(Error::graph(
            "bokeh",
            format!(
                "the depth map is {}; expected 1 channel",
                graph.shape(depth)
            ),
        ));
    }
    let image = graph.add_input(photo.with_channels(3));
    let sized = graph.resize_to("bokeh/depth_resize", depth, ResizeMode::HalfPixel, photo)?;
    let range = graph.add("bokeh/range", Range { larger }, &[sized])?;
    let mask = graph.add(
        "bokeh/mask",
        FocusMask {
            larger,
            focus: opts.focus,
            feather: opts.feather,
        },
        &[sized, range],
    )?;
    let weights = gaussian_kernel(opts.kernel, opts.sigma);
    let blur_x = Blur1d {
        axis: Axis::X,
        weights: weights.clone(),
    };
    let bx = graph.add("bokeh/blur_x", blur_x, &[image])?;
    let by = graph.add(
        "bokeh/blur_y",
        Blur1d {
            axis: Axis::Y,
            weights,
        },
        &[bx],
    )?;
    let output = graph.add("bokeh/blend", Blend, &[image, by, mask])?;
    Ok(BokehNodes {
        photo: image,
        mask,
        output,
    })
}
