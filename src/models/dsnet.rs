//! DSNet, the depth network of Omega-Net (Tosi et al., CVPR 2020), from its authors'
//! TensorFlow checkpoint (`tf.train.Saver`'s tensor bundle, read by
//! [`crate::import::tf_checkpoint`]). The network is written out as ONNX nodes named by the
//! checkpoint's variable scopes, which the generic lowering runs as it runs an exported graph;
//! it follows the authors' `networks/network_components.py` and `networks/ops.py`
//! (github.com/CVLAB-Unibo/omeganet):
//!
//! - the input is the photo in 0..1; every conv is a reflection pad of 1 and a 3x3 conv
//!   (`Conv/weights`, HWIO), then slim's batch norm without a scale (`Conv/BatchNorm/{beta,
//!   moving_mean, moving_variance}`, epsilon 0.001) and ReLU;
//! - the image pyramid `feature_extractor/img_pyramid/conv{1..5}{a,b}`: 16 to 256 channels,
//!   each `a` conv stride 2, its five `b` maps kept;
//! - per scale 5..1 (`monocular_depthnet/L{k}`): the estimator's four convs (64, 48, 32, 16)
//!   over the pyramid map and the coarser scale's upsampled features, the disparity head (64,
//!   32, 16, then a 1-channel conv with a bias, `10 * sigmoid + 0.01`) plus the coarser
//!   disparity upsampled (TF's legacy bilinear x2), and the upsampler for the next scale
//!   (nearest x2, conv);
//! - the output, as the authors' `prepare_disp`: the finest disparity (half the input size)
//!   over its mean, resized to the input bilinearly. The semantic head of L1 is left out.

use crate::error::{Error, Result};
use crate::import::onnx::build::{Writer, float_attr, int_attr, ints_attr, text_attr};
use crate::import::onnx::{Data, OnnxModel};
use crate::import::tf_checkpoint::Bundle;

/// The variable that marks a DSNet, and the scope its network's names are under.
const MARK: &str = "monocular_depthnet/L5/estimator/build_estimator/disp-3/Conv/weights";
/// The pyramid's channels at scales 1..5 (`NUM_FEATURES * 2^(k-1)`).
const PYRAMID: [usize; 5] = [16, 32, 64, 128, 256];
/// Channels out of the estimator's convs `disp-3` .. `disp-6`.
const ESTIMATOR: [usize; 4] = [64, 48, 32, 16];
/// Channels out of the disparity head's convs 1..3.
const HEAD: [usize; 3] = [64, 32, 16];
/// The estimator's output features, which the upsampler keeps.
const FEATURES: usize = 16;
/// `DISP_SCALING` and `MIN_DISP`: disparity is `10 * sigmoid + 0.01`.
const DISP_SCALING: f32 = 10.0;
const MIN_DISP: f32 = 0.01;
/// slim's batch-norm epsilon.
const BN_EPSILON: f32 = 0.001;

/// The ONNX nodes being written and the checkpoint they take weights from.
struct Net<'b> {
    w: Writer,
    bundle: &'b Bundle,
    /// The scope above `monocular_depthnet` (`MultiViewNetwork/` in Omega-Net's).
    prefix: String,
}

