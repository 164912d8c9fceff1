//! TensorFlow checkpoints and DSNet from its authors' checkpoint. The checkpoint is
//! TensorFlow's own (`tests/data/tfckpt/dsnet_checkpoint.py`, `tf.compat.v1.train.Saver`):
//! its `.index` as written, its data shard rebuilt here byte for byte from the committed
//! skeleton (SHA-256 checked, and every tensor's CRC-32C from TensorFlow's index); the
//! references are TensorFlow's outputs, computed in float64.

mod common;

use std::path::{Path, PathBuf};

use wgdepth::Tensor;
use wgdepth::gpu::{GpuOptions, Workload};
use wgdepth::import::tf_checkpoint::{Bundle, Dtype};

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tfckpt");
const SHARD: &str = "omeganet.data-00000-of-00001";

/// The checkpoint as TensorFlow wrote it, in a fresh folder `name`: `omeganet.index` and its
/// data shard.
fn checkpoint(name: &str) -> PathBuf {
    let dir = common::tmp(name);
    std::fs::create_dir_all(&dir).unwrap();
    let d = Path::new(DIR);
    std::fs::copy(d.join("omeganet.index"), dir.join("omeganet.index")).unwrap();
    let data = common::unskeleton(&d.join("omeganet.data.skel"), &d.join("omeganet.data.json"));
    std::fs::write(dir.join(SHARD), data).unwrap();
    dir
}

/// TensorFlow's output (float64, stored as f32) and the input it was given, at `w`x`h`.
fn reference(w: usize, h: usize) -> (Tensor, Tensor) {
    let x = Tensor::new(h, w, 3, common::fill("input", h * w * 3, 0.5, 0.5));
    let (dims, want) =
        wgdepth::npy::read_f32(&Path::new(DIR).join(format!("dsnet_{w}x{h}.npy"))).unwrap();
    assert_eq!(dims, [1, h, w, 1]);
    (x, Tensor::new(h, w, 1, want))
}

fn load(weights: &Path, size: Option<wgdepth::Size>) -> wgdepth::models::LoadedModel {
    wgdepth::models::load(&wgdepth::models::LoadRequest {
        arch: Some(wgdepth::models::imported::DSNET),
        weights: Some(weights.to_path_buf()),
        size,
        ..Default::default()
    })
    .unwrap()
}

/// DSNet at `w`x`h` through `models::load` as `--model dsnet --weights DIR --size WxH` loads
/// it, against TensorFlow's exact (float64) result, whose own float32 run misses it by up to
/// 1.4e-5 (640x384) and 1.5e-5 (1024x320): within 3e-5 on the CPU and on the GPU as `run`
/// plans it; where `frames` is set, also as `bench` and `stream` plan it (Winograd layers).
fn matches_tensorflow((w, h): (usize, usize), frames: bool) {
    let dir = checkpoint(&format!("dsnet_{w}x{h}"));
    let loaded = load(&dir, Some(wgdepth::Size::new(w, h)));
    assert_eq!((loaded.config.size.w, loaded.config.size.h), (w, h));
    assert!(!loaded.metric);
    let (x, want) = reference(w, h);
    let cpu = loaded.graph.run_cpu(&x).unwrap();
    report(&format!("DSNet {w}x{h} on the CPU"), &cpu, &want, 3e-5);
    let Some(ctx) = common::gpu() else { return };
    let plans = [(Workload::OneImage, 3e-5), (Workload::Frames, 1e-4)];
    for (workload, atol) in &plans[..if frames { 2 } else { 1 }] {
        let opts = GpuOptions {
            workload: *workload,
            ..Default::default()
        };
        let got = wgdepth::gpu::GpuGraph::with_options(ctx, &loaded.graph, opts)
            .unwrap()
            .run(&x)
            .unwrap();
        let what = format!("DSNet {w}x{h} on the GPU, planned for {workload}");
        report(&what, &got, &want, *atol);
    }
}

/// `got` within `atol` of `want` element by element; the worst error is printed for the
/// record (docs/testing.md).
fn report(what: &str, got: &Tensor, want: &Tensor, atol: f32) {
    let worst = got
        .data
        .iter()
        .zip(&want.data)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    eprintln!("{what}: worst error {worst:.2e}");
    common::assert_close(what, got, want, 0.0, atol);
}

