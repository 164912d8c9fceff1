//! Augmented-reality occlusion, the seed paper's second application: a virtual object (an
//! RGBA sprite) placed in the photo as if it stood at a given depth, hidden wherever the real
//! scene is nearer. The scene must be in metres: a metric network's output (FastDepth), or a
//! relative one scaled by [`crate::scale`] from points of known depth. Like the bokeh, it is
//! graph ops (the resize of the depth map to the photo, then the composite), run on the GPU.

use crate::error::{Error, Result};
use crate::graph::{Graph, TensorId};
use crate::ops::{Occlude, ResizeMode};
use crate::tensor::{Size, Tensor};

/// The tensors occlusion adds to a graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OcclusionNodes {
    /// The photo, a new input.
    pub photo: TensorId,
    /// The sprite, a new input after it.
    pub sprite: TensorId,
    /// The composite, now the graph's output.
    pub output: TensorId,
}

/// The sprite's top-left pixel when its bottom-centre (where an object stands) is at `at`.
pub fn origin(sprite: Size, at: (i32, i32)) -> (i32, i32) {
    (at.0 - sprite.w as i32 / 2, at.1 - sprite.h as i32 + 1)
}

/// Appends the occlusion composite to `graph`, whose output is a metric depth map (any
/// resolution, resized to the photo): the photo and the sprite become new inputs, the
/// sprite stands with its bottom-centre at `at` at `depth` metres.
pub fn append(
    graph: &mut Graph,
    photo: Size,
    sprite: Size,
    at: (i32, i32),
    depth: f32,
) -> Result<OcclusionNodes> {
    if !(depth.is_finite() && depth > 0.0) {
        return Err(Error::argument(
            "--depth",
            format!("--depth {depth} must be a positive number of metres"),
        ));
    }
    let scene = graph.output;
    let image = graph.add_input(photo.with_channels(3));
    let object = graph.add_input(sprite.with_channels(4));
    let sized = graph.resize_to(
        "occlusion/depth_resize",
        scene,
        ResizeMode::HalfPixel,
        photo,
    )?;
    let op = Occlude {
        origin: origin(sprite, at),
        depth,
    };
    let output = graph.add("occlusion/composite", op, &[image, object, sized])?;
    Ok(OcclusionNodes {
        photo: image,
        sprite: object,
        output,
    })
}

/// The project's own sprite: a 40x64 traffic cone (orange with two white bands, a dark base)
/// on a transparent background, edges anti-aliased.
pub fn default_sprite() -> Tensor {
    let (w, h) = (40usize, 64usize);
    let mut t = Tensor::zeros(h, w, 4);
    for y in 0..h {
        for x in 0..w {
            let (fx, fy) = (x as f32 + 0.5, y as f32 + 0.5);
            let rgb: [f32; 3];
            let cover: f32;
            if fy >= 56.0 {
                // The square base.
                rgb = [0.15, 0.15, 0.15];
                cover = 1.0;
            } else {
                // The cone: half-width from 3 at the top to 16 at the base.
                let half = 3.0 + 13.0 * fy / 56.0;
                let d = half - (fx - 20.0).abs();
                cover = d.clamp(0.0, 1.0);
                let band = (18.0..25.0).contains(&fy) || (34.0..41.0).contains(&fy);
                rgb = if band {
                    [0.95, 0.95, 0.95]
                } else {
                    [1.0, 0.45, 0.05]
                };
            }
            let i = (y * w + x) * 4;
            t.data[i..i + 3].copy_from_slice(&rgb);
            t.data[i + 3] = cover;
        }
    }
    t
}
