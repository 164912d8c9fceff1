//! The trained networks imported from their TFLite files, against external references: a
//! float executor of the same files written in Python (tests/data/tflite/, with its numbers
//! against the authors' runtime, ai-edge-litert), LiteRT's own output, and the fast-depth
//! authors' PyTorch output. Plus the importer's round trip and its errors. No Python runs
//! here: the references are committed.

mod common;

use std::path::{Path, PathBuf};

use common::{assert_close, tmp, wgdepth};
use wgdepth::gpu::GpuGraph;
use wgdepth::import::tflite;
use wgdepth::models::{self, LoadRequest, fastdepth, pydnet_kitti, pydnet_v1};
use wgdepth::weights::{self, StoreDtype, WeightFile};
use wgdepth::{Error, Size, Tensor, npy};

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(rel)
}

fn weights_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("weights")
        .join(name)
}

/// A `[h, w]` float reference as a one-channel tensor.
fn reference(rel: &str) -> Tensor {
    let (shape, v) = npy::read_f32(&data(rel)).unwrap();
    Tensor::new(shape[0], shape[1], 1, v)
}

/// The reference scripts' input: uint8 HWC, exactly `u8 as f32 / 255` as the network input.
fn u8_input(rel: &str) -> Tensor {
    let bytes = std::fs::read(data(rel)).unwrap();
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    let shape: Vec<usize> = npy.shape().iter().map(|&d| d as usize).collect();
    let v: Vec<u8> = npy.into_vec().unwrap();
    Tensor::new(
        shape[0],
        shape[1],
        shape[2],
        v.into_iter().map(|b| b as f32 / 255.0).collect(),
    )
}

/// The output of `model` on the CPU and, where there is a GPU, on it.
fn outputs(model: &models::LoadedModel, input: &Tensor) -> Vec<(&'static str, Tensor)> {
    let mut v = vec![("CPU", model.graph.run_cpu(input).unwrap())];
    if let Some(ctx) = common::gpu() {
        let gpu = GpuGraph::new(ctx, &model.graph).unwrap();
        v.push(("GPU", gpu.run(input).unwrap()));
    }
    v
}

fn max_abs(t: &Tensor) -> f32 {
    t.data.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// ||a - b|| / ||b||.
fn relative_rms(a: &Tensor, b: &Tensor) -> f64 {
    let (mut d, mut n) = (0.0f64, 0.0f64);
    for (&x, &y) in a.data.iter().zip(&b.data) {
        d += ((x - y) as f64).powi(2);
        n += (y as f64).powi(2);
    }
    (d / n).sqrt()
}

#[test]
fn pydnet_v1_matches_the_float_reference_at_640x448_and_320x256() {
    // The Python float executor agrees with LiteRT's float kernels to ~1e-6 of the maximum;
    // f32 sums in another order over 40 layers: 1e-4 of the output's maximum (outputs
    // reach ~230), plus 1e-4 relative.
    for (w, h) in [(640, 448), (320, 256)] {
        let model = common::load(pydnet_v1::ARCH, Size::new(w, h));
        let input = u8_input(&format!("tflite/pydnet_v1_input_{w}x{h}_u8.npy"));
        let want = reference(&format!("tflite/pydnet_v1_float_{w}x{h}.npy"));
        for (device, got) in outputs(&model, &input) {
            let what = format!("pydnet-v1 {w}x{h} {device} vs the float reference");
            assert_close(&what, &got, &want, 1e-4, 1e-4 * max_abs(&want));
        }
    }
}

#[test]
fn pydnet_v1_agrees_with_the_authors_runtime_within_its_int8_error() {
    // LiteRT's hybrid kernels quantize each conv's input to int8 on the fly; measured here
    // (tests/data/tflite/README.md): relative RMS 0.043 and worst error 0.066 of the maximum
    // against the exact float graph. wgdepth runs that float graph, so it must sit that
    // close to LiteRT, not closer and not much farther.
    let model = common::load(pydnet_v1::ARCH, Size::new(640, 448));
    let input = u8_input("tflite/pydnet_v1_input_640x448_u8.npy");
    let litert = reference("tflite/pydnet_v1_litert_640x448.npy");
    let got = model.graph.run_cpu(&input).unwrap();
    let rms = relative_rms(&got, &litert);
    let worst = got
        .data
        .iter()
        .zip(&litert.data)
        .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()))
        / max_abs(&litert);
    assert!(
        (0.02..0.06).contains(&rms),
        "relative RMS against LiteRT {rms}"
    );
    assert!(
        worst < 0.1,
        "worst error against LiteRT {worst} of the maximum"
    );
}