/// The seed's size.
#[test]
fn dsnet_640x384_matches_tensorflow() {
    matches_tensorflow((640, 384), true);
}

/// KITTI's wide size.
#[test]
fn dsnet_1024x320_matches_tensorflow() {
    matches_tensorflow((1024, 320), false);
}

/// The bundle holds what TensorFlow was given: DSNet's tensors with the semantic head, a pose-network weight and `global_step` (int64, read by name only); weights in
/// TensorFlow's HWIO order with the fill's values; a sliced or non-float tensor is an error
/// naming it.
#[test]
fn the_bundle_reads_what_tensorflow_wrote() {
    let dir = checkpoint("dsnet_bundle");
    let b = Bundle::read(&dir.join("omeganet")).unwrap();
    // 58 convs (10 pyramid, 20 estimator, 20 disparity head, 4 upsampler, 4 semantic), each
    // with its weights and a bias (the five disparity convs) or three batch-norm tensors;
    // then the two others.
    let convs = 58;
    let biased = 5;
    assert_eq!(
        b.variables.len(),
        convs * 2 + (convs - biased) * 2 + 2,
        "{:?}",
        b.variables.keys().collect::<Vec<_>>()
    );
    assert_eq!(b.variables["global_step"].dtype, Dtype::Other(9));
    let e = b.tensor("global_step").unwrap_err().to_string();
    assert!(
        e.contains("'global_step' has dtype TensorFlow DataType 9"),
        "{e}"
    );
    let key = "MultiViewNetwork/feature_extractor/img_pyramid/conv1a/Conv/weights";
    let (shape, w) = b.tensor(key).unwrap();
    assert_eq!(shape, [3, 3, 3, 16]);
    let scale = (6.0f32 / 27.0).sqrt();
    assert_eq!(w, common::fill(key, 9 * 3 * 16, scale, 0.0));
    let pose = "MultiViewNetwork/pose_net/conv1_a/Conv/weights";
    assert_eq!(b.variables[pose].shape, [3, 3, 9, 128]);
    let e = b.tensor("absent").unwrap_err().to_string();
    assert!(e.contains("missing tensor 'absent'"), "{e}");
}

/// Every kind of variable `tf.train.Saver` writes (`tests/data/tfckpt/fuzz_seeds.py`): f32,
/// f16 and f64 read as their values, scalars with an empty shape, int64 and string entries
/// by name only, and an index of several data blocks read whole and in order.
#[test]
fn every_dtype_reads_as_tensorflow_wrote_it() {
    let seed = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fuzz/corpus/tf_checkpoint/kinds.bin"
    ))
    .unwrap();
    let n = u32::from_le_bytes(seed[..4].try_into().unwrap()) as usize;
    let data = seed[4 + n..].to_vec();
    let b = Bundle::parse(&seed[4..4 + n], "kinds", |i, k| {
        assert_eq!((i, k), (0, 1));
        Ok(data.clone())
    })
    .unwrap();
    let t = |name: &str| b.tensor(name).unwrap();
    assert_eq!(t("w"), (vec![2, 3], vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]));
    assert_eq!(t("half"), (vec![4], vec![0.0, 1.0, 2.0, 3.0]));
    assert_eq!(t("double"), (vec![], vec![2.5]));
    assert_eq!(b.variables["step"].dtype, Dtype::Other(9));
    assert_eq!(b.variables["name"].dtype, Dtype::Other(7));
    for i in 0..200 {
        let name = format!("pad/{}/{i:03}", "x".repeat(40));
        assert_eq!(t(&name), (vec![], vec![i as f32]), "{name}");
    }
    assert_eq!(b.variables.len(), 205);
}

