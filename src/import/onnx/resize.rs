//! ONNX `Resize` (opsets 11 to 19) as an engine op, for an input of known shape: its mode,
//! coordinate rule, nearest rounding, `axes` and `keep_aspect_ratio_policy` turned into output
//! sizes and scales as ONNX's reference implementation computes them, then the engine's
//! [`Resize`] where that is the same rule (its vectorised kernel) and [`Resample`]'s tap
//! tables otherwise.

use super::attribute;
use super::fold::{int_attr, ints_attr};
use super::proto::NodeProto;
use crate::ops::{CoordinateRule, Interpolation, Op, Resample, Resize, ResizeMode, Rounding};
use crate::tensor::{Shape, Size};

/// The largest resized side taken: the lowering's bound on sides.
const MAX_SIDE: f64 = super::lower::MAX_SIDE as f64;

fn text(node: &NodeProto, name: &str, default: &str) -> String {
    attribute(node, name).map_or_else(
        || default.to_string(),
        |a| String::from_utf8_lossy(a.s()).into_owned(),
    )
}

/// The interpolation and coordinate rule `node` asks for, or why the engine has neither.
fn rules(node: &NodeProto) -> std::result::Result<(Interpolation, CoordinateRule), String> {
    if int_attr(node, "antialias", 0) != 0 {
        return Err("attribute antialias 1 is not supported".into());
    }
    let interp = match text(node, "mode", "nearest").as_str() {
        "linear" => Interpolation::Linear,
        "nearest" => Interpolation::Nearest(
            match text(node, "nearest_mode", "round_prefer_floor").as_str() {
                "round_prefer_floor" => Rounding::RoundPreferFloor,
                "round_prefer_ceil" => Rounding::RoundPreferCeil,
                "floor" => Rounding::Floor,
                "ceil" => Rounding::Ceil,
                other => {
                    return Err(format!(
                        "attribute nearest_mode {other} is not one of ONNX's"
                    ));
                }
            },
        ),
        other => {
            return Err(format!(
                "attribute mode {other} is not supported (nearest and linear are)"
            ));
        }
    };
    let rule = match text(node, "coordinate_transformation_mode", "half_pixel").as_str() {
        "half_pixel" => CoordinateRule::HalfPixel,
        "pytorch_half_pixel" => CoordinateRule::PytorchHalfPixel,
        "align_corners" => CoordinateRule::AlignCorners,
        "asymmetric" => CoordinateRule::Asymmetric,
        "half_pixel_symmetric" => CoordinateRule::HalfPixelSymmetric,
        other => {
            return Err(format!(
                "attribute coordinate_transformation_mode {other} is not supported"
            ));
        }
    };
    Ok((interp, rule))
}

/// The NCHW axes `node`'s `scales` or `sizes` entries are for.
fn axes(node: &NodeProto) -> std::result::Result<Vec<usize>, String> {
    let given = ints_attr(node, "axes");
    if given.is_empty() {
        return Ok(vec![0, 1, 2, 3]);
    }
    let mut out: Vec<usize> = Vec::new();
    for &a in &given {
        let a = if a < 0 { a + 4 } else { a };
        if !(0..4).contains(&a) || out.contains(&(a as usize)) {
            return Err(format!(
                "attribute axes {given:?}: expected distinct axes of a 4-D tensor"
            ));
        }
        out.push(a as usize);
    }
    Ok(out)
}

