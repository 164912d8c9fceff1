//! MonoDepth2 (Godard et al., ICCV 2019) from its authors' release folders: `encoder.pth`
//! (torchvision's ResNet18 under `ResnetEncoder`, with the `height`, `width` and `use_stereo`
//! its trainer saves beside the weights) and `depth.pth` (`DepthDecoder`). The state dicts are
//! read as data ([`crate::import::pth`]) and the network is written out as ONNX nodes named
//! by the checkpoints' keys, which the generic lowering runs as it runs an exported graph:
//!
//! - encoder: `(x - 0.45) / 0.225` (the lowering's normalisation), conv1 7x7/2, bn1, ReLU,
//!   max pool 3x3/2, four stages of two basic blocks (3x3 convs, batch norms, a 1x1/2
//!   downsample where the stage halves the map), keeping the five feature maps;
//! - decoder: per scale 4..0, `decoder.{2k}` (reflection pad 1, 3x3 conv, ELU), nearest x2,
//!   the skip concat, `decoder.{2k+1}`; then `decoder.10`, the scale-0 disparity conv, and the
//!   sigmoid;
//! - `disp_to_depth(disp, 0.1, 100)`: depth `1 / (1/100 + (1/0.1 - 1/100) * disp)`, times 5.4
//!   (`STEREO_SCALE_FACTOR` of the authors' `test_simple.py`) where the encoder says
//!   `use_stereo`, which makes it metres.

use std::io::Read;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::import::onnx::build::{Writer, float_attr, int_attr, ints_attr, text_attr};
use crate::import::onnx::{Data, OnnxModel};
use crate::import::pth::{Checkpoint, Entry};
use crate::tensor::Size;

/// `disp_to_depth`'s nearest and farthest depth, as the authors' evaluation uses them.
pub const MIN_DEPTH: f32 = 0.1;
/// See [`MIN_DEPTH`].
pub const MAX_DEPTH: f32 = 100.0;
/// The stereo-trained models' depth in metres: KITTI's baseline over the training rig's.
pub const STEREO_SCALE_FACTOR: f32 = 5.4;

/// Channels of the encoder's five feature maps and of the decoder's five scales.
const ENC: [usize; 5] = [64, 64, 128, 256, 512];
const DEC: [usize; 5] = [16, 32, 64, 128, 256];

/// A release folder read: both state dicts and what the encoder says of its training.
#[derive(Clone, Debug)]
pub struct Release {
    /// `encoder.pth`.
    pub encoder: Checkpoint,
    /// `depth.pth`.
    pub depth: Checkpoint,
    /// The training size (`width` x `height` in `encoder.pth`).
    pub size: Size,
    /// `use_stereo`: trained with stereo pairs, so the depth is in metres after the factor.
    pub stereo: bool,
    /// What was read (the folder, the archive or the encoder's file), for reports.
    pub path: PathBuf,
}

/// Reads a release: a folder holding `encoder.pth` and `depth.pth`, a `.zip` of one (as
/// the authors publish it), or either `.pth` file with the other beside it.
pub fn read_release(path: &Path) -> Result<Release> {
    let file = path.display().to_string();
    let (encoder, depth) = if path.is_dir() {
        (
            Checkpoint::read(&path.join("encoder.pth"))?,
            Checkpoint::read(&path.join("depth.pth"))?,
        )
    } else if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("zip"))
    {
        return release_from_zip(&crate::weights::read_file(path)?, &file);
    } else {
        let dir = path.parent().unwrap_or(Path::new("."));
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if name != "encoder.pth" && name != "depth.pth" {
            return Err(Error::argument(
                "--weights",
                format!(
                    "'{file}': monodepth2 reads a release folder (or its .zip) holding \
                     encoder.pth and depth.pth"
                ),
            ));
        }
        (
            Checkpoint::read(&dir.join("encoder.pth"))?,
            Checkpoint::read(&dir.join("depth.pth"))?,
        )
    };
    release_of(encoder, depth, path)
}

