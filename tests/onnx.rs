//! ONNX import against onnxruntime: `tests/data/onnx/tiny.onnx` (made by `make.py` there, with
//! the reference output onnxruntime computed) lowered and run on the GPU and the CPU
//! reference; its external-data twin; and the files wgdepth must refuse with one line.

mod common;

use std::path::Path;

use prost::Message;
use wgdepth::Tensor;
use wgdepth::import::onnx::{OnnxModel, lower, proto};
use wgdepth::npy;

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/onnx");

fn read(name: &str) -> OnnxModel {
    OnnxModel::read(&Path::new(DIR).join(name)).unwrap()
}

/// NCHW (batch 1), or a squeezed [1, H, W] -> the engine's HWC.
fn hwc(dims: &[usize], v: &[f32]) -> Tensor {
    match dims[..] {
        [1, c, h, w] => Tensor::from_nchw(c, h, w, v),
        [1, h, w] => Tensor::from_nchw(1, h, w, v),
        _ => panic!("not NCHW: {dims:?}"),
    }
}

fn input_and_reference() -> (Tensor, Tensor) {
    pair("tiny")
}

/// `NAME_input.npy` and onnxruntime's `NAME_output.npy`, as HWC tensors.
fn pair(name: &str) -> (Tensor, Tensor) {
    let (xd, xv) = npy::read_f32(&Path::new(DIR).join(format!("{name}_input.npy"))).unwrap();
    let (yd, yv) = npy::read_f32(&Path::new(DIR).join(format!("{name}_output.npy"))).unwrap();
    (hwc(&xd, &xv), hwc(&yd, &yv))
}

/// `NAME.onnx` lowered into `kernels` kernels, within 1e-4 (relative and absolute) of
/// onnxruntime on the CPU reference and the GPU.
fn matches_onnxruntime(name: &str, kernels: usize) {
    matches_onnxruntime_within(name, kernels, 1e-4);
}

/// As [`matches_onnxruntime`], the absolute tolerance `atol` instead.
fn matches_onnxruntime_within(name: &str, kernels: usize, atol: f32) {
    let model = read(&format!("{name}.onnx"));
    let (x, want) = pair(name);
    let l = lower::lower(&model, Some(wgdepth::Size { w: x.w, h: x.h })).unwrap();
    let names: Vec<&String> = l.graph.nodes.iter().map(|n| &n.name).collect();
    assert_eq!(l.graph.nodes.len(), kernels, "{names:?}");
    let cpu = l.graph.run_cpu(&x).unwrap();
    common::assert_close(
        &format!("{name}.onnx on the CPU against onnxruntime"),
        &cpu,
        &want,
        1e-4,
        atol,
    );
    let Some(ctx) = common::gpu() else { return };
    let got = wgdepth::gpu::GpuGraph::new(ctx, &l.graph)
        .unwrap()
        .run(&x)
        .unwrap();
    common::assert_close(
        &format!("{name}.onnx on the GPU against onnxruntime"),
        &got,
        &want,
        1e-4,
        atol,
    );
}

/// BatchNormalization, Relu, LeakyRelu, Clip and Sigmoid fused into their convs; the shape
/// arithmetic folded; the Mul after a Sigmoid a 1x1 depthwise; the Add a resize-add; the
/// concat read in place: 23 nodes, 10 kernels.
#[test]
fn tiny_graph_matches_onnxruntime() {
    matches_onnxruntime("tiny", 10);
}

/// ELU, Tanh, HardSwish, HardSigmoid and the scalar PRelu fused; the Pad taken by conv1; the
/// Softplus after the resize and the Add after it 1x1 depthwise kernels: 14 nodes, 8 kernels.
#[test]
fn activations_and_pads_match_onnxruntime() {
    matches_onnxruntime("acts", 8);
}

/// A conv read directly and, through an Identity, by a Relu: the Relu is a kernel of its own
/// (fused into the conv it would change the direct reader's input): conv, relu, add.
#[test]
fn a_value_read_twice_is_not_fused_into() {
    matches_onnxruntime("alias", 3);
}