/// The checkpoint given as its prefix, its `.index`, its data shard, its folder, a `.zip` of
/// it (from its path and as bytes, as the browser gives it) loads the same graph; `run
/// --model dsnet` of the `.zip` writes the graph's output for the same input and names the
/// network; without `--weights` one line says where the checkpoint comes from.
#[test]
fn run_reads_the_checkpoint_as_its_files_and_zip() {
    use std::io::Write;
    let dir = checkpoint("dsnet_forms");
    let zip = common::tmp("dsnet_forms.zip");
    let mut z = zip::ZipWriter::new(std::fs::File::create(&zip).unwrap());
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .compression_level(Some(1));
    for name in ["omeganet.index", SHARD] {
        z.start_file(format!("omeganet/{name}"), opts).unwrap();
        z.write_all(&std::fs::read(dir.join(name)).unwrap())
            .unwrap();
    }
    z.finish().unwrap();
    let size = Some(wgdepth::Size::new(128, 64));
    let graph = load(&dir, size).graph;
    for form in [
        dir.join("omeganet"),
        dir.join("omeganet.index"),
        dir.join(SHARD),
        zip.clone(),
    ] {
        assert!(load(&form, size).graph == graph, "{}", form.display());
    }
    let req = wgdepth::models::LoadRequest {
        arch: Some(wgdepth::models::imported::DSNET),
        size,
        ..Default::default()
    };
    let bytes = std::fs::read(&zip).unwrap();
    let from_bytes = wgdepth::models::load_bytes(&bytes, "omeganet.zip", &req).unwrap();
    assert!(from_bytes.graph == graph);
    let x = Tensor::new(64, 128, 3, common::fill("input", 64 * 128 * 3, 0.5, 0.5));
    let want = graph.run_cpu(&x).unwrap();
    let input = common::tmp("dsnet_input.npy");
    std::fs::write(&input, wgdepth::npy::to_bytes(&[x.h, x.w, x.c], &x.data)).unwrap();
    let raw = common::tmp("dsnet_raw.npy");
    let (w, i, r) = (
        zip.display().to_string(),
        input.display().to_string(),
        raw.display().to_string(),
    );
    let args = [
        "run",
        "--model",
        "dsnet",
        "--weights",
        &w,
        "--size",
        "128x64",
        "--input",
        &i,
        "--raw",
        &r,
    ];
    let (code, stdout, stderr) = common::wgdepth_on_any(&args);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("dsnet") && stdout.contains("at 128x64"),
        "{stdout}"
    );
    let (dims, got) = wgdepth::npy::read_f32(&raw).unwrap();
    assert_eq!(dims, [64, 128]);
    let got = Tensor::new(64, 128, 1, got);
    common::assert_close("run --weights the .zip", &got, &want, 1e-4, 1e-5);
    let bare = [
        "run", "--model", "dsnet", "--input", "x.png", "--raw", "x.npy",
    ];
    let (code, _, stderr) = common::wgdepth(&bare);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("dsnet is not bundled: bring the official Omega-Net TensorFlow checkpoint"),
        "{stderr}"
    );
}

/// `export` writes DSNet's graph as an ONNX file holding the nodes and constants read from the
/// checkpoint, with free height and width; run as a plain ONNX graph it lowers to the same
/// kernels as `--model dsnet`, whose identity normalisation (mean 0, std 1) is no kernel
/// (onnxruntime runs the file within 1.5e-5 of TensorFlow: `dsnet_onnxruntime.py`).
#[test]
fn export_writes_the_graph_read_from_the_checkpoint() {
    let dir = checkpoint("dsnet_export");
    let out = common::tmp("dsnet_export.onnx");
    let (d, o) = (dir.display().to_string(), out.display().to_string());
    let args = [
        "export",
        "--model",
        "dsnet",
        "--weights",
        &d,
        "--output",
        &o,
    ];
    let (code, stdout, stderr) = common::wgdepth(&args);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("input 'image' [1, 3, height, width] (the photo as RGB in 0..1, less mean [0, 0, 0], over std [1, 1, 1])"),
        "{stdout}"
    );
    let want = wgdepth::models::dsnet::graph(&Bundle::read(&dir).unwrap()).unwrap();
    let back = wgdepth::import::onnx::OnnxModel::read(&out).unwrap();
    assert_eq!(back.nodes, want.nodes);
    assert_eq!(back.initializers, want.initializers);
    assert_eq!((&back.inputs, &back.outputs), (&want.inputs, &want.outputs));
    let size = Some(wgdepth::Size::new(128, 64));
    let as_graph = wgdepth::models::load(&wgdepth::models::LoadRequest {
        weights: Some(out.clone()),
        size,
        ..Default::default()
    })
    .unwrap();
    let (got, want) = (as_graph.graph, load(&dir, size).graph);
    let names = |g: &wgdepth::graph::Graph| -> Vec<String> {
        g.nodes.iter().map(|n| n.name.clone()).collect()
    };
    assert_eq!(names(&got), names(&want));
    assert!(got == want, "the same kernels with other parameters");
}