/// A release from the bytes of its `.zip` (`file` names it in errors and reports).
pub fn release_from_zip(bytes: &[u8], file: &str) -> Result<Release> {
    let mut z = zip::ZipArchive::new(std::io::Cursor::new(bytes))
        .map_err(|e| Error::checkpoint(file, format!("not a zip archive: {e}")))?;
    let encoder = zip_member(&mut z, file, "encoder.pth")?;
    let depth = zip_member(&mut z, file, "depth.pth")?;
    release_of(encoder, depth, Path::new(file))
}

/// The release of the two state dicts, with the encoder's training size and `use_stereo`.
fn release_of(encoder: Checkpoint, depth: Checkpoint, path: &Path) -> Result<Release> {
    let int = |key: &str| match encoder.get(key) {
        Some(Entry::Int(v)) if (32..=8192).contains(v) && v % 32 == 0 => Ok(*v as usize),
        Some(other) => Err(Error::checkpoint(
            &encoder.file,
            format!("'{key}' is {other:?}; expected the training size, a multiple of 32"),
        )),
        None => Err(Error::checkpoint(
            &encoder.file,
            format!(
                "no '{key}' entry: not a MonoDepth2 encoder.pth (its trainer saves the training size)"
            ),
        )),
    };
    let size = Size::new(int("width")?, int("height")?);
    let stereo = matches!(encoder.get("use_stereo"), Some(Entry::Bool(true)));
    Ok(Release {
        encoder,
        depth,
        size,
        stereo,
        path: path.to_path_buf(),
    })
}

/// The one member of archive `z` (`file`) whose name ends in `/NAME` (or is `NAME`).
fn zip_member(
    z: &mut zip::ZipArchive<std::io::Cursor<&[u8]>>,
    file: &str,
    name: &str,
) -> Result<Checkpoint> {
    let found: Vec<String> = z
        .file_names()
        .filter_map(|n| n.ok().map(String::from))
        .filter(|n| n == name || n.ends_with(&format!("/{name}")))
        .collect();
    let [member] = found.as_slice() else {
        return Err(Error::checkpoint(
            file,
            format!(
                "holds {} files named {name}; a MonoDepth2 release holds one",
                found.len()
            ),
        ));
    };
    let e = z
        .by_name(member)
        .map_err(|e| Error::checkpoint(file, format!("{member}: {e}")))?;
    // A ResNet18 encoder is 45 MB; nothing a release holds comes near this.
    let limit = 1u64 << 30;
    let mut bytes = Vec::new();
    e.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::checkpoint(file, format!("{member}: {e}")))?;
    if bytes.len() as u64 > limit {
        return Err(Error::checkpoint(file, format!("{member} is over 1 GiB")));
    }
    Checkpoint::parse(&bytes, &format!("{file}:{member}"))
}

/// The ONNX nodes of a network being written, and the checkpoint they take weights from.
struct Net<'r> {
    w: Writer,
    ckpt: &'r Checkpoint,
}