#[test]
fn pydnet_kitti_matches_the_float_reference_at_640x192_and_384x128() {
    // The Python float executor agrees with LiteRT running a float-weight copy of the file to
    // ~1.4e-7 relative RMS (tests/data/tflite/README.md). Outputs lie in about [-0.31, -0.01]:
    // 1e-4 relative, plus 1e-4 of the largest magnitude for values near zero.
    for (w, h) in [(640, 192), (384, 128)] {
        let model = common::load(pydnet_kitti::ARCH, Size::new(w, h));
        let input = u8_input(&format!("tflite/pydnet_kitti_input_{w}x{h}_u8.npy"));
        let want = reference(&format!("tflite/pydnet_kitti_float_{w}x{h}.npy"));
        assert_eq!(
            (want.w, want.h),
            (w / 2, h / 2),
            "the output is at half resolution"
        );
        for (device, got) in outputs(&model, &input) {
            let what = format!("pydnet-kitti {w}x{h} {device} vs the float reference");
            assert_close(&what, &got, &want, 1e-4, 1e-4 * max_abs(&want));
        }
    }
}

#[test]
fn winograd_stays_close_to_the_direct_kernels_on_the_trained_pydnets() {
    // Winograd F(4x4,3x3) on every 3x3 stride-1 layer it fits (forced on, more layers than
    // the automatic choice) against the direct px kernels, same adapter, same input: measured
    // on lavapipe 1.5e-6 (pydnet-v1) and 1.0e-6 (pydnet-kitti) of the output's maximum at
    // worst, 3.7e-5 and 4.6e-6 relative per element (30 layers each, with the 32- and
    // 8-channel variants). Bound: 1e-5 of the maximum plus 1e-4
    // relative, an order of magnitude inside the parity tests' 1e-4 of the maximum.
    use wgdepth::gpu::{ConvKernel, GpuOptions};
    let Some(ctx) = common::gpu() else { return };
    if ctx.fixed_subgroup_size() != Some(8) {
        eprintln!("{}: no 8-lane subgroups, no Winograd here", ctx.describe());
        return;
    }
    let cases = [
        (
            pydnet_v1::ARCH,
            Size::new(640, 448),
            "pydnet_v1_input_640x448_u8.npy",
        ),
        (
            pydnet_kitti::ARCH,
            Size::new(640, 192),
            "pydnet_kitti_input_640x192_u8.npy",
        ),
    ];
    for (arch, size, input) in cases {
        let model = common::load(arch, size);
        let input = u8_input(&format!("tflite/{input}"));
        let run = |winograd| {
            let opts = GpuOptions {
                conv_kernel: Some(ConvKernel::Px4),
                winograd: Some(winograd),
                ..Default::default()
            };
            let gpu = GpuGraph::with_options(ctx, &model.graph, opts).unwrap();
            let ran = gpu
                .dispatches()
                .iter()
                .filter(|d| d.kernel.starts_with("conv2d_winograd"))
                .count();
            (gpu.run(&input).unwrap(), ran)
        };
        let ((direct, none), (wino, ran)) = (run(false), run(true));
        assert_eq!(none, 0, "{}: Winograd ran with it off", arch.name());
        assert!(ran > 10, "{}: Winograd ran on {ran} layers", arch.name());
        let what = format!("{} {size}: Winograd on {ran} layers vs direct", arch.name());
        assert_close(&what, &wino, &direct, 1e-4, 1e-5 * max_abs(&direct));
    }
}