/// MiDaS small's architecture at 1/16 of its channels (the EfficientNet-Lite3 encoder with
/// TF SAME pads written as Pad nodes, ReLU6 as Clip, depthwise 3x3 and 5x5 convs at strides 1
/// and 2 on 1- to 24-channel maps; the decoder's residual conv units, align-corners x2
/// resizes, the head's half-pixel x2 and the output Squeeze): 271 nodes, 136 kernels; `exec`
/// writes the squeezed [1, H, W] the file declares. Its outputs reach 111 and f32 rounding
/// grows through the 24 blocks (onnxruntime and the CPU reference differ by 3e-7 of the peak
/// after the stem, 1.2e-5 at the output, stage by stage), so the absolute tolerance is 2e-3
/// (2e-5 of the peak) beside the relative 1e-4.
#[test]
fn midas_small_architecture_matches_onnxruntime() {
    matches_onnxruntime_within("midas_small_1_16", 136, 2e-3);
    let out = common::tmp("midas_y.npy");
    let o = out.display().to_string();
    let (code, stdout, stderr) = common::wgdepth_on_any(&[
        "exec",
        "tests/data/onnx/midas_small_1_16.onnx",
        "--input",
        "tests/data/onnx/midas_small_1_16_input.npy",
        "--output",
        &o,
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("wrote depth [1, 64, 96]"), "{stdout}");
    assert_eq!(npy::read_f32(&out).unwrap().0, vec![1, 64, 96]);
    let (code, stdout, _) = common::wgdepth(&["info", "tests/data/onnx/midas_small_1_16.onnx"]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("at 96x64: 136 kernels, 5.706 MMAC, output [1, 64, 96]"),
        "{stdout}"
    );
}

/// PRelu with a slope per channel between two convs: conv, the four exact kernels of
/// `prelu_per_channel` (relu, x - relu, times the slopes, the sum), conv.
#[test]
fn prelu_per_channel_matches_onnxruntime() {
    matches_onnxruntime("prelu", 6);
}

/// MonoDepth2's `disp_to_depth` tail: the Sigmoid fused into the conv, Mul and Add one 1x1
/// affine, the Reciprocal its epilogue: 5 nodes, 2 kernels.
#[test]
fn reciprocal_matches_onnxruntime() {
    matches_onnxruntime("reciprocal", 2);
}

/// A squeeze-and-excitation gate (its Mul broadcasting one pixel), Sub and Div of two computed
/// tensors, a constant minus a tensor and ONNX's default nearest resize on tap tables: 16 nodes,
/// 13 kernels. The branch conv is read by the Sub before its Sigmoid, so the Sigmoid is not
/// fused into it (an emitted reader would see the fused values).
#[test]
fn gates_and_arithmetic_of_two_tensors_match_onnxruntime() {
    matches_onnxruntime("gates", 13);
}

/// A one-channel mask broadcast over a map's 6 channels, on either side of Mul, Add and Sub
/// (`make.py`'s `spatial`): 7 kernels, each arithmetic one.
#[test]
fn arithmetic_broadcast_over_channels_matches_onnxruntime() {
    matches_onnxruntime("spatial", 7);
}

/// ONNX's wrap pad (opset 19), more columns than the map has (round twice): 3 kernels.
#[test]
fn wrap_pad_matches_onnxruntime() {
    matches_onnxruntime("wrap", 3);
}

/// MonoDepth2's architecture at 1/16 of its channels (a ResNet18 encoder with its max pool and
/// residual adds, the decoder's reflection pads, ELUs, nearest x2 resizes and skip concats, the
/// sigmoid head; 1-channel convs at the top): 110 nodes, 54 kernels (each reflect pad mirrored by
/// the conv after it, which reads its skip concat in place).
#[test]
fn monodepth2_architecture_matches_onnxruntime() {
    matches_onnxruntime("monodepth2_1_16", 54);
}

/// `NAME_graph.onnx` with each initializer whose `doc_string` reads `wgdepth-fill scale=S
/// offset=O` given its fill inline (the file names external data that is never written).
fn filled(name: &str) -> OnnxModel {
    let m = filled_proto(name);
    OnnxModel::parse(&m.encode_to_vec(), &format!("{name}_graph.onnx"), None).unwrap()
}

/// As [`filled`], the protobuf (to write as a whole file).
fn filled_proto(name: &str) -> proto::ModelProto {
    use proto::tensor_proto::DataLocation;
    let file = format!("{name}_graph.onnx");
    let bytes = std::fs::read(Path::new(DIR).join(&file)).unwrap();
    let mut m = proto::ModelProto::decode(bytes.as_slice()).unwrap();
    let mut count = 0;
    for t in &mut m.graph.as_mut().unwrap().initializer {
        let doc = t.doc_string.clone().unwrap_or_default();
        let Some(spec) = doc.strip_prefix("wgdepth-fill ") else {
            continue;
        };
        let field = |key: &str| -> f32 {
            let v = spec.split(' ').find_map(|kv| kv.strip_prefix(key)).unwrap();
            v.parse().unwrap()
        };
        let n = t.dims.iter().product::<i64>() as usize;
        let name = t.name.clone().unwrap_or_default();
        let values = common::fill(&name, n, field("scale="), field("offset="));
        t.raw_data = Some(values.iter().flat_map(|v| v.to_le_bytes()).collect());
        t.external_data.clear();
        t.set_data_location(DataLocation::Default);
        count += 1;
    }
    assert!(count > 20, "{file}: only {count} filled initializers");
    m
}

/// A real `torch.onnx` export (`NAME_graph.onnx`, filled) lowered into `kernels` kernels and
/// within `atol` (and 1e-4 relative) of onnxruntime on the CPU reference and the GPU.
fn export_matches_onnxruntime(name: &str, kernels: usize, atol: f32) {
    let model = filled(name);
    let (x, want) = pair(name);
    let l = lower::lower(&model, Some(wgdepth::Size { w: x.w, h: x.h })).unwrap();
    let names: Vec<&String> = l.graph.nodes.iter().map(|n| &n.name).collect();
    assert_eq!(l.graph.nodes.len(), kernels, "{name}: {names:?}");
    let cpu = l.graph.run_cpu(&x).unwrap();
    let what = format!("{name}_graph.onnx (filled)");
    common::assert_close(&format!("{what} on the CPU"), &cpu, &want, 1e-4, atol);
    let Some(ctx) = common::gpu() else { return };
    let got = wgdepth::gpu::GpuGraph::new(ctx, &l.graph)
        .unwrap()
        .run(&x)
        .unwrap();
    common::assert_close(&format!("{what} on the GPU"), &got, &want, 1e-4, atol);
}

/// MonoDepth2 at full width as PyTorch's TorchScript exporter writes it (opset 17, 279 nodes:
/// each reflection pad's pads computed by ConstantOfShape, Concat, Reshape, Slice, Transpose
/// and Cast; BatchNormalization folded into the convs; Identity nodes): 54 kernels, as the
/// hand-made 1/16 file. Its disparities lie in [0, 1] and the worst element
/// differs from onnxruntime by 2.6e-5, so 1e-4 absolute and relative.
#[test]
fn monodepth2_torchscript_export_matches_onnxruntime() {
    export_matches_onnxruntime("monodepth2_torchscript", 54, 1e-4);
}

/// MonoDepth2 as the dynamo exporter writes it (opset 18, 90 nodes, static pads, `node_*`
/// names): the same 54 kernels; worst element 1.9e-5 from onnxruntime.
#[test]
fn monodepth2_dynamo_export_matches_onnxruntime() {
    export_matches_onnxruntime("monodepth2_dynamo", 54, 1e-4);
}

/// MiDaS small at full width through the TorchScript exporter: timm's exportable
/// EfficientNet-Lite3 computes each TF SAME pad from the input's shape (Shape, Gather, Ceil,
/// Sub, Mul, Clip at 0, ConstantOfShape, Concat, Reshape, Slice, Transpose, Cast, then a Pad
/// a conv takes): 136 kernels, as the 1/16 file. Outputs reach 38.8 (std 4.9); the worst
/// element is 6.7e-4 from onnxruntime (1.7e-5 of the peak), where onnxruntime with its graph
/// optimisations off is 4.8e-4 from itself on: f32 summation order. So 2e-3 absolute, as for
/// the 1/16 file.
#[test]
fn midas_small_torchscript_export_matches_onnxruntime() {
    export_matches_onnxruntime("midas_small_torchscript", 136, 2e-3);
}

/// MiDaS small through the dynamo exporter (static pads, opset 18): 136 kernels; outputs
/// reach 143 and the worst element is 5.4e-4 from onnxruntime.
#[test]
fn midas_small_dynamo_export_matches_onnxruntime() {
    export_matches_onnxruntime("midas_small_dynamo", 136, 2e-3);
}

/// `--model midas-small --weights FILE` runs a MiDaS small graph as its authors preprocess
/// it: the ImageNet mean and std per channel in front. The reference: the same graph lowered
/// bare (it matches onnxruntime, above) on the input normalised here by hand. The
/// normalisation is a 1x1 depthwise (`x * (1/std) - mean/std`), rounded apart from `(x -
/// mean) / std`, and MiDaS amplifies it, so the export's 2e-3.
#[test]
fn midas_small_by_name_normalises_as_its_authors_do() {
    let name = "midas_small_dynamo";
    let file = common::tmp("midas_small.onnx");
    std::fs::write(&file, filled_proto(name).encode_to_vec()).unwrap();
    let (x, _) = pair(name);
    let input = common::tmp("midas_small_input.npy");
    std::fs::write(&input, npy::to_bytes(&[x.h, x.w, x.c], &x.data)).unwrap();
    let raw = common::tmp("midas_small_raw.npy");
    let (f, i, r) = (file.display(), input.display(), raw.display());
    let (f, i, r) = (f.to_string(), i.to_string(), r.to_string());
    let args = [
        "run",
        "--model",
        "midas-small",
        "--weights",
        &f,
        "--input",
        &i,
        "--raw",
        &r,
    ];
    let (code, stdout, stderr) = common::wgdepth_on_any(&args);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("midas-small"), "{stdout}");
    let (mean, std) = ([0.485, 0.456, 0.406], [0.229, 0.224, 0.225]);
    let normalised: Vec<f32> = (x.data.iter().enumerate())
        .map(|(k, v)| (v - mean[k % 3]) / std[k % 3])
        .collect();
    let x = Tensor::new(x.h, x.w, x.c, normalised);
    let l = lower::lower(&filled(name), Some(wgdepth::Size { w: x.w, h: x.h })).unwrap();
    let want = l.graph.run_cpu(&x).unwrap();
    let (dims, got) = npy::read_f32(&raw).unwrap();
    let got = Tensor::new(dims[0], dims[1], 1, got);
    common::assert_close("run --model midas-small", &got, &want, 1e-4, 2e-3);
    // The browser's path, the file as bytes: the same graph as from its path.
    let req = wgdepth::models::LoadRequest {
        arch: Some(wgdepth::models::imported::MIDAS_SMALL),
        ..Default::default()
    };
    let from_path = wgdepth::models::load(&wgdepth::models::LoadRequest {
        weights: Some(file.clone()),
        ..req.clone()
    })
    .unwrap();
    let bytes = std::fs::read(&file).unwrap();
    let from_bytes = wgdepth::models::load_bytes(&bytes, "midas_small.onnx", &req).unwrap();
    let raw_x = Tensor::new(x.h, x.w, 3, pair(name).0.data);
    assert_eq!(
        from_bytes.graph.run_cpu(&raw_x).unwrap().data,
        from_path.graph.run_cpu(&raw_x).unwrap().data
    );
    // Not bundled: the error says where the official file comes from; sizes are MiDaS's.
    let bare = ["run", "--model", "midas-small", "--input", &i, "--raw", &r];
    let (code, _, stderr) = common::wgdepth(&bare);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("bring the official midas_v21_small_256.onnx"),
        "{stderr}"
    );
    let mut odd = args.to_vec();
    odd.extend(["--size", "100x96"]);
    let (code, _, stderr) = common::wgdepth(&odd);
    assert_eq!(code, 2);
    assert!(stderr.contains("multiples of 32"), "{stderr}");
}