impl Net<'_> {
    /// Variable `scope/Conv/NAME` of the checkpoint, checked to be of `shape`.
    fn variable(&self, scope: &str, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
        let key = format!("{}{scope}/Conv/{name}", self.prefix);
        let (s, v) = self.bundle.tensor(&key)?;
        if s != shape {
            return Err(Error::tensor_shape(&self.bundle.file, key, s, shape));
        }
        Ok(v)
    }

    /// The authors' `conv2d`: reflection pad 1, the 3x3 conv of `scope` from `cin` to `cout`
    /// channels at `stride`, then batch norm and ReLU (`norm`) or its bias (not).
    fn conv(
        &mut self,
        scope: &str,
        x: &str,
        (cin, cout): (usize, usize),
        stride: i64,
        norm: bool,
    ) -> Result<String> {
        let hwio = self.variable(scope, "weights", &[3, 3, cin, cout])?;
        // HWIO to ONNX's OIHW.
        let mut oihw = vec![0.0; hwio.len()];
        for (i, &v) in hwio.iter().enumerate() {
            let (o, rest) = (i % cout, i / cout);
            let (ci, tap) = (rest % cin, rest / cin);
            oihw[(o * cin + ci) * 9 + tap] = v;
        }
        let padded = self.w.reflect_pad1(&format!("{scope}/pad"), x);
        let weights = self.w.constant(
            &format!("{scope}/Conv/weights"),
            vec![cout, cin, 3, 3],
            Data::F32(oihw),
        );
        let mut inputs = vec![padded, weights];
        if !norm {
            let b = self.variable(scope, "biases", &[cout])?;
            inputs.push(
                self.w
                    .constant(&format!("{scope}/Conv/biases"), vec![cout], Data::F32(b)),
            );
        }
        let inputs: Vec<&str> = inputs.iter().map(String::as_str).collect();
        let attrs = vec![
            ints_attr("kernel_shape", &[3, 3]),
            ints_attr("strides", &[stride, stride]),
        ];
        let y = self.w.op(&format!("{scope}/Conv"), "Conv", &inputs, attrs);
        if !norm {
            return Ok(y);
        }
        let mut bn = vec![y];
        let ones = self.w.constant(
            &format!("{scope}/Conv/BatchNorm/scale"),
            vec![cout],
            Data::F32(vec![1.0; cout]),
        );
        bn.push(ones);
        for p in ["beta", "moving_mean", "moving_variance"] {
            let v = self.variable(scope, &format!("BatchNorm/{p}"), &[cout])?;
            let name = format!("{scope}/Conv/BatchNorm/{p}");
            bn.push(self.w.constant(&name, vec![cout], Data::F32(v)));
        }
        let bn: Vec<&str> = bn.iter().map(String::as_str).collect();
        let y = self.w.op(
            &format!("{scope}/Conv/BatchNorm"),
            "BatchNormalization",
            &bn,
            vec![float_attr("epsilon", BN_EPSILON)],
        );
        Ok(self.w.op(&format!("{scope}/Relu"), "Relu", &[&y], vec![]))
    }

    /// `x` resized x2 (node `name`): nearest (TF's `resize_nearest_neighbor`) or bilinear
    /// (`resize_bilinear`), both with TF1's rule, source = destination / 2.
    fn upsample(&mut self, name: &str, x: &str, linear: bool) -> String {
        let scales = self.w.constant(
            "upsample.scales",
            vec![4],
            Data::F32(vec![1.0, 1.0, 2.0, 2.0]),
        );
        let mut attrs = vec![
            text_attr("mode", if linear { "linear" } else { "nearest" }),
            text_attr("coordinate_transformation_mode", "asymmetric"),
        ];
        if !linear {
            attrs.push(text_attr("nearest_mode", "floor"));
        }
        self.w.op(name, "Resize", &[x, "", &scales], attrs)
    }

    /// The pyramid's five feature maps (scales 1..5) of `image`.
    fn pyramid(&mut self) -> Result<Vec<String>> {
        let (mut x, mut cin, mut out) = ("image".to_string(), 3, Vec::new());
        for (k, &f) in PYRAMID.iter().enumerate() {
            let scope = format!("feature_extractor/img_pyramid/conv{}", k + 1);
            x = self.conv(&format!("{scope}a"), &x, (cin, f), 2, true)?;
            x = self.conv(&format!("{scope}b"), &x, (f, f), 1, true)?;
            out.push(x.clone());
            cin = f;
        }
        Ok(out)
    }

    /// Scale `k`'s disparity head on the estimator's `x`: `10 * sigmoid(conv) + 0.01`.
    fn disparity(&mut self, k: usize, x: &str) -> Result<String> {
        let scope = format!("monocular_depthnet/L{k}/disparity/disparity_estimator");
        let (mut y, mut cin) = (x.to_string(), FEATURES);
        for (i, &c) in HEAD.iter().enumerate() {
            y = self.conv(&format!("{scope}/conv{}", i + 1), &y, (cin, c), 1, true)?;
            cin = c;
        }
        let y = self.conv(&format!("{scope}/disparity"), &y, (cin, 1), 1, false)?;
        let y = self
            .w
            .op(&format!("{scope}/Sigmoid"), "Sigmoid", &[&y], vec![]);
        let s = self
            .w
            .constant("disparity.scaling", vec![1], Data::F32(vec![DISP_SCALING]));
        let m = self
            .w
            .constant("disparity.min", vec![1], Data::F32(vec![MIN_DISP]));
        let y = self.w.op(&format!("{scope}/mul"), "Mul", &[&y, &s], vec![]);
        Ok(self.w.op(&format!("{scope}/add"), "Add", &[&y, &m], vec![]))
    }

    /// Scales 5..1 over the pyramid: the finest disparity (half the input's size).
    fn decoder(&mut self, pyramid: &[String]) -> Result<String> {
        let (mut up, mut updisp): (Option<String>, Option<String>) = (None, None);
        for k in (1..=5).rev() {
            let base = format!("monocular_depthnet/L{k}");
            let (mut x, mut cin) = match &up {
                None => (pyramid[k - 1].clone(), PYRAMID[k - 1]),
                Some(u) => {
                    let cat = self.w.op(
                        &format!("{base}/estimator/concat"),
                        "Concat",
                        &[&pyramid[k - 1], u],
                        vec![int_attr("axis", 1)],
                    );
                    (cat, PYRAMID[k - 1] + FEATURES)
                }
            };
            for (i, &c) in ESTIMATOR.iter().enumerate() {
                let scope = format!("{base}/estimator/build_estimator/disp-{}", i + 3);
                x = self.conv(&scope, &x, (cin, c), 1, true)?;
                cin = c;
            }
            let mut disp = self.disparity(k, &x)?;
            if let Some(coarse) = &updisp {
                let name = format!("{base}/disparity/add_upsampled");
                disp = self.w.op(&name, "Add", &[&disp, coarse], vec![]);
            }
            if k == 1 {
                return Ok(disp);
            }
            let name = format!("{base}/disparity/depth_upsampling");
            updisp = Some(self.upsample(&name, &disp, true));
            let scope = format!("{base}/upsampler/bilinear_upsampling_by_convolution");
            let near = self.upsample(&format!("{scope}/upsample_nn"), &x, false);
            up = Some(self.conv(&scope, &near, (FEATURES, FEATURES), 1, true)?);
        }
        unreachable!("the loop returns at scale 1")
    }
}