#[test]
fn pydnet_kitti_agrees_with_the_authors_runtime_within_its_int8_error() {
    // LiteRT's hybrid kernels quantize each conv's input to int8 on the fly; against the exact
    // float graph its output is off by a median 0.585% per pixel (relative RMS 0.71%),
    // measured in tests/data/tflite/README.md. wgdepth runs the float graph, so it must sit
    // that close to LiteRT: under 1% median, and not suspiciously closer than the int8 error.
    let model = common::load(pydnet_kitti::ARCH, Size::new(640, 192));
    let input = u8_input("tflite/pydnet_kitti_input_640x192_u8.npy");
    let litert = reference("tflite/pydnet_kitti_litert_640x192.npy");
    let got = model.graph.run_cpu(&input).unwrap();
    let mut rel: Vec<f64> = got
        .data
        .iter()
        .zip(&litert.data)
        .map(|(&a, &b)| ((a - b) / b).abs() as f64)
        .collect();
    rel.sort_by(f64::total_cmp);
    let median = rel[rel.len() / 2];
    assert!(
        (0.003..0.01).contains(&median),
        "median relative error against LiteRT {median}"
    );
    let rms = relative_rms(&got, &litert);
    assert!(rms < 0.015, "relative RMS against LiteRT {rms}");
    assert!(
        got.data.iter().all(|&v| v < 0.0),
        "the network's own output is negative"
    );
}

#[test]
fn fastdepth_reproduces_the_authors_pytorch_output() {
    // The authors' test vector: their input (float64 HWC) and their pruned model's output in
    // metres. In float with the int8 weights dequantized: RMSE 0.0497 m, correlation 0.99878
    // (tests/data/tflite/README.md, from the Python float executor).
    let model = common::load(fastdepth::ARCH, Size::new(224, 224));
    let (shape, rgb) = npy::read_f32(&data("fastdepth_official/rgb.npy")).unwrap();
    assert_eq!(shape, vec![224, 224, 3]);
    let input = Tensor::new(224, 224, 3, rgb);
    let (_, pred) = npy::read_f32(&data("fastdepth_official/pred.npy")).unwrap();
    let float_ref = reference("tflite/fastdepth_float_224.npy");
    for (device, got) in outputs(&model, &input) {
        let n = pred.len() as f64;
        let mse: f64 = got
            .data
            .iter()
            .zip(&pred)
            .map(|(&a, &b)| ((a - b) as f64).powi(2))
            .sum::<f64>()
            / n;
        let mean = |v: &[f32]| v.iter().map(|&x| x as f64).sum::<f64>() / n;
        let (ma, mb) = (mean(&got.data), mean(&pred));
        let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
        for (&a, &b) in got.data.iter().zip(&pred) {
            let (da, db) = (a as f64 - ma, b as f64 - mb);
            sab += da * db;
            saa += da * da;
            sbb += db * db;
        }
        let corr = sab / (saa * sbb).sqrt();
        let rmse = mse.sqrt();
        assert!(
            rmse < 0.055,
            "{device}: RMSE {rmse} m against the authors' output"
        );
        assert!(
            corr > 0.998,
            "{device}: correlation {corr} with the authors' output"
        );
        assert_close(
            &format!("fastdepth {device} vs the float reference"),
            &got,
            &float_ref,
            1e-4,
            1e-5,
        );
    }
}

#[test]
fn trained_networks_gpu_matches_cpu_at_other_sizes() {
    let Some(_) = common::gpu() else { return };
    let mut rng = wgdepth::rng::Rng::new(3);
    for (arch, size) in [
        (fastdepth::ARCH, Size::new(320, 256)),
        (pydnet_v1::ARCH, Size::new(256, 192)),
        (pydnet_kitti::ARCH, Size::new(256, 320)),
    ] {
        let model = common::load(arch, size);
        let input = Tensor::new(
            size.h,
            size.w,
            3,
            (0..size.h * size.w * 3).map(|_| rng.unit()).collect(),
        );
        let cpu = model.graph.run_cpu(&input).unwrap();
        let gpu = GpuGraph::new(common::gpu().unwrap(), &model.graph)
            .unwrap()
            .run(&input)
            .unwrap();
        assert_close(
            &format!("{arch} {size}"),
            &gpu,
            &cpu,
            1e-4,
            1e-4 * max_abs(&cpu),
        );
    }
}