/// A MiDaS small file whose input size is free runs a photo as MiDaS's `run.py` prepares it:
/// fitted to 256x256 in multiples of 32 (640x320 -> 256x128); `--size` still decides, and a
/// file of fixed size keeps its own.
#[test]
fn midas_small_of_free_size_fits_the_photo_in_256() {
    let mut m = proto::ModelProto::decode(
        std::fs::read(Path::new(DIR).join("midas_small_1_16.onnx"))
            .unwrap()
            .as_slice(),
    )
    .unwrap();
    let graph = m.graph.as_mut().unwrap();
    let shape = graph.input[0]
        .r#type
        .as_mut()
        .and_then(|t| match t.value.as_mut() {
            Some(proto::type_proto::Value::TensorType(t)) => t.shape.as_mut(),
            _ => None,
        })
        .unwrap();
    for (d, name) in shape.dim[2..].iter_mut().zip(["height", "width"]) {
        d.value = Some(proto::tensor_shape_proto::dimension::Value::DimParam(
            name.into(),
        ));
    }
    let free = common::tmp("midas_small_free.onnx");
    std::fs::write(&free, m.encode_to_vec()).unwrap();
    let raw = common::tmp("midas_small_free.npy");
    let (f, r) = (free.display().to_string(), raw.display().to_string());
    let run = |extra: &[&str]| {
        let mut args = vec![
            "run",
            "--model",
            "midas-small",
            "--weights",
            &f,
            "--input",
            "data/images/table.png",
            "--raw",
            &r,
        ];
        args.extend(extra);
        let (code, stdout, stderr) = common::wgdepth_on_any(&args);
        assert_eq!(code, 0, "{stderr}");
        (stdout, npy::read_f32(&raw).unwrap().0)
    };
    let (stdout, dims) = run(&[]);
    assert_eq!(dims, [128, 256], "{stdout}");
    assert!(stdout.contains("at 256x128"), "{stdout}");
    assert_eq!(run(&["--size", "320x160"]).1, [160, 320]);
    let fixed = Path::new(DIR)
        .join("midas_small_1_16.onnx")
        .display()
        .to_string();
    let args = [
        "run",
        "--model",
        "midas-small",
        "--weights",
        &fixed,
        "--input",
        "data/images/table.png",
        "--raw",
        &r,
    ];
    let (code, _, stderr) = common::wgdepth_on_any(&args);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(npy::read_f32(&raw).unwrap().0, [64, 96]);
}

/// The same weights as external data give the same graph, to the bit.
/// GlobalAveragePool over a 512x160 map (DSNet's `prepare_disp`, 81,920 pixels, more than
/// the 65,535 iterations llvmpipe lets one loop run) is the mean of every pixel on the GPU
/// and the CPU: within 1e-6 of the float64 mean per channel (one loop on lavapipe averaged
/// the first 128 rows, 5e-4 off); one pooling window that large is refused on the GPU.
#[test]
fn a_global_average_over_a_large_map_is_every_pixels_mean() {
    use wgdepth::import::onnx::build::node;
    use wgdepth::import::onnx::{Dim, Port};
    let port = |name: &str, dims: Vec<Dim>| Port {
        name: name.into(),
        elem: "FLOAT".into(),
        dims,
    };
    let (c, h, w) = (2, 160, 512);
    let model = OnnxModel {
        file: "gap".into(),
        opset: 17,
        nodes: vec![node("gap", "GlobalAveragePool", &["x"], "y", vec![])],
        initializers: Default::default(),
        inputs: vec![port(
            "x",
            vec![Dim::Fixed(1), Dim::Fixed(c), Dim::Fixed(h), Dim::Fixed(w)],
        )],
        outputs: vec![port(
            "y",
            vec![Dim::Fixed(1), Dim::Fixed(c), Dim::Fixed(1), Dim::Fixed(1)],
        )],
        producer: String::new(),
    };
    let l = lower::lower(&model, None).unwrap();
    let x = Tensor::new(h, w, c, common::fill("gap", h * w * c, 5.0, 25.0));
    let exact: Vec<f64> = (0..c)
        .map(|ch| {
            x.data
                .iter()
                .skip(ch)
                .step_by(c)
                .map(|&v| v as f64)
                .sum::<f64>()
                / (h * w) as f64
        })
        .collect();
    let mut runs = vec![("CPU", l.graph.run_cpu(&x).unwrap())];
    if let Some(ctx) = common::gpu() {
        let gpu = wgdepth::gpu::GpuGraph::new(ctx, &l.graph).unwrap();
        runs.push(("GPU", gpu.run(&x).unwrap()));
        // One pooling window of all 81,920 taps is refused on the GPU, never run short.
        let mut one = wgdepth::graph::Graph::new(wgdepth::Shape { h, w, c });
        let pool = wgdepth::ops::Pool {
            kind: wgdepth::ops::PoolKind::Average,
            kernel: (h, w),
            stride: (1, 1),
            dilation: (1, 1),
            pads: [0; 4],
            ceil: false,
            count_include_pad: false,
        };
        one.add("whole", pool, &[0]).unwrap();
        let e = wgdepth::gpu::GpuGraph::new(ctx, &one)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("whole") && e.contains("at most 65535 taps"),
            "{e}"
        );
    }
    for (what, got) in runs {
        for (ch, &want) in exact.iter().enumerate() {
            let err = (got.data[ch] as f64 - want).abs() / want;
            assert!(
                err < 1e-6,
                "{what} channel {ch}: {} against {want} ({err:.1e})",
                got.data[ch]
            );
        }
    }
}