impl Net<'_> {
    /// Tensor `key` of the checkpoint as an initializer, checked to be of `shape`.
    fn weight(&mut self, key: &str, shape: &[usize]) -> Result<String> {
        let (s, v) = self.ckpt.tensor(key)?;
        if s != shape {
            return Err(Error::tensor_shape(&self.ckpt.file, key, s.to_vec(), shape));
        }
        Ok(self.w.constant(key, shape.to_vec(), Data::F32(v.to_vec())))
    }

    fn constant(&mut self, name: &str, dims: Vec<usize>, data: Data) -> String {
        self.w.constant(name, dims, data)
    }

    fn op(
        &mut self,
        name: &str,
        op: &str,
        inputs: &[&str],
        attrs: Vec<crate::import::onnx::proto::AttributeProto>,
    ) -> String {
        self.w.op(name, op, inputs, attrs)
    }

    /// `Conv` of `prefix.weight` (and `prefix.bias` where `bias`), `k`x`k`, from `cin` to
    /// `cout` channels, zero pads `pad`.
    #[allow(clippy::too_many_arguments)]
    fn conv(
        &mut self,
        prefix: &str,
        x: &str,
        (cin, cout, k): (usize, usize, usize),
        stride: i64,
        pad: i64,
        bias: bool,
    ) -> Result<String> {
        let w = self.weight(&format!("{prefix}.weight"), &[cout, cin, k, k])?;
        let mut inputs = vec![x.to_string(), w];
        if bias {
            inputs.push(self.weight(&format!("{prefix}.bias"), &[cout])?);
        }
        let inputs: Vec<&str> = inputs.iter().map(String::as_str).collect();
        let k = k as i64;
        Ok(self.op(
            prefix,
            "Conv",
            &inputs,
            vec![
                ints_attr("kernel_shape", &[k, k]),
                ints_attr("strides", &[stride, stride]),
                ints_attr("pads", &[pad; 4]),
            ],
        ))
    }

    /// `BatchNormalization` of `prefix.{weight,bias,running_mean,running_var}` (PyTorch's
    /// epsilon, 1e-5).
    fn batch_norm(&mut self, prefix: &str, x: &str, c: usize) -> Result<String> {
        let mut inputs = vec![x.to_string()];
        for p in ["weight", "bias", "running_mean", "running_var"] {
            inputs.push(self.weight(&format!("{prefix}.{p}"), &[c])?);
        }
        let inputs: Vec<&str> = inputs.iter().map(String::as_str).collect();
        Ok(self.op(
            prefix,
            "BatchNormalization",
            &inputs,
            vec![float_attr("epsilon", 1e-5)],
        ))
    }

    /// `Conv3x3`: reflection pad 1, then the 3x3 conv `prefix` with its bias.
    fn conv3x3(&mut self, prefix: &str, x: &str, cin: usize, cout: usize) -> Result<String> {
        let padded = self.w.reflect_pad1(&format!("{prefix}.pad"), x);
        self.conv(prefix, &padded, (cin, cout, 3), 1, 0, true)
    }

    /// torchvision's `BasicBlock` `prefix`: two 3x3 convs with batch norms, the identity or
    /// the 1x1 downsample added, ReLU.
    fn basic_block(
        &mut self,
        prefix: &str,
        x: &str,
        cin: usize,
        cout: usize,
        stride: i64,
    ) -> Result<String> {
        let y = self.conv(
            &format!("{prefix}.conv1"),
            x,
            (cin, cout, 3),
            stride,
            1,
            false,
        )?;
        let y = self.batch_norm(&format!("{prefix}.bn1"), &y, cout)?;
        let y = self.op(&format!("{prefix}.relu1"), "Relu", &[&y], vec![]);
        let y = self.conv(&format!("{prefix}.conv2"), &y, (cout, cout, 3), 1, 1, false)?;
        let y = self.batch_norm(&format!("{prefix}.bn2"), &y, cout)?;
        let skip = if stride != 1 || cin != cout {
            let d = self.conv(
                &format!("{prefix}.downsample.0"),
                x,
                (cin, cout, 1),
                stride,
                0,
                false,
            )?;
            self.batch_norm(&format!("{prefix}.downsample.1"), &d, cout)?
        } else {
            x.to_string()
        };
        let sum = self.op(&format!("{prefix}.add"), "Add", &[&y, &skip], vec![]);
        Ok(self.op(prefix, "Relu", &[&sum], vec![]))
    }

    /// The ResNet18 encoder from `image`: its five feature maps.
    fn encoder(&mut self) -> Result<Vec<String>> {
        let x = self.conv("encoder.conv1", "image", (3, 64, 7), 2, 3, false)?;
        let x = self.batch_norm("encoder.bn1", &x, 64)?;
        let mut features = vec![self.op("encoder.relu", "Relu", &[&x], vec![])];
        let mut x = self.op(
            "encoder.maxpool",
            "MaxPool",
            &[&features[0]],
            vec![
                ints_attr("kernel_shape", &[3, 3]),
                ints_attr("strides", &[2, 2]),
                ints_attr("pads", &[1; 4]),
            ],
        );
        for layer in 1..=4 {
            let (cin, cout) = (ENC[layer - 1], ENC[layer]);
            for block in 0..2 {
                let stride = if layer > 1 && block == 0 { 2 } else { 1 };
                let c = if block == 0 { cin } else { cout };
                x = self.basic_block(
                    &format!("encoder.layer{layer}.{block}"),
                    &x,
                    c,
                    cout,
                    stride,
                )?;
            }
            features.push(x.clone());
        }
        Ok(features)
    }

    /// The depth decoder over the encoder's `features`: the scale-0 disparity conv's output.
    fn decoder(&mut self, features: &[String]) -> Result<String> {
        let mut x = features[4].clone();
        let scales = self.constant(
            "upsample.scales",
            vec![4],
            Data::F32(vec![1.0, 1.0, 2.0, 2.0]),
        );
        let mut conv = 0;
        for i in (0..5).rev() {
            let cin = if i == 4 { ENC[4] } else { DEC[i + 1] };
            let y = self.conv3x3(&format!("decoder.{conv}.conv.conv"), &x, cin, DEC[i])?;
            let y = self.op(
                &format!("decoder.{conv}.nonlin"),
                "Elu",
                &[&y],
                vec![float_attr("alpha", 1.0)],
            );
            conv += 1;
            let up = self.op(
                &format!("upsample.{i}"),
                "Resize",
                &[&y, "", &scales],
                vec![
                    text_attr("mode", "nearest"),
                    text_attr("coordinate_transformation_mode", "asymmetric"),
                    text_attr("nearest_mode", "floor"),
                ],
            );
            let (y, cin) = if i > 0 {
                let cat = self.op(
                    &format!("concat.{i}"),
                    "Concat",
                    &[&up, &features[i - 1]],
                    vec![int_attr("axis", 1)],
                );
                (cat, DEC[i] + ENC[i - 1])
            } else {
                (up, DEC[i])
            };
            let y = self.conv3x3(&format!("decoder.{conv}.conv.conv"), &y, cin, DEC[i])?;
            x = self.op(
                &format!("decoder.{conv}.nonlin"),
                "Elu",
                &[&y],
                vec![float_attr("alpha", 1.0)],
            );
            conv += 1;
        }
        self.conv3x3("decoder.10.conv", &x, DEC[0], 1)
    }
}

