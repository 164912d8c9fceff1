//! Network inputs from PNG/JPEG/.npy files and depth outputs to colour PNGs and raw .npy.

use std::path::Path;

use crate::colormap;
use crate::error::{Error, Result};
use crate::npy;
use crate::ops::reference;
use crate::ops::{Resize, ResizeMode};
use crate::output::write_atomically;
use crate::sense::Larger;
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
    let src = load_photo(path)?;
    Ok(Input {
        tensor: resized(&src, size),
        source_size: src.size(),
    })
}

/// An image or map at `size`: resized bilinearly (half-pixel, as OpenCV and PIL do) unless
/// it already is that size. How photos become network inputs, and maps are shown at the
/// photo's size.
pub fn resized(image: &Tensor, size: Size) -> Tensor {
    if image.size() == size {
        return image.clone();
    }
    reference::resize(
        image,
        &Resize {
            mode: ResizeMode::HalfPixel,
            out: size,
            add_skip: false,
        },
        None,
    )
}

/// An RGBA8 image (a canvas's `ImageData`) as an RGB photo divided by 255; `what` names it in
/// errors.
pub fn photo_from_rgba(rgba: &[u8], size: Size, what: &str) -> Result<Tensor> {
    let expected = size.w.checked_mul(size.h).and_then(|n| n.checked_mul(4));
    if size.w == 0 || size.h == 0 || Some(rgba.len()) != expected {
        return Err(Error::input(
            what,
            format!(
                "holds {} bytes; a {size} RGBA image has {}",
                rgba.len(),
                expected.map_or("too many".to_string(), |n| n.to_string())
            ),
        ));
    }
    let data = rgba
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .map(|v| v as f32 / 255.0)
        .collect();
    Ok(Tensor::new(size.h, size.w, 3, data))
}

/// The largest image side decoded. Photos are a few thousand pixels wide; a header that claims
/// more is refused before its pixels are allocated.
pub const MAX_IMAGE_SIDE: u32 = 16_384;

/// The most pixels decoded (50 MP, a large camera's photo): its f32 RGB tensor is 600 MB.
pub const MAX_IMAGE_PIXELS: u64 = 50_000_000;

/// The most memory one decode may allocate (the decoder's own buffers), 512 MiB.
pub const MAX_DECODE_BYTES: u64 = 512 << 20;

/// Decodes an image file, naming it in errors.
fn decode(path: &Path) -> Result<image::DynamicImage> {
    if !path.exists() {
        return Err(Error::input(path, "does not exist"));
    }
    let bytes =
        std::fs::read(path).map_err(|e| Error::input(path, format!("cannot be read: {e}")))?;
    decode_bytes(&bytes, path)
}

/// Decodes a PNG or JPEG held in memory (the format from its bytes); `path` names it in
/// errors. Sides over [`MAX_IMAGE_SIDE`], more than [`MAX_IMAGE_PIXELS`] and decodes needing
/// more than [`MAX_DECODE_BYTES`] are errors from the header, before the pixels are allocated:
/// a small compressed file can claim a huge image.
pub fn decode_bytes(bytes: &[u8], path: &Path) -> Result<image::DynamicImage> {
    use image::ImageDecoder;
    let unreadable = |e: image::ImageError| {
        Error::input(path, format!("is not a readable PNG or JPEG image: {e}"))
    };
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| Error::input(path, format!("cannot be read: {e}")))?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_IMAGE_SIDE);
    limits.max_image_height = Some(MAX_IMAGE_SIDE);
    limits.max_alloc = Some(MAX_DECODE_BYTES);
    reader.limits(limits);
    let decoder = reader.into_decoder().map_err(unreadable)?;
    let (w, h) = decoder.dimensions();
    if u64::from(w) * u64::from(h) > MAX_IMAGE_PIXELS {
        return Err(Error::input(
            path,
            format!(
                "is {w}x{h}, {:.0} MP; wgdepth reads images of up to {} MP",
                (u64::from(w) * u64::from(h)) as f64 / 1e6,
                MAX_IMAGE_PIXELS / 1_000_000
            ),
        ));
    }
    image::DynamicImage::from_decoder(decoder).map_err(unreadable)
}

/// [`load_photo`] of a file's bytes already in memory; `path` names it in errors.
pub fn photo_from_bytes(bytes: &[u8], path: &Path) -> Result<Tensor> {
    Ok(to_rgb_tensor(decode_bytes(bytes, path)?))
}

/// A PNG or JPEG at its own size, converted to RGB and divided by 255 (`h x w x 3`).
pub fn load_photo(path: &Path) -> Result<Tensor> {
    Ok(to_rgb_tensor(decode(path)?))
}