#[test]
fn external_data_reads_as_inline() {
    let (a, b) = (read("tiny.onnx"), read("tiny_external.onnx"));
    assert!(a.initializers.len() > 10);
    assert_eq!(a.initializers, b.initializers);
}

fn error(name: &str) -> String {
    let model = match OnnxModel::read(&Path::new(DIR).join(name)) {
        Ok(m) => m,
        Err(e) => return e.to_string(),
    };
    lower::lower(&model, Some(wgdepth::Size { w: 31, h: 23 }))
        .unwrap_err()
        .to_string()
}

#[test]
fn unsupported_ops_are_named_with_their_node() {
    let e = error("bad_softmax.onnx");
    assert!(
        e.contains("node 'extra' (Softmax): op Softmax is not supported yet"),
        "{e}"
    );
}

#[test]
fn external_data_outside_the_models_folder_is_refused() {
    let e = error("bad_escape.onnx");
    assert!(
        e.contains("must be a relative path inside the model's folder"),
        "{e}"
    );
    assert!(e.contains("bad_escape.onnx"), "{e}");
}

/// Truncations of a valid file, an old opset and a forged tensor size: each an error, none a
/// panic.
#[test]
fn corrupt_files_are_errors() {
    let bytes = std::fs::read(Path::new(DIR).join("tiny.onnx")).unwrap();
    for cut in [1, 7, 100, bytes.len() / 2, bytes.len() - 3] {
        if let Ok(m) = OnnxModel::parse(&bytes[..cut], "cut.onnx", None) {
            // A cut at a field boundary can leave a valid protobuf: it must then fail to lower.
            assert!(
                lower::lower(&m, Some(wgdepth::Size { w: 31, h: 23 })).is_err(),
                "cut at {cut}"
            );
        }
    }
    let mut m = proto::ModelProto::decode(bytes.as_slice()).unwrap();
    m.opset_import[0].version = Some(9);
    let e = OnnxModel::parse(&m.encode_to_vec(), "old.onnx", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("opset 9 is not supported"), "{e}");
    let mut m = proto::ModelProto::decode(bytes.as_slice()).unwrap();
    let g = m.graph.as_mut().unwrap();
    g.initializer[0].dims = vec![1 << 20, 1 << 20, 64];
    let e = OnnxModel::parse(&m.encode_to_vec(), "huge.onnx", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("has more than"), "{e}");
    let mut m = proto::ModelProto::decode(bytes.as_slice()).unwrap();
    let g = m.graph.as_mut().unwrap();
    g.initializer[0].dims = vec![6, 3, 3, 4];
    let e = OnnxModel::parse(&m.encode_to_vec(), "short.onnx", None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("tensor 'c1.w'") && e.contains("needs 864 bytes of data, it has 648"),
        "{e}"
    );
}

