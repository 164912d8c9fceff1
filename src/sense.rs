//! What the values of a depth map mean: which way is near. Networks declare it, and every
//! consumer of their output (colour maps, metrics, scale fits, the applications) reads it
//! instead of asking which network it holds.

use std::fmt;

use crate::tensor::Tensor;

/// What larger output values mean.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Larger {
    /// Larger = nearer (inverse depth, disparity).
    Nearer,
    /// Larger = farther (depth).
    Farther,
    /// Smaller (more negative) = nearer: the negative of an inverse-depth map, as the KITTI
    /// PyDNet outputs (`-v` is its disparity).
    NegatedNearer,
}

impl Larger {
    /// The sense of the map `sign * v` with `sign` 1 or -1, for code that reads only
    /// [`Larger::Nearer`] and [`Larger::Farther`]: a negated inverse depth is negated back.
    pub fn canonical(self) -> (Larger, f32) {
        match self {
            Larger::NegatedNearer => (Larger::Nearer, -1.0),
            other => (other, 1.0),
        }
    }

    /// `pred` in the sense of [`Larger::canonical`] (a copy negated where it says so).
    pub fn canonical_map(self, pred: &Tensor) -> (Larger, Tensor) {
        let (sense, sign) = self.canonical();
        let mut t = pred.clone();
        if sign < 0.0 {
            t.data.iter_mut().for_each(|v| *v = -*v);
        }
        (sense, t)
    }
}

impl fmt::Display for Larger {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Larger::Nearer => "nearer",
            Larger::Farther => "farther",
            Larger::NegatedNearer => "farther (the negative of an inverse depth)",
        })
    }
}