/// The release as one ONNX graph from the image (`[1, 3, H, W]`, values in 0..1, H and W
/// free) to depth (`[1, 1, H, W]`), with `disp_to_depth` and, for stereo models, the metric
/// factor at its end. The input normalisation is the lowering's (`(x - 0.45) / 0.225`).
pub fn graph(r: &Release) -> Result<OnnxModel> {
    if r.encoder.get("encoder.layer1.0.conv3.weight").is_some() {
        return Err(Error::checkpoint(
            &r.encoder.file,
            "a ResNet50 encoder (its blocks have a conv3); the MonoDepth2 releases are ResNet18, which wgdepth builds",
        ));
    }
    let mut n = Net {
        w: Writer::default(),
        ckpt: &r.encoder,
    };
    let features = n.encoder()?;
    n.ckpt = &r.depth;
    let d = n.decoder(&features)?;
    let disp = n.op("disp", "Sigmoid", &[&d], vec![]);
    let (min_disp, max_disp) = (1.0 / MAX_DEPTH, 1.0 / MIN_DEPTH);
    let k = if r.stereo { STEREO_SCALE_FACTOR } else { 1.0 };
    let b = n.constant(
        "disp_to_depth.scale",
        vec![1],
        Data::F32(vec![(max_disp - min_disp) / k]),
    );
    let a = n.constant("disp_to_depth.min", vec![1], Data::F32(vec![min_disp / k]));
    let scaled = n.op("disp_to_depth.mul", "Mul", &[&disp, &b], vec![]);
    let scaled = n.op("disp_to_depth.add", "Add", &[&scaled, &a], vec![]);
    n.op("depth", "Reciprocal", &[&scaled], vec![]);
    Ok(n.w.finish(
        r.path.display().to_string(),
        "MonoDepth2 release (PyTorch state dicts)",
        "image",
        "depth",
    ))
}