/// `exec` writes NCHW, `info` counts ops, and a wrong input name is one line and exit 2.
#[test]
fn exec_and_info_on_the_command_line() {
    let out = common::tmp("onnx_y.npy");
    let o = format!("y={}", out.display());
    let (code, stdout, stderr) = common::wgdepth_on_any(&[
        "exec",
        "tests/data/onnx/tiny.onnx",
        "--input",
        "x=tests/data/onnx/tiny_input.npy",
        "--output",
        &o,
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("wrote y [1, 2, 90, 122]"), "{stdout}");
    let (dims, got) = npy::read_f32(&out).unwrap();
    let (_, want) = input_and_reference();
    assert_eq!(dims, vec![1, 2, 90, 122]);
    common::assert_close("exec's output", &hwc(&dims, &got), &want, 1e-4, 1e-4);

    let (code, stdout, _) =
        common::wgdepth(&["info", "tests/data/onnx/tiny.onnx", "--size", "31x23"]);
    assert_eq!(code, 0);
    assert!(stdout.contains("nodes        23 (Conv 5,"), "{stdout}");
    assert!(stdout.contains("at 31x23: 10 kernels, "), "{stdout}");

    let (code, _, stderr) = common::wgdepth(&[
        "exec",
        "tests/data/onnx/tiny.onnx",
        "--input",
        "image=tests/data/onnx/tiny_input.npy",
        "--cpu",
    ]);
    assert_eq!(code, 2);
    assert_eq!(
        stderr.trim(),
        "error: the graph has no input 'image'; its input is 'x'"
    );
    let (code, _, stderr) = common::wgdepth(&[
        "exec",
        "tests/data/onnx/acts.onnx",
        "--input",
        "tests/data/onnx/tiny_input.npy",
        "--cpu",
    ]);
    assert_eq!(code, 1);
    assert_eq!(
        stderr.trim(),
        "error: input 'tests/data/onnx/tiny_input.npy' has shape [1, 3, 23, 31] but the model's input 'x' is [1, 3, 17, 21]"
    );
    let (code, _, stderr) = common::wgdepth(&[
        "info",
        "tests/data/onnx/bad_softmax.onnx",
        "--size",
        "31x23",
    ]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("error: ") && stderr.contains("(Softmax)"),
        "{stderr}"
    );
}

const CONFORMANCE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/onnx/conformance");

/// ONNX's own node tests in scope (`conformance/make.py`): each listed in `passing.txt` lowers
/// and matches ONNX's expected output within its backend tests' rtol 1e-3 (atol 1e-6) on the
/// CPU reference and the GPU; every other case fails to lower with one error line naming the
/// node. A case that starts passing must be added to the list, so the count is always known.
#[test]
fn onnx_node_tests_in_scope_pass_or_fail_cleanly() {
    let listed: std::collections::BTreeSet<String> =
        std::fs::read_to_string(Path::new(CONFORMANCE).join("passing.txt"))
            .unwrap()
            .lines()
            .map(|l| l.trim().to_string())
            .filter(|l| !l.is_empty() && !l.starts_with('#'))
            .collect();
    let mut cases: Vec<_> = std::fs::read_dir(CONFORMANCE)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    cases.sort();
    assert!(cases.len() >= 80, "conformance cases: {}", cases.len());
    let (mut passed, mut refused) = (std::collections::BTreeSet::new(), Vec::new());
    for dir in &cases {
        let name = dir.file_name().unwrap().to_string_lossy().into_owned();
        let (xd, xv) = npy::read_f32(&dir.join("input.npy")).unwrap();
        let (yd, yv) = npy::read_f32(&dir.join("output.npy")).unwrap();
        let x = hwc(&xd, &xv);
        let lowered = OnnxModel::read(&dir.join("model.onnx"))
            .and_then(|m| lower::lower(&m, Some(wgdepth::Size { w: x.w, h: x.h })));
        let l = match lowered {
            Ok(l) => l,
            Err(e) => {
                let line = e.to_string();
                assert!(
                    !line.contains('\n') && line.contains("model.onnx"),
                    "{name}: {line}"
                );
                refused.push(format!("{name}: {line}"));
                continue;
            }
        };
        if yd.len() != 4 || yd[0] != 1 {
            refused.push(format!("{name}: output {yd:?} is not NCHW batch 1"));
            continue;
        }
        let want = hwc(&yd, &yv);
        let cpu = l.graph.run_cpu(&x).unwrap();
        common::assert_close(&format!("{name} on the CPU"), &cpu, &want, 1e-3, 1e-6);
        if let Some(ctx) = common::gpu() {
            let got = wgdepth::gpu::GpuGraph::new(ctx, &l.graph)
                .unwrap()
                .run(&x)
                .unwrap();
            common::assert_close(&format!("{name} on the GPU"), &got, &want, 1e-3, 1e-6);
        }
        passed.insert(name);
    }
    eprintln!(
        "ONNX node tests: {} of {} in scope pass; refused:\n{}",
        passed.len(),
        cases.len(),
        refused.join("\n")
    );
    assert_eq!(
        passed, listed,
        "the cases that pass differ from passing.txt"
    );
}

/// `--weights X.onnx` runs a whole graph where a network runs: `run` on an HWC `.npy` input
/// gives onnxruntime's output (MonoDepth2's architecture, which normalises inside the graph),
/// `--output-sense` sets what its values mean, `bench` reports its kernels under the ONNX
/// node names, and the flags that only shape built-in networks are refused.
#[test]
fn onnx_graphs_run_and_bench_as_networks() {
    let (x, want) = pair("monodepth2_1_16");
    let input = common::tmp("md2_hwc.npy");
    std::fs::write(&input, npy::to_bytes(&[x.h, x.w, 3], &x.data)).unwrap();
    let raw = common::tmp("md2_raw.npy");
    let (i, r) = (input.display().to_string(), raw.display().to_string());
    let md2 = "tests/data/onnx/monodepth2_1_16.onnx";
    let (code, stdout, stderr) =
        common::wgdepth_on_any(&["run", "--weights", md2, "--input", &i, "--raw", &r]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.starts_with("monodepth2_1_16.onnx (tests/data/onnx/monodepth2_1_16.onnx via ONNX graph, lowered op by op) at 96x64"),
        "{stdout}"
    );
    assert!(
        stdout.contains("the graph's output, larger = nearer"),
        "{stdout}"
    );
    let (dims, got) = npy::read_f32(&raw).unwrap();
    assert_eq!(dims, vec![64, 96]);
    let got = Tensor::new(64, 96, 1, got);
    common::assert_close("run --weights X.onnx", &got, &want, 1e-4, 1e-5);

    let (code, stdout, stderr) = common::wgdepth_on_any(&[
        "run",
        "--weights",
        md2,
        "--input",
        &i,
        "--raw",
        &r,
        "--output-sense",
        "depth",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("larger = farther"), "{stdout}");

    if common::gpu().is_some() {
        let (code, stdout, stderr) =
            common::wgdepth(&["bench", "--weights", md2, "--runs", "2", "--warmup", "1"]);
        assert_eq!(code, 0, "{stderr}");
        assert!(
            stderr.contains("benchmarking monodepth2_1_16.onnx at 96x64"),
            "{stderr}"
        );
        // The encoder's first conv, under its ONNX node name, on a conv kernel.
        assert!(
            stdout
                .lines()
                .any(|l| l.starts_with("conv_") && l.contains(" conv2d ")),
            "{stdout}"
        );
    }
}

/// The flags that only shape built-in networks are refused with an `.onnx` graph, `--mean` and
/// `--std` without one, a free size without `--size`, and an output that is not one channel.
#[test]
fn onnx_graph_flags_are_checked() {
    let (x, _) = pair("monodepth2_1_16");
    let input = common::tmp("md2_flags_hwc.npy");
    std::fs::write(&input, npy::to_bytes(&[x.h, x.w, 3], &x.data)).unwrap();
    let raw = common::tmp("md2_flags_raw.npy");
    let (i, r) = (input.display().to_string(), raw.display().to_string());
    let md2 = "tests/data/onnx/monodepth2_1_16.onnx";
    for (args, code, want) in [
        (
            vec!["--head", "relu"],
            2,
            "error: 'tests/data/onnx/monodepth2_1_16.onnx' is a whole graph: --head and --upsample choose a built-in network's layers",
        ),
        (
            vec!["--model", "fastdepth"],
            2,
            "error: 'tests/data/onnx/monodepth2_1_16.onnx' is an ONNX graph, not a checkpoint of fastdepth; leave --model out",
        ),
        (
            vec!["--mean", "0.5,0.5", "--std", "1,1,1"],
            2,
            "error: invalid value '0.5,0.5' for '--mean <MEAN>': '0.5,0.5' is not three numbers R,G,B (see wgdepth --help)",
        ),
        (
            vec!["--mean", "0,0,0", "--std", "1,0,1"],
            2,
            "error: --std values divide the input: they cannot be 0",
        ),
    ] {
        let mut a = vec!["run", "--weights", md2, "--input", &i, "--raw", &r, "--cpu"];
        a.extend(args);
        let (got_code, _, stderr) = common::wgdepth(&a);
        assert_eq!((got_code, stderr.trim()), (code, want));
    }
    let (code, _, stderr) = common::wgdepth(&[
        "run", "--mean", "0,0,0", "--std", "1,1,1", "--input", &i, "--raw", &r, "--cpu",
    ]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("normalise an imported graph's input"),
        "{stderr}"
    );
    let tiny = "tests/data/onnx/tiny.onnx";
    let (code, _, stderr) = common::wgdepth(&[
        "run",
        "--weights",
        tiny,
        "--input",
        "data/images/table.png",
        "--raw",
        &r,
        "--cpu",
    ]);
    assert_eq!(code, 2);
    assert_eq!(
        stderr.trim(),
        "error: tests/data/onnx/tiny.onnx: the input's height is free ('height'); give --size WxH"
    );
    // An .npy input fixes the size; tiny.onnx's output has two channels.
    let (code, _, stderr) = common::wgdepth(&[
        "run",
        "--weights",
        tiny,
        "--input",
        &i,
        "--raw",
        &r,
        "--cpu",
    ]);
    assert_eq!(code, 1);
    assert_eq!(
        stderr.trim(),
        "error: weights file 'tests/data/onnx/tiny.onnx': output 'y' has 2 channels; a depth map has one; use `wgdepth exec` for other outputs"
    );
}

/// The bundled trained PyDNet (`optimized_pydnet++.tflite`, TF-made, NHWC) through the generic
/// lowering (its ops rewritten as ONNX nodes by `tflite::to_onnx`, then `onnx::lower`) against
/// the structural path (`models::load`, its builder): node for node the same ops (weights,
/// padding, fused LeakyReLUs, the concats read in place), so the same output bit for bit on
/// the CPU reference and the GPU, at 640x448 and 320x256. The file has three outputs (one per
/// decoder level); the network's is the first.
#[test]
fn pydnet_v1_tflite_lowered_generically_matches_the_structural_path() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/optimized_pydnet++.tflite");
    let bytes = std::fs::read(&path).unwrap();
    let g = wgdepth::import::tflite::Graph::parse(&bytes, "optimized_pydnet++.tflite").unwrap();
    let err = wgdepth::import::tflite::to_onnx::to_onnx(&g, None).unwrap_err();
    assert!(err.to_string().contains("the graph has 3 outputs"), "{err}");
    let generic = bundled_tflite_matches_the_structural_path(
        "optimized_pydnet++.tflite",
        wgdepth::models::pydnet_v1::ARCH,
        Some("PSD/resize_images/ResizeBilinear"),
        wgdepth::Size::new(320, 256),
    );
    let structural = wgdepth::models::load(&Default::default()).unwrap().graph;
    let x = common::random_tensor(&mut wgdepth::rng::Rng::new(3), 448, 640, 3);
    let want = structural.run_cpu(&x).unwrap();
    // `exec` on the file, NHWC in and out as the file has them.
    let input = common::tmp("pydnet_v1_nhwc.npy");
    std::fs::write(&input, npy::to_bytes(&[1, 448, 640, 3], &x.data)).unwrap();
    let out = common::tmp("pydnet_v1_out.npy");
    let o = format!("PSD/resize_images/ResizeBilinear={}", out.display());
    let i = input.display().to_string();
    let file = "weights/optimized_pydnet++.tflite";
    let (code, stdout, stderr) =
        common::wgdepth(&["exec", file, "--input", &i, "--output", &o, "--cpu"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("98 nodes lowered to 43 kernels on CPU reference"),
        "{stdout}"
    );
    let (dims, got) = npy::read_f32(&out).unwrap();
    assert_eq!(dims, vec![1, 448, 640, 1]);
    assert!(got == want.data, "exec's output differs");
    let (code, _, stderr) = common::wgdepth(&["info", file]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("the graph has 3 outputs (PSD/resize_images/ResizeBilinear, "),
        "{stderr}"
    );
    let Some(ctx) = common::gpu() else { return };
    // One image's kernels (no Winograd, whose cold compile the trained networks' tests pay).
    let opts = wgdepth::gpu::GpuOptions {
        workload: wgdepth::gpu::Workload::OneImage,
        ..Default::default()
    };
    let run = |graph| {
        wgdepth::gpu::GpuGraph::with_options(ctx, graph, opts)
            .unwrap()
            .run(&x)
            .unwrap()
    };
    assert!(
        run(&generic).data == run(&structural).data,
        "GPU outputs differ"
    );
}

/// `tests/data/tflite/ops/NAME.tflite` (TF-made, its `make.py`) rewritten as ONNX nodes and
/// lowered into `kernels` kernels, within 1e-5 (absolute and relative; outputs are within 2 of
/// zero) of LiteRT on the CPU reference and the GPU.
fn tflite_matches_litert(name: &str, kernels: usize) {
    tflite_matches_litert_within(name, kernels, 1e-5);
}

/// As [`tflite_matches_litert`], the absolute tolerance `atol` instead.
fn tflite_matches_litert_within(name: &str, kernels: usize, atol: f32) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tflite/ops");
    let file = format!("{name}.tflite");
    let bytes = std::fs::read(dir.join(&file)).unwrap();
    let g = wgdepth::import::tflite::Graph::parse(&bytes, &file).unwrap();
    let m = wgdepth::import::tflite::to_onnx::to_onnx(&g, None).unwrap();
    let l = lower::lower(&m, None).unwrap();
    let names: Vec<&String> = l.graph.nodes.iter().map(|n| &n.name).collect();
    assert_eq!(l.graph.nodes.len(), kernels, "{file}: {names:?}");
    let nhwc = |which: &str| {
        let (d, v) = npy::read_f32(&dir.join(format!("{name}_{which}.npy"))).unwrap();
        let [1, h, w, c] = d[..] else {
            panic!("{name}_{which}.npy is not NHWC: {d:?}")
        };
        Tensor::new(h, w, c, v)
    };
    let (x, want) = (nhwc("input"), nhwc("output"));
    let cpu = l.graph.run_cpu(&x).unwrap();
    common::assert_close(
        &format!("{file} on the CPU against LiteRT"),
        &cpu,
        &want,
        1e-5,
        atol,
    );
    let Some(ctx) = common::gpu() else { return };
    let got = wgdepth::gpu::GpuGraph::new(ctx, &l.graph)
        .unwrap()
        .run(&x)
        .unwrap();
    common::assert_close(
        &format!("{file} on the GPU against LiteRT"),
        &got,
        &want,
        1e-5,
        atol,
    );
}

/// MiDaS small's architecture (1/16 of the channels) converted from ONNX by onnx2tf, the
/// route of MiDaS's own `.tflite` release (`midas_onnx2tf.py`): NHWC throughout, weights
/// transposed by the converter, the output squeezed to `[1, H, W]`. 136 kernels, as the
/// ONNX file lowers to; LiteRT sums in its own order, and MiDaS's outputs (peak 171) grow
/// f32 rounding through 24 blocks, so 2e-3 absolute, as for the ONNX file.
#[test]
fn midas_small_converted_by_onnx2tf_matches_litert() {
    tflite_matches_litert_within("midas_small_1_16", 136, 2e-3);
}

/// AVERAGE_POOL_2D (2x2 stride-2 VALID on 23x31: the odd row and column dropped; 3x3 stride-1
/// SAME: the padding out of the count) and MAX_POOL_2D (3x3 stride-2 SAME on 11x15), after
/// convs: 6 kernels.
#[test]
fn tflite_pools_match_litert() {
    tflite_matches_litert("pools", 6);
}

/// PAD (uneven zeros, taken by the conv after it), PADV2 (0.5) and MIRROR_PAD (REFLECT),
/// each before a conv.
#[test]
fn tflite_pads_match_litert() {
    tflite_matches_litert("pads", 6);
}

/// ELU, HARD_SWISH, PRELU per channel and with one alpha, between convs.
#[test]
fn tflite_activations_match_litert() {
    tflite_matches_litert("acts", 9);
}

/// MEAN over height and width as a squeeze-and-excitation gate's GlobalAveragePool, the
/// one-pixel MUL, SUB of two convs with its fused RELU.
#[test]
fn tflite_gate_and_mean_match_litert() {
    tflite_matches_litert("gate", 9);
}

/// DEPTH_TO_SPACE (block 2, TF's order, ONNX's DCR) between convs, to a 1-channel conv.
#[test]
fn tflite_depth_to_space_matches_litert() {
    tflite_matches_litert("d2s", 4);
}

/// What the rewrite cannot say is one error naming the operator: MIRROR_PAD's SYMMETRIC mode,
/// a MEAN over channels or without keep_dims, paddings of the wrong shape.
#[test]
fn tflite_ops_out_of_scope_are_named() {
    use wgdepth::import::tflite::{Constant, Graph, OpOptions};
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tflite/ops");
    let read = |name: &str| {
        let bytes = std::fs::read(dir.join(name)).unwrap();
        Graph::parse(&bytes, name).unwrap()
    };
    let error = |g: &Graph| {
        wgdepth::import::tflite::to_onnx::to_onnx(g, None)
            .unwrap_err()
            .to_string()
    };
    let mut g = read("pads.tflite");
    let mirror = g.ops.iter().position(|o| o.kind == "MIRROR_PAD").unwrap();
    g.ops[mirror].options = OpOptions::MirrorPad { symmetric: true };
    let e = error(&g);
    assert!(
        e.contains(&format!("operator {mirror} (MIRROR_PAD): mode SYMMETRIC")),
        "{e}"
    );
    let mut g = read("pads.tflite");
    let pad = g.ops.iter().position(|o| o.kind == "PAD").unwrap();
    let p = g.ops[pad].inputs[1].unwrap();
    g.tensors[p].constant = Some(Constant::Ints(vec![0, 1, 1, 0, 0, 0]));
    let e = error(&g);
    assert!(
        e.contains("(PAD): paddings [0, 1, 1, 0, 0, 0]: expected [4, 2]"),
        "{e}"
    );
    let mut g = read("gate.tflite");
    let mean = g.ops.iter().position(|o| o.kind == "MEAN").unwrap();
    let axes = g.ops[mean].inputs[1].unwrap();
    g.tensors[axes].constant = Some(Constant::Ints(vec![3]));
    let e = error(&g);
    assert!(
        e.contains("(MEAN): means over axes [3]; wgdepth averages height and width"),
        "{e}"
    );
    let mut g = read("gate.tflite");
    g.ops[mean].options = OpOptions::Reducer { keep_dims: false };
    let e = error(&g);
    assert!(
        e.contains("means over axes [1, 2] without keep_dims"),
        "{e}"
    );
}

/// A bundled `.tflite` lowered generically against its structural builder at the file's size
/// and at `other`: the kernels op for op on the same tensors (so the GPU plan is the same one),
/// the output bit for bit on the CPU reference. Returns the generic graph at the file's size.
fn bundled_tflite_matches_the_structural_path(
    file: &str,
    arch: wgdepth::models::Arch,
    output: Option<&str>,
    other: wgdepth::Size,
) -> wgdepth::graph::Graph {
    use wgdepth::ops::{Op, TransposedConv};
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("weights")
        .join(file);
    let bytes = std::fs::read(&path).unwrap();
    let g = wgdepth::import::tflite::Graph::parse(&bytes, file).unwrap();
    let m = wgdepth::import::tflite::to_onnx::to_onnx(&g, output).unwrap();
    let mut first = None;
    for size in [None, Some(other)] {
        let generic = lower::lower(&m, size).unwrap().graph;
        let req = wgdepth::models::LoadRequest {
            arch: Some(arch),
            size,
            ..Default::default()
        };
        let structural = wgdepth::models::load(&req).unwrap().graph;
        let names = |g: &wgdepth::graph::Graph| -> Vec<String> {
            let label = |n: &wgdepth::graph::Node| format!("{} {}", n.name, n.op.label());
            g.nodes.iter().map(label).collect()
        };
        let at = format!("{file} at {size:?}");
        assert_eq!(
            generic.nodes.len(),
            structural.nodes.len(),
            "{at}: {:#?}\n{:#?}",
            names(&generic),
            names(&structural)
        );
        assert_eq!(generic.tensors, structural.tensors, "{at}: tensor shapes");
        for (a, b) in generic.nodes.iter().zip(&structural.nodes) {
            let what = format!("{at}: {} is not {}", a.name, b.name);
            assert_eq!((&a.inputs, a.output), (&b.inputs, b.output), "{what}");
            match (&a.op, &b.op) {
                // TF's SAME upsampler as ONNX's explicit geometry: the same crop (none),
                // written the other way.
                (Op::TransposedConv(t), Op::TransposedConv(u)) => {
                    let parts = |t: &TransposedConv| (t.kh, t.kw, t.stride, t.cin, t.cout, t.act);
                    assert_eq!(parts(t), parts(u), "{what}");
                    assert!(t.weights == u.weights && t.bias == u.bias, "{what}");
                }
                _ => assert!(a.op == b.op, "{what}: {} vs {}", a.op.label(), b.op.label()),
            }
        }
        let s = structural.tensors[0];
        let x = common::random_tensor(&mut wgdepth::rng::Rng::new(3), s.h, s.w, s.c);
        let want = structural.run_cpu(&x).unwrap();
        assert!(
            generic.run_cpu(&x).unwrap().data == want.data,
            "{at}: CPU outputs differ"
        );
        first.get_or_insert(generic);
    }
    first.unwrap()
}

/// The bundled FastDepth (`fastdepth_quant.tflite`, made from ONNX: NCHW between its 63
/// TRANSPOSEs, PADs in NCHW, int8 weights dequantized, a final RESHAPE of one channel) through
/// the generic path: its nearest x2 upsamples (TF's half-pixel nearest, the floor at a factor
/// of 2) fused with their skip adds, the head's 1x1 conv run before the last upsample, as its
/// builder does; also at 320x192, its fixed resize sizes taken as factors.
#[test]
fn fastdepth_tflite_lowered_generically_matches_the_structural_path() {
    bundled_tflite_matches_the_structural_path(
        "fastdepth_quant.tflite",
        wgdepth::models::fastdepth::ARCH,
        None,
        wgdepth::Size::new(320, 192),
    );
}

/// The bundled KITTI PyDNet (`pydnet_kitti.tflite`, made from ONNX: one-part SPLITs, LeakyReLUs
/// and PADs in NCHW, each estimator's x2 upsample sized by SHAPE, STRIDED_SLICE, CAST and MUL,
/// then a PADV2 and a 2x2 conv, skip concats in NCHW) through the generic path, each padded
/// concat read in place by its conv; also at 384x128.
#[test]
fn pydnet_kitti_tflite_lowered_generically_matches_the_structural_path() {
    bundled_tflite_matches_the_structural_path(
        "pydnet_kitti.tflite",
        wgdepth::models::pydnet_kitti::ARCH,
        None,
        wgdepth::Size::new(384, 128),
    );
}

/// A `.tflite` that is none of the built-in networks runs as a graph where a network runs:
/// `run --weights depth.tflite` on its input gives LiteRT's output (the raw map), `--size`
/// resizes it (its bilinear x4 a factor), and one that is not an image network is one error
/// saying what both paths found.
#[test]
fn unknown_tflite_files_run_as_graphs() {
    tflite_matches_litert("depth", 5);
    let dir = "tests/data/tflite/ops";
    let (xd, xv) = npy::read_f32(Path::new(&format!("{dir}/depth_input.npy"))).unwrap();
    let (_, want) = npy::read_f32(Path::new(&format!("{dir}/depth_output.npy"))).unwrap();
    let input = common::tmp("depth_hwc.npy");
    std::fs::write(&input, npy::to_bytes(&xd[1..], &xv)).unwrap();
    let raw = common::tmp("depth_raw.npy");
    let (i, r) = (input.display().to_string(), raw.display().to_string());
    let file = format!("{dir}/depth.tflite");
    let (code, stdout, stderr) =
        common::wgdepth_on_any(&["run", "--weights", &file, "--input", &i, "--raw", &r]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains(
            "(tests/data/tflite/ops/depth.tflite via TFLite graph, lowered op by op) at 96x64"
        ),
        "{stdout}"
    );
    let (dims, got) = npy::read_f32(&raw).unwrap();
    assert_eq!(dims, vec![64, 96]);
    let worst = got
        .iter()
        .zip(&want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max);
    assert!(worst < 1e-5, "run's output is {worst} from LiteRT's");
    // .npy inputs are never resized, so the other size runs on a photo.
    let (code, stdout, stderr) = common::wgdepth_on_any(&[
        "run",
        "--weights",
        &file,
        "--input",
        "data/images/street.png",
        "--raw",
        &r,
        "--size",
        "128x96",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("at 128x96"), "{stdout}");
    assert_eq!(npy::read_f32(&raw).unwrap().0, vec![96, 128]);
    let gate = format!("{dir}/gate.tflite");
    let (code, _, stderr) =
        common::wgdepth(&["run", "--weights", &gate, "--input", &i, "--raw", &r]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains(
            "not a built-in network (holds none of the networks wgdepth reads from TFLite"
        ) && stderr.contains("and as a graph: input 'x' has 5 channels"),
        "{stderr}"
    );
}

/// `exec` on a graph of two outputs writes both beside the input where `--output` is not given,
/// each named one where it is (lowered to the nodes that output needs), each as onnxruntime
/// computes it; a bare `--output FILE` or an output the graph lacks is one error line.
#[test]
fn exec_writes_every_output_of_a_graph_or_those_named() {
    let dir = common::tmp("two_outputs");
    std::fs::create_dir_all(&dir).unwrap();
    let input = dir.join("x.npy");
    std::fs::copy(Path::new(DIR).join("two_outputs_input.npy"), &input).unwrap();
    let i = input.display().to_string();
    let file = "tests/data/onnx/two_outputs.onnx";
    let (code, stdout, stderr) = common::wgdepth_on_any(&["exec", file, "--input", &i]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("1 kernels") && stdout.contains("2 kernels"),
        "{stdout}"
    );
    for name in ["features", "depth"] {
        let (dims, got) = npy::read_f32(&dir.join(format!("{name}.npy"))).unwrap();
        let (wd, want) =
            npy::read_f32(&Path::new(DIR).join(format!("two_outputs_{name}.npy"))).unwrap();
        assert_eq!(dims, wd);
        common::assert_close(name, &hwc(&dims, &got), &hwc(&wd, &want), 1e-4, 1e-5);
    }
    let only = dir.join("only_depth.npy");
    let o = format!("depth={}", only.display());
    let (code, stdout, stderr) =
        common::wgdepth_on_any(&["exec", file, "--input", &i, "--output", &o]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(stdout.lines().count(), 1, "{stdout}");
    assert_eq!(npy::read_f32(&only).unwrap().0, vec![1, 1, 9, 11]);
    for (out, needle) in [
        (
            "y.npy".to_string(),
            "the graph has 2 outputs (features, depth); give each as --output NAME=FILE",
        ),
        (
            "disparity=y.npy".to_string(),
            "the graph has no output 'disparity'; its outputs are features, depth",
        ),
    ] {
        let (code, _, stderr) =
            common::wgdepth(&["exec", file, "--input", &i, "--output", &out, "--cpu"]);
        assert_eq!(code, 2, "{stderr}");
        assert!(
            stderr.lines().count() == 1 && stderr.contains(needle),
            "{stderr}"
        );
    }
    let raw = dir.join("raw.npy").display().to_string();
    let (code, _, stderr) =
        common::wgdepth(&["run", "--weights", file, "--input", &i, "--raw", &raw]);
    assert_ne!(code, 0);
    assert!(
        stderr.contains("the graph has 2 outputs (features, depth)"),
        "{stderr}"
    );
}

/// `export` writes the graph wgdepth reads from a TFLite file as an ONNX file that reads back as
/// the same nodes, constants and ports (the input at the file's size; every output of a graph of
/// several), and refuses what has no graph with one line, writing nothing.
#[test]
fn export_writes_a_tflite_graph_that_reads_back_as_itself() {
    let out = common::tmp("export_kitti.onnx");
    let o = out.display().to_string();
    let (code, stdout, stderr) =
        common::wgdepth(&["export", "--model", "pydnet-kitti", "--output", &o]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("[1, 3, 192, 640] (as the TFLite file takes it, in NCHW)"),
        "{stdout}"
    );
    let want = wgdepth::import::tflite::to_onnx::read(
        &wgdepth::models::bundled_weights_path(wgdepth::models::pydnet_kitti::ARCH),
        None,
    )
    .unwrap();
    let back = OnnxModel::read(&out).unwrap();
    assert_eq!(back.nodes, want.nodes);
    assert_eq!(back.initializers, want.initializers);
    assert_eq!(back.outputs, want.outputs);
    let fixed: Vec<String> = back.inputs[0].dims.iter().map(|d| d.to_string()).collect();
    assert_eq!(fixed, ["1", "3", "192", "640"]);
    assert!(back.producer.starts_with("wgdepth"), "{}", back.producer);
    // A TFLite graph of several outputs (pydnet-v1's three scales) is written with all of them.
    let (code, _, stderr) = common::wgdepth(&["export", "--model", "pydnet-v1", "--output", &o]);
    assert_eq!(code, 0, "{stderr}");
    let all = wgdepth::import::tflite::to_onnx::to_onnx_all(
        &wgdepth::import::tflite::to_onnx::read_graph(&wgdepth::models::bundled_weights_path(
            wgdepth::models::pydnet_v1::ARCH,
        ))
        .unwrap(),
    )
    .unwrap();
    let back = OnnxModel::read(&out).unwrap();
    assert_eq!(back.outputs.len(), 3);
    assert_eq!((&back.nodes, &back.outputs), (&all.nodes, &all.outputs));
    let missing = common::tmp("no_such_folder/x.onnx");
    let m = missing.display().to_string();
    for (args, needle) in [
        (
            vec!["export", "--model", "pydnet", "--output", &m],
            "pydnet bundles a safetensors checkpoint, not a graph",
        ),
        (
            vec!["export", "--output", &m],
            "give --model, --weights or both",
        ),
        (
            vec!["export", "--model", "dsnet", "--output", &m],
            "dsnet is not bundled",
        ),
        (
            vec![
                "export",
                "--weights",
                "weights/pydnet_synthetic.safetensors",
                "--output",
                &m,
            ],
            "is not a .tflite graph or an official file of midas-small",
        ),
        (
            vec!["export", "--model", "fastdepth", "--output", &m],
            "no_such_folder",
        ),
    ] {
        let (code, _, stderr) = common::wgdepth(&args);
        assert!(
            code != 0 && stderr.lines().count() == 1,
            "{args:?}: {stderr}"
        );
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
        assert!(!missing.exists());
    }
}