#[test]
fn running_the_tflite_file_equals_running_its_import_bit_for_bit() {
    for (arch, file, size) in [
        (
            pydnet_v1::ARCH,
            "optimized_pydnet++.tflite",
            Size::new(320, 256),
        ),
        (
            fastdepth::ARCH,
            "fastdepth_quant.tflite",
            Size::new(224, 224),
        ),
        (
            pydnet_kitti::ARCH,
            "pydnet_kitti.tflite",
            Size::new(384, 128),
        ),
    ] {
        let path = weights_file(file);
        let out = tmp(&format!("{arch}.safetensors"));
        let (code, stdout, stderr) = wgdepth(&[
            "import",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{stderr}");
        assert!(stdout.contains(arch.name()), "{stdout}");
        let converted = WeightFile::load(&out).unwrap();
        assert_eq!(converted.meta("arch"), Some(arch.name()));
        assert_eq!(converted.meta("source"), Some(file));
        assert_eq!(converted.meta("source_sha256").map(str::len), Some(64));
        let direct = models::load(&LoadRequest {
            weights: Some(path),
            size: Some(size),
            ..Default::default()
        })
        .unwrap();
        let imported = models::load(&LoadRequest {
            weights: Some(out),
            size: Some(size),
            ..Default::default()
        })
        .unwrap();
        assert_eq!(direct.config.arch, arch);
        assert_eq!(direct.graph, imported.graph, "{arch}: graphs differ");
        let input = wgdepth::bench::bench_input(&direct.graph);
        let (a, b) = (
            direct.graph.run_cpu(&input).unwrap(),
            imported.graph.run_cpu(&input).unwrap(),
        );
        assert!(
            a.data
                .iter()
                .zip(&b.data)
                .all(|(x, y)| x.to_bits() == y.to_bits()),
            "{arch}: outputs differ"
        );
    }
}

#[test]
fn bad_tflite_files_are_one_line_errors() {
    let real = std::fs::read(weights_file("fastdepth_quant.tflite")).unwrap();
    let truncated = tmp("truncated.tflite");
    std::fs::write(&truncated, &real[..real.len() / 2]).unwrap();
    let kitti = std::fs::read(weights_file("pydnet_kitti.tflite")).unwrap();
    let kitti_truncated = tmp("kitti_truncated.tflite");
    std::fs::write(&kitti_truncated, &kitti[..kitti.len() - 1000]).unwrap();
    let random = tmp("random.tflite");
    let mut rng = wgdepth::rng::Rng::new(5);
    let bytes: Vec<u8> = (0..4096).map(|_| rng.next_u64() as u8).collect();
    std::fs::write(&random, bytes).unwrap();
    let tiny = data("tflite/tiny_conv.tflite");
    let out = tmp("never.png");
    for (file, needle) in [
        (&truncated, "does not verify"),
        (&kitti_truncated, "does not verify"),
        (&random, "lacks the 'TFL3' identifier"),
        (
            &tiny,
            "holds none of the networks wgdepth reads from TFLite",
        ),
    ] {
        for args in [
            vec![
                "run",
                "--weights",
                file.to_str().unwrap(),
                "--input",
                "data/images/nyu_indoor.png",
                "--output",
                out.to_str().unwrap(),
                "--cpu",
            ],
            vec![
                "import",
                file.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
        ] {
            let (code, _, stderr) = wgdepth(&args);
            assert_ne!(code, 0, "{args:?} succeeded");
            assert!(!stderr.contains("panicked"), "{stderr}");
            assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
            assert!(
                stderr.starts_with("error:")
                    && stderr.contains(file.file_name().unwrap().to_str().unwrap())
                    && stderr.contains(needle),
                "{args:?}: expected '{needle}' in {stderr}"
            );
            assert!(!out.exists());
        }
    }
}

/// The parsed graph of a bundled TFLite file.
fn parsed(file: &str) -> tflite::Graph {
    let path = weights_file(file);
    tflite::Graph::parse(&std::fs::read(&path).unwrap(), file).unwrap()
}

fn one_line(e: &Error) -> String {
    let s = e.to_string();
    assert!(!s.contains('\n'), "{s}");
    s
}

#[test]
fn a_tensor_of_the_wrong_shape_is_named() {
    // PyDNet v1's conv2b weights as [32, 3, 3, 31] instead of [32, 3, 3, 32].
    let mut g = parsed("optimized_pydnet++.tflite");
    let t = g
        .tensors
        .iter_mut()
        .find(|t| t.name == "PSD/encoder/conv2b/weights")
        .unwrap();
    t.shape = vec![32, 3, 3, 31];
    if let Some(tflite::Constant::Floats(v)) = &mut t.constant {
        v.truncate(32 * 9 * 31);
    }
    let e = models::from_tflite(&g).unwrap_err();
    assert!(
        matches!(&e, Error::TensorShape { tensor, .. } if tensor == "PSD/encoder/conv2b/weights"),
        "{e:?}"
    );
    assert!(
        one_line(&e).contains("has shape [32, 3, 3, 31], expected [32, 3, 3, 32]"),
        "{e}"
    );
    // FastDepth's stem conv with 4 input channels.
    let mut g = parsed("fastdepth_quant.tflite");
    let op = g.ops.iter().find(|o| o.kind == "CONV_2D").unwrap();
    let w = op.inputs[1].unwrap();
    g.tensors[w].shape = vec![16, 3, 3, 4];
    g.tensors[w].constant = Some(tflite::Constant::Floats(vec![0.0; 16 * 9 * 4]));
    let e = models::from_tflite(&g).unwrap_err();
    assert!(
        one_line(&e)
            .contains("tensor 'convolution' has shape [16, 3, 3, 4], expected [_, 3, 3, 3]"),
        "{e}"
    );
    // The KITTI PyDNet's second conv reading 15 channels instead of 16.
    let mut g = parsed("pydnet_kitti.tflite");
    let op = g.ops.iter().filter(|o| o.kind == "CONV_2D").nth(1).unwrap();
    let w = op.inputs[1].unwrap();
    let name = g.tensors[w].name.clone();
    g.tensors[w].shape = vec![16, 3, 3, 15];
    g.tensors[w].constant = Some(tflite::Constant::Floats(vec![0.0; 16 * 9 * 15]));
    let e = models::from_tflite(&g).unwrap_err();
    assert!(
        matches!(&e, Error::TensorShape { tensor, .. } if *tensor == name),
        "{e:?}"
    );
    assert!(
        one_line(&e).contains("has shape [16, 3, 3, 15], expected [_, 3, 3, 16]"),
        "{e}"
    );
}

#[test]
fn the_kitti_pydnets_shared_upsampler_must_be_one_tensor() {
    // Every level's upsampler conv reads the same weights; one reading a copy is not the
    // network (whose levels share one upsampler) and is named.
    let mut g = parsed("pydnet_kitti.tflite");
    let ups: Vec<usize> = g
        .ops
        .iter()
        .filter(|o| o.kind == "CONV_2D" && g.tensors[o.inputs[1].unwrap()].shape[1] == 2)
        .map(|o| o.index)
        .collect();
    assert_eq!(ups.len(), 5, "one upsampler conv per level 6..2");
    let shared = g.ops[ups[0]].inputs[1].unwrap();
    assert!(ups.iter().all(|&i| g.ops[i].inputs[1] == Some(shared)));
    let mut copy = g.tensors[shared].clone();
    copy.name = "upsampler_copy".into();
    g.tensors.push(copy);
    g.ops[ups[2]].inputs[1] = Some(g.tensors.len() - 1);
    let e = models::from_tflite(&g).unwrap_err();
    assert!(
        one_line(&e).contains(
            "conv decoder.deconv.2 is applied more than once, but its weights 'upsampler_copy'"
        ),
        "{e}"
    );
    // As imported, the shared convs are one tensor each.
    let map =
        pydnet_kitti::ARCH.def().from_tflite.unwrap()(&parsed("pydnet_kitti.tflite")).unwrap();
    assert_eq!(map.len(), 76);
    assert_eq!(map["decoder.deconv.2.weight"].0, vec![8, 8, 2, 2]);
    assert_eq!(map["decoder.regressor.weight"].0, vec![1, 8, 3, 3]);
}

#[test]
fn an_unexpected_op_or_connection_is_named() {
    // A second consumer of PyDNet's input: an op the network does not have.
    let mut g = parsed("optimized_pydnet++.tflite");
    let input = g.inputs[0];
    let mut extra = g.ops.iter().find(|o| o.kind == "MUL").unwrap().clone();
    extra.index = g.ops.len();
    extra.inputs = vec![Some(input), Some(input)];
    let mut out = g.tensors[input].clone();
    out.name = "squared".into();
    g.tensors.push(out);
    extra.outputs = vec![g.tensors.len() - 1];
    g.ops.push(extra);
    let e = models::from_tflite(&g).unwrap_err();
    assert!(
        one_line(&e).contains(&format!("unexpected operator {} (MUL)", g.ops.len() - 1)),
        "{e}"
    );
    // FastDepth's first skip add reading conv3's output instead of conv5's.
    let mut g = parsed("fastdepth_quant.tflite");
    let adds: Vec<usize> = g
        .ops
        .iter()
        .filter(|o| o.kind == "ADD")
        .map(|o| o.index)
        .collect();
    let (first, second) = (adds[0], adds[1]);
    g.ops[first].inputs[1] = g.ops[second].inputs[1];
    let e = models::from_tflite(&g).unwrap_err();
    assert!(
        one_line(&e)
            .contains("after decode_conv2: expected its upsampled output plus the output of conv5"),
        "{e}"
    );
    // The KITTI PyDNet's level-5 concat taking the encoder's level 4 twice.
    let mut g = parsed("pydnet_kitti.tflite");
    let cat = g
        .ops
        .iter()
        .position(|o| o.kind == "CONCATENATION")
        .unwrap();
    g.ops[cat].inputs[1] = g.ops[cat].inputs[0];
    let e = models::from_tflite(&g).unwrap_err();
    assert!(
        one_line(&e).contains("before decoder.decoder4: expected the concat"),
        "{e}"
    );
}

#[test]
fn imported_tensors_are_exactly_dequantized() {
    // (q - zero_point) * scale in f32, checked on one int8 per-tensor weight of PyDNet v1 by
    // reading its raw bytes back through the parsed graph: every value is a multiple of one
    // scale, and the conv1a weights, stored as float32, pass through unchanged.
    let g = parsed("optimized_pydnet++.tflite");
    let find = |name: &str| g.tensors.iter().find(|t| t.name == name).unwrap();
    let t = find("PSD/encoder/conv2b/weights");
    assert_eq!(t.dtype, "INT8");
    let Some(tflite::Constant::Floats(v)) = &t.constant else {
        panic!("not dequantized")
    };
    let scale = v.iter().fold(0.0f32, |m, x| m.max(x.abs())) / 127.0;
    for &x in v {
        let q = (x / scale).round();
        assert!((-127.0..=127.0).contains(&q) && (q * scale - x).abs() <= 1e-6 * scale.max(1.0));
    }
    let imported = models::import_tflite(&weights_file("optimized_pydnet++.tflite")).unwrap();
    let (shape, conv1a) = &imported.tensors["encoder/conv1a/weights"];
    assert_eq!(shape, &vec![3, 3, 3, 16]);
    let Some(tflite::Constant::Floats(raw)) = &find("PSD/encoder/conv1a/weights").constant else {
        panic!()
    };
    // OHWI [16][3][3][3] -> HWIO [3][3][3][16].
    assert_eq!(conv1a[(4 * 3 + 2) * 16 + 7], raw[(7 * 9 + 4) * 3 + 2]);
    let bytes = weights::to_bytes(&imported.tensors, &imported.metadata, StoreDtype::F32).unwrap();
    WeightFile::from_bytes(&bytes, "x").unwrap();
}

#[test]
fn every_stored_form_is_dequantized_exactly() {
    // tests/data/tflite/tiny_dtypes.tflite (make_tiny.py): float16, int8 per channel along
    // dimension 1 with zero points, an int32 bias past 2^24 with a scale, and plain int32.
    let bytes = std::fs::read(data("tflite/tiny_dtypes.tflite")).unwrap();
    let g = tflite::Graph::parse(&bytes, "tiny_dtypes.tflite").unwrap();
    let constant = |name: &str| {
        g.tensors
            .iter()
            .find(|t| t.name == name)
            .unwrap()
            .constant
            .clone()
            .unwrap()
    };
    use tflite::Constant::{Floats, Ints};
    assert_eq!(
        constant("f16"),
        Floats(vec![1.0, -2.5, half::f16::from_f32(0.1).to_f32(), 65504.0])
    );
    // (q - zp) * scale per column: [[1, 2-1, 3+3], [-4, -5-1, 127+3]] * [0.5, 0.25, 2].
    assert_eq!(
        constant("int8_per_channel"),
        Floats(vec![0.5, 0.25, 12.0, -2.0, -1.5, 260.0])
    );
    // 16777217 is not an f32: (q - 0) as f32 rounds once to 16777216, then * 0.125.
    assert_eq!(constant("int32_bias"), Floats(vec![2097152.0, -0.875]));
    assert_eq!(constant("shape"), Ints(vec![1, 8, 8, 3]));
}

#[test]
fn tflite_files_claiming_huge_or_overflowing_tensors_fail_fast() {
    // tiny_conv.tflite with its weight tensor's shape rewritten by flatc: 3e12 floats in a
    // 1 KB file, and a shape whose product overflows. Both must fail from the sizes alone,
    // allocating nothing that large.
    for (file, needle) in [
        (
            "huge_tensor.tflite",
            "holds 432 bytes of data; its shape [100000, 100000, 100, 3] of FLOAT32 needs 12000000000000",
        ),
        ("overflow_shape.tflite", "has a shape whose size overflows"),
    ] {
        let t = std::time::Instant::now();
        let e = models::import_tflite(&data(&format!("tflite/{file}"))).unwrap_err();
        assert!(one_line(&e).contains(needle), "{file}: {e}");
        assert!(t.elapsed() < std::time::Duration::from_secs(1), "{file}");
    }
}

#[test]
fn f16_storage_stays_within_its_measured_error_on_the_trained_networks() {
    // --precision f16 stores activations, weights and biases in f16 and computes in f32.
    // Measured on lavapipe (this test's inputs): pydnet-v1 640x448 relative RMS 6.4e-4, max
    // 1.3e-3 of the output's maximum; FastDepth 224 on the authors' frame 5.2e-4 and 1.4e-3.
    // Bounds: about 2.5x those (f16 has 11 significant bits: 4.9e-4 relative per rounding).
    let Some(ctx) = common::gpu_with_f16() else {
        return;
    };
    let (shape, rgb) = npy::read_f32(&data("fastdepth_official/rgb.npy")).unwrap();
    let cases = [
        (
            common::load(pydnet_v1::ARCH, Size::new(640, 448)),
            u8_input("tflite/pydnet_v1_input_640x448_u8.npy"),
            (1.6e-3, 3.5e-3),
        ),
        (
            common::load(fastdepth::ARCH, Size::new(224, 224)),
            Tensor::new(shape[0], shape[1], shape[2], rgb),
            (1.3e-3, 3.5e-3),
        ),
    ];
    for (model, input, (rms_bound, max_bound)) in cases {
        let arch = model.config.arch;
        let f32_out = GpuGraph::new(ctx, &model.graph)
            .unwrap()
            .run(&input)
            .unwrap();
        let opts = wgdepth::gpu::GpuOptions {
            precision: wgdepth::gpu::Precision::F16,
            ..Default::default()
        };
        let f16_out = GpuGraph::with_options(ctx, &model.graph, opts)
            .unwrap()
            .run(&input)
            .unwrap();
        let rms = relative_rms(&f16_out, &f32_out);
        let (worst, at) = f16_out
            .data
            .iter()
            .zip(&f32_out.data)
            .map(|(a, b)| (a - b).abs())
            .enumerate()
            .fold((0.0f32, 0), |m, (i, d)| if d > m.0 { (d, i) } else { m });
        let max_rel = worst / max_abs(&f32_out);
        eprintln!("{arch} f16: relative RMS {rms:.2e}, max {max_rel:.2e} of the maximum");
        assert!(
            rms < rms_bound && (max_rel as f64) < max_bound,
            "{arch} f16 vs f32: relative RMS {rms:.3e} (bound {rms_bound:e}), worst element {at}: {} vs {} ({max_rel:.3e} of the maximum, bound {max_bound:e})",
            f16_out.data[at],
            f32_out.data[at]
        );
    }
}