/// The checkpoint's DSNet as one ONNX graph from the image (`[1, 3, H, W]`, values in 0..1,
/// H and W free multiples of 32) to its output (`[1, 1, H, W]`): relative inverse depth, the
/// finest disparity over its mean, as the authors' `prepare_disp` gives it.
pub fn graph(bundle: &Bundle) -> Result<OnnxModel> {
    let marks: Vec<&str> = bundle
        .variables
        .keys()
        .filter_map(|k| k.strip_suffix(MARK))
        .filter(|p| p.is_empty() || p.ends_with('/'))
        .collect();
    let prefix = match marks.as_slice() {
        [p] => p.to_string(),
        [] => {
            return Err(Error::checkpoint(
                &bundle.file,
                format!(
                    "no DSNet in it: no variable ending in '{MARK}' (Omega-Net's checkpoint \
                     holds MultiViewNetwork/{MARK})"
                ),
            ));
        }
        more => {
            return Err(Error::checkpoint(
                &bundle.file,
                format!(
                    "{} DSNets in it (under {more:?}); wgdepth runs a checkpoint of one",
                    more.len()
                ),
            ));
        }
    };
    let mut n = Net {
        w: Writer::default(),
        bundle,
        prefix,
    };
    let pyramid = n.pyramid()?;
    let disp = n.decoder(&pyramid)?;
    let mean =
        n.w.op("prepare_disp/mean", "GlobalAveragePool", &[&disp], vec![]);
    let normalised =
        n.w.op("prepare_disp/normalize", "Div", &[&disp, &mean], vec![]);
    n.upsample("disparity", &normalised, true);
    Ok(n.w.finish(
        bundle.file.clone(),
        "DSNet (Omega-Net's TensorFlow checkpoint)",
        "image",
        "disparity",
    ))
}