/// `bokeh` on the checkpoint writes the photo's size.
#[test]
fn bokeh_takes_the_checkpoint() {
    let dir = checkpoint("dsnet_bokeh");
    let photo = "data/images/street.png";
    let out = common::tmp("dsnet_bokeh.png");
    let (d, o) = (dir.display().to_string(), out.display().to_string());
    let args = [
        "bokeh",
        "--size",
        "320x96",
        "--model",
        "dsnet",
        "--weights",
        &d,
        "--input",
        photo,
        "--output",
        &o,
    ];
    let (code, _, stderr) = common::wgdepth_on_any(&args);
    assert_eq!(code, 0, "{stderr}");
    let (pw, ph) =
        image::image_dimensions(Path::new(env!("CARGO_MANIFEST_DIR")).join(photo)).unwrap();
    assert_eq!(image::image_dimensions(&out).unwrap(), (pw, ph));
}

/// Broken files are one line naming the file, the tensor or the block and what is wrong,
/// before anything runs.
#[test]
fn bad_checkpoints_are_refused_by_name() {
    let dir = checkpoint("dsnet_bad");
    let index = std::fs::read(dir.join("omeganet.index")).unwrap();
    let data = std::fs::read(dir.join(SHARD)).unwrap();
    let parse = |index: &[u8], data: &[u8]| {
        let data = data.to_vec();
        Bundle::parse(index, "ck", move |_, _| Ok(data.clone()))
    };
    // A flipped bit in a weight: its CRC, by the tensor's name.
    let b = parse(&index, &data).unwrap();
    let key =
        "MultiViewNetwork/monocular_depthnet/L3/estimator/build_estimator/disp-4/Conv/weights";
    let mut bad = data.clone();
    let at = common::hole_offset(&Path::new(DIR).join("omeganet.data.json"), key);
    bad[at + 5] ^= 1;
    let e = parse(&index, &bad)
        .unwrap()
        .tensor(key)
        .unwrap_err()
        .to_string();
    assert!(e.contains(key) && e.contains("fail their CRC-32C"), "{e}");
    assert!(b.tensor(key).is_ok());
    // A flipped byte in the index: its block's CRC.
    let mut bad = index.clone();
    bad[100] ^= 1;
    let e = parse(&bad, &data).unwrap_err().to_string();
    assert!(
        e.starts_with("weights file 'ck.index' is not a valid TensorFlow checkpoint")
            && e.contains("CRC-32C mismatch"),
        "{e}"
    );
    for cut in [0, 47, index.len() / 2, index.len() - 1] {
        let e = parse(&index[..cut], &data).unwrap_err().to_string();
        assert!(e.contains("ck.index"), "{cut}: {e}");
    }
    // A shard shorter than the tensors it holds.
    let e = parse(&index, &data[..data.len() / 2])
        .unwrap_err()
        .to_string();
    assert!(e.contains("lie past the end of shard 0"), "{e}");
    // No data shard beside the index.
    std::fs::remove_file(dir.join(SHARD)).unwrap();
    let e = Bundle::read(&dir).unwrap_err().to_string();
    assert!(e.contains(SHARD), "{e}");
    // Not a checkpoint at all; a folder of none, of two.
    let e = Bundle::read(Path::new("nowhere/model"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("nowhere/model.index does not exist"), "{e}");
    std::fs::copy(dir.join("omeganet.index"), dir.join("other.index")).unwrap();
    let e = Bundle::read(&dir).unwrap_err().to_string();
    assert!(e.contains("holds 2 TensorFlow checkpoints"), "{e}");
    // A checkpoint without DSNet (the one-variable fuzz seed).
    let seed = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fuzz/corpus/tf_checkpoint/one.bin"
    ))
    .unwrap();
    let n = u32::from_le_bytes(seed[..4].try_into().unwrap()) as usize;
    let b = parse(&seed[4..4 + n], &seed[4 + n..]).unwrap();
    let e = wgdepth::models::dsnet::graph(&b).unwrap_err().to_string();
    assert!(e.contains("no DSNet in it"), "{e}");
}
