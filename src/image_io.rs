//! Network inputs from PNG/JPEG/.npy files and depth outputs to colour PNGs and raw .npy.

use std::path::Path;

use crate::colormap;
use crate::error::{Error, Result};
use crate::models::Larger;
use crate::npy;
use crate::ops::{Resize, ResizeMode};
use crate::output::write_atomically;
use crate::reference;
use crate::tensor::Size;
use crate::tensor::Tensor;

/// A network input and the size of the image it came from.
pub struct Input {
    /// `h x w x 3` at network size.
    pub tensor: Tensor,
    /// The source's size, to which the colour output is resized back.
    pub source_size: Size,
}

/// Loads `path` for a network of `(width, height)`. Images are converted to RGB, resized
/// bilinearly (half-pixel, as OpenCV and PIL do) and divided by 255. A `.npy` must be float32
/// `[H, W, 3]` or `[1, H, W, 3]` at exactly the network size and is used as it is.
pub fn load_input(path: &Path, size: Size) -> Result<Input> {
    let (width, height) = (size.w, size.h);
    if !path.exists() {
        return Err(Error::input(path, "does not exist"));
    }
    let is_npy = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    if is_npy {
        let (shape, data) = npy::read_f32(path)?;
        let dims = match shape.as_slice() {
            [h, w, 3] | [1, h, w, 3] => (*h, *w),
            _ => {
                return Err(Error::input(
                    path,
                    format!(
                        "has shape {shape:?}; expected [{height}, {width}, 3] or [1, {height}, {width}, 3]"
                    ),
                ));
            }
        };
        if dims != (height, width) {
            return Err(Error::input(
                path,
                format!(
                    "is {}x{} (HxW) but the network runs at {height}x{width}; .npy inputs are not resized",
                    dims.0, dims.1
                ),
            ));
        }
        return Ok(Input {
            tensor: Tensor::new(height, width, 3, data),
            source_size: size,
        });
    }
    let img = image::ImageReader::open(path)
        .and_then(|r| r.with_guessed_format())
        .map_err(|e| Error::input(path, format!("cannot be read: {e}")))?
        .decode()
        .map_err(|e| Error::input(path, format!("is not a readable PNG or JPEG image: {e}")))?
        .to_rgb8();
    let (sw, sh) = (img.width() as usize, img.height() as usize);
    let pixels: Vec<f32> = img
        .into_raw()
        .into_iter()
        .map(|v| v as f32 / 255.0)
        .collect();
    let src = Tensor::new(sh, sw, 3, pixels);
    let tensor = if (sw, sh) == (width, height) {
        src
    } else {
        reference::resize(
            &src,
            &Resize {
                mode: ResizeMode::HalfPixel,
                out: size,
                add_skip: false,
            },
            None,
        )
    };
    Ok(Input {
        tensor,
        source_size: Size::new(sw, sh),
    })
}

/// The size of a `.npy` network input of shape `[H, W, 3]` or `[1, H, W, 3]`, read from
/// its header: the size to run at when `--size` is not given. `None` for images and other
/// shapes.
pub fn npy_input_size(path: &Path) -> Option<Size> {
    let is_npy = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    match npy::shape(path.exists().then_some(path).filter(|_| is_npy)?)?.as_slice() {
        [h, w, 3] | [1, h, w, 3] => Some(Size::new(*w, *h)),
        _ => None,
    }
}

/// Writes a one-channel map as a magma PNG (or JPEG, by extension), min-max normalised and
/// resized bilinearly to `size`. `nearer` says which end is near: the colour map is always
/// bright = near, so maps whose larger values are farther (depth) are inverted first.
pub fn write_color(path: &Path, depth: &Tensor, size: Size, nearer: Larger) -> Result<()> {
    let label = path.display();
    let format = match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("png") => image::ImageFormat::Png,
        Some("jpg" | "jpeg") => image::ImageFormat::Jpeg,
        _ => {
            return Err(Error::argument(
                "--output",
                format!("--output '{label}' must end in .png, .jpg or .jpeg"),
            ));
        }
    };
    let sized = if depth.size() == size {
        depth.clone()
    } else {
        reference::resize(
            depth,
            &Resize {
                mode: ResizeMode::HalfPixel,
                out: size,
                add_skip: false,
            },
            None,
        )
    };
    // Depth becomes inverse depth, which is what inverse-depth networks output: near is
    // large, and far detail is compressed as the eye expects.
    let near_high: Vec<f32> = match nearer {
        Larger::Nearer => sized.data,
        Larger::Farther => sized.data.iter().map(|v| 1.0 / v.max(1e-6)).collect(),
    };
    let rgb = colormap::colorize(&near_high);
    let mut bytes = std::io::Cursor::new(Vec::new());
    image::write_buffer_with_format(
        &mut bytes,
        &rgb,
        size.w as u32,
        size.h as u32,
        image::ExtendedColorType::Rgb8,
        format,
    )
    .map_err(|e| Error::output(path, format!("encoding failed: {e}")))?;
    write_atomically(path, bytes.get_ref())
}

/// Writes a one-channel map as float32 `.npy` of shape `[H, W]`.
pub fn write_raw(path: &Path, depth: &Tensor) -> Result<()> {
    write_atomically(path, &npy::to_bytes(&[depth.h, depth.w], &depth.data))
}