fn to_rgb_tensor(img: image::DynamicImage) -> Tensor {
    let img = img.to_rgb8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let pixels: Vec<f32> = img
        .into_raw()
        .into_iter()
        .map(|v| v as f32 / 255.0)
        .collect();
    Tensor::new(h, w, 3, pixels)
}

/// A PNG (or JPEG) with its alpha channel, divided by 255 (`h x w x 4`; opaque without one).
pub fn load_rgba(path: &Path) -> Result<Tensor> {
    let img = decode(path)?.to_rgba8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let pixels = img
        .into_raw()
        .into_iter()
        .map(|v| v as f32 / 255.0)
        .collect();
    Ok(Tensor::new(h, w, 4, pixels))
}

/// The image format of an output path, by extension.
fn output_format(path: &Path, flag: &'static str) -> Result<image::ImageFormat> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("png") => Ok(image::ImageFormat::Png),
        Some("jpg" | "jpeg") => Ok(image::ImageFormat::Jpeg),
        _ => Err(Error::argument(
            flag,
            format!(
                "{flag} '{}' must end in .png, .jpg or .jpeg",
                path.display()
            ),
        )),
    }
}

/// Writes an `h x w x 3` (RGB) or `h x w x 1` (grey) image of values in [0, 1] (clamped,
/// rounded to 8 bits), PNG or JPEG by extension. `flag` names the option in errors.
pub fn write_image(path: &Path, image: &Tensor, flag: &'static str) -> Result<()> {
    let format = output_format(path, flag)?;
    let color = match image.c {
        1 => image::ExtendedColorType::L8,
        3 => image::ExtendedColorType::Rgb8,
        c => {
            return Err(Error::output(
                path,
                format!("{c}-channel images cannot be written"),
            ));
        }
    };
    let bytes: Vec<u8> = image
        .data
        .iter()
        .map(|&v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect();
    let mut out = std::io::Cursor::new(Vec::new());
    image::write_buffer_with_format(
        &mut out,
        &bytes,
        image.w as u32,
        image.h as u32,
        color,
        format,
    )
    .map_err(|e| Error::output(path, format!("encoding failed: {e}")))?;
    write_atomically(path, out.get_ref())
}

/// A one-channel map (depth, a network's raw output) from a `.npy` of shape `[H, W]` (leading
/// or trailing 1-dimensions allowed, as in `[1, 1, H, W]`), or from a 16-bit (or 8-bit) PNG
/// whose values are divided by `png_scale` (256 for KITTI, 1000 for millimetres, 5000 for
/// TUM; 0 stays 0, invalid).
pub fn read_map(path: &Path, png_scale: Option<f32>) -> Result<Tensor> {
    let is_png = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if is_png {
        let Some(scale) = png_scale.filter(|s| *s > 0.0) else {
            return Err(Error::argument(
                "--gt-scale",
                format!(
                    "'{}' is a PNG: pass --gt-scale (256 for KITTI, 1000 for millimetres, 5000 for TUM)",
                    path.display()
                ),
            ));
        };
        let img = decode(path)?.to_luma16();
        let (w, h) = (img.width() as usize, img.height() as usize);
        let data = img
            .into_raw()
            .into_iter()
            .map(|v| v as f32 / scale)
            .collect();
        return Ok(Tensor::new(h, w, 1, data));
    }
    let (shape, data) = npy::read_f32(path)?;
    let dims: Vec<usize> = shape.iter().copied().filter(|&d| d != 1).collect();
    let (h, w) = match (dims.as_slice(), shape.as_slice()) {
        ([h, w], _) => (*h, *w),
        ([n], [.., 1, _]) => (1, *n),
        ([n], _) => (*n, 1),
        _ => {
            return Err(Error::input(
                path,
                format!("has shape {shape:?}; expected a map [H, W]"),
            ));
        }
    };
    Ok(Tensor::new(h, w, 1, data))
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
    let rgb = color_map(depth, size, nearer);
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

/// The colour image of a 1-channel map at `size` (resized half-pixel where it differs),
/// magma with near bright, as RGB8 bytes: what `--output` writes and the web page shows.
pub fn color_map(depth: &Tensor, size: Size, nearer: Larger) -> Vec<u8> {
    let sized = resized(depth, size);
    // Depth becomes inverse depth, which is what inverse-depth networks output: near is
    // large, and far detail is compressed as the eye expects.
    let near_high: Vec<f32> = sized
        .data
        .iter()
        .map(|&v| crate::ops::near_high(v, nearer))
        .collect();
    colormap::colorize(&near_high)
}

/// Writes a one-channel map as float32 `.npy` of shape `[H, W]`.
pub fn write_raw(path: &Path, depth: &Tensor) -> Result<()> {
    write_atomically(path, &npy::to_bytes(&[depth.h, depth.w], &depth.data))
}