/// The output (height, width) and the scales the coordinate rule divides by, from `scales` or
/// `sizes` (their entries for `axes`) of an input of shape `s`.
fn sizes_and_scales(
    node: &NodeProto,
    s: Shape,
    scales: Option<&[f32]>,
    sizes: Option<&[i64]>,
) -> std::result::Result<([usize; 2], [f64; 2]), String> {
    let axes = axes(node)?;
    let dims = [1usize, s.c, s.h, s.w];
    let (mut out, mut scale) = (dims.map(|d| d as f64), [1.0f64; 4]);
    match (sizes, scales) {
        (Some(sz), _) => {
            if sz.len() != axes.len() {
                return Err(format!(
                    "sizes {sz:?}: expected {} entries (one per axis)",
                    axes.len()
                ));
            }
            for (&a, &n) in axes.iter().zip(sz) {
                if !(1..=MAX_SIDE as i64).contains(&n) {
                    return Err(format!("sizes {sz:?}: entries must be 1 to {MAX_SIDE}"));
                }
                out[a] = n as f64;
                scale[a] = n as f64 / dims[a] as f64;
            }
            let pick = match text(node, "keep_aspect_ratio_policy", "stretch").as_str() {
                "stretch" => None,
                "not_larger" => Some(f64::min as fn(f64, f64) -> f64),
                "not_smaller" => Some(f64::max as fn(f64, f64) -> f64),
                other => {
                    return Err(format!(
                        "attribute keep_aspect_ratio_policy {other} is not one of ONNX's"
                    ));
                }
            };
            if let Some(pick) = pick {
                let k = axes.iter().map(|&a| scale[a]).reduce(pick).unwrap_or(1.0);
                for &a in &axes {
                    scale[a] = k;
                    // ONNX rounds half up here.
                    out[a] = (k * dims[a] as f64 + 0.5).floor();
                }
            }
        }
        (None, Some(sc)) => {
            if sc.len() != axes.len() {
                return Err(format!(
                    "scales {sc:?}: expected {} entries (one per axis)",
                    axes.len()
                ));
            }
            for (&a, &k) in axes.iter().zip(sc) {
                if !(k > 0.0 && k.is_finite()) {
                    return Err(format!("scales {sc:?}: entries must be positive"));
                }
                scale[a] = k as f64;
                out[a] = (k as f64 * dims[a] as f64).floor();
            }
        }
        (None, None) => return Err("neither scales nor sizes is given".into()),
    }
    if out[0] != 1.0 || out[1] != s.c as f64 {
        return Err(format!(
            "resizes batch or channels (output {}x{}); wgdepth resizes height and width",
            out[0], out[1]
        ));
    }
    if out[2..].iter().any(|&n| !(1.0..=MAX_SIDE).contains(&n)) {
        return Err(format!(
            "gives an output of {}x{} from {}x{}; each side must be 1 to {MAX_SIDE}",
            out[2], out[3], s.h, s.w
        ));
    }
    Ok(([out[2] as usize, out[3] as usize], [scale[2], scale[3]]))
}

/// The engine op for `node` on an input of shape `s`, given its `scales` (input 2) or `sizes`
/// (input 3) where present and not empty.
pub fn resize_op(
    node: &NodeProto,
    s: Shape,
    scales: Option<&[f32]>,
    sizes: Option<&[i64]>,
) -> std::result::Result<Op, String> {
    let (interp, rule) = rules(node)?;
    if s.is_empty() {
        return Err(format!("resizes an empty tensor ({s})"));
    }
    let ([h, w], [sh, sw]) = sizes_and_scales(node, s, scales, sizes)?;
    let out = Size { w, h };
    let exact = sh == h as f64 / s.h as f64 && sw == w as f64 / s.w as f64;
    // The engine's own modes compute the same rules in f32 from in/out; for nearest, the
    // floor is only sure to agree where the factor is a power of two (exact in f32).
    let pow2 = |i: usize, o: usize| o.is_multiple_of(i) && (o / i).is_power_of_two();
    let legacy = match (interp, rule) {
        _ if !exact => None,
        (Interpolation::Nearest(Rounding::Floor), CoordinateRule::Asymmetric)
            if pow2(s.h, h) && pow2(s.w, w) =>
        {
            Some(ResizeMode::Nearest)
        }
        // Half-pixel nearest rounding halves either way (TF's half_pixel_centers) at an
        // integer factor k: output x = qk + r reads round((2r + 1 - k) / 2k + q) = q, the floor.
        (
            Interpolation::Nearest(Rounding::RoundPreferCeil | Rounding::RoundPreferFloor),
            CoordinateRule::HalfPixel,
        ) if pow2(s.h, h) && pow2(s.w, w) => Some(ResizeMode::Nearest),
        (Interpolation::Linear, CoordinateRule::HalfPixel) => Some(ResizeMode::HalfPixel),
        (Interpolation::Linear, CoordinateRule::PytorchHalfPixel) if h > 1 && w > 1 => {
            Some(ResizeMode::HalfPixel)
        }
        (Interpolation::Linear, CoordinateRule::AlignCorners) => Some(ResizeMode::AlignCorners),
        (Interpolation::Linear, CoordinateRule::Asymmetric) => Some(ResizeMode::TfLegacy),
        _ => None,
    };
    Ok(match legacy {
        Some(mode) => Resize {
            mode,
            out,
            add_skip: false,
        }
        .into(),
        None => Resample::new(rule, interp, Size { w: s.w, h: s.h }, out, (sh, sw)).into(),
    })
}
