//! Checkpoint handling: the bundled files are what `synth-weights` makes, names match the
//! authors' manifest, every dtype loads, batch-norm folding is exact, architecture detection
//! works, and each kind of bad checkpoint is one clear error naming the tensor.

use std::collections::HashMap;
use std::path::Path;

use wgdepth::Shape;
use wgdepth::Size;
use wgdepth::graph::Graph;
use wgdepth::models::fastdepth::{self, Channels};
use wgdepth::models::{self, Arch, Head, ModelConfig, Upsample, pydnet};
use wgdepth::ops::{Activation, Padding};
use wgdepth::rng::Rng;
use wgdepth::weights::{self, Dim, StoreDtype, TensorMap, WeightFile};
use wgdepth::{Error, Tensor, synth};

fn file(tensors: &TensorMap, meta: &HashMap<String, String>, dtype: StoreDtype) -> WeightFile {
    WeightFile::from_bytes(
        &weights::to_bytes(tensors, meta, dtype).unwrap(),
        "test.safetensors",
    )
    .unwrap()
}

fn config(arch: Arch) -> ModelConfig {
    let size = if arch == pydnet::ARCH {
        Size::new(128, 64)
    } else {
        Size::new(64, 64)
    };
    ModelConfig {
        arch,
        size,
        head: arch.default_head(),
        upsample: Upsample::Nearest,
    }
}

fn build_err(w: &WeightFile, arch: Arch) -> String {
    match models::build_graph(w, &config(arch)) {
        Ok(_) => panic!("{arch} checkpoint was accepted"),
        Err(e) => {
            let s = e.to_string();
            assert!(!s.contains('\n'), "error is not one line: {s}");
            s
        }
    }
}

#[test]
fn bundled_weights_are_exactly_what_synth_weights_writes() {
    // Compared tensor by tensor (safetensors writes metadata in hash order, so whole-file
    // bytes may differ between runs while every tensor's bytes and every key agree).
    for arch in Arch::ALL {
        let Some(path) = models::synthetic_weights_path(arch) else {
            continue;
        };
        let (t, m) = arch.synthetic_weights(synth::DEFAULT_SEED);
        let fresh_bytes = weights::to_bytes(&t, &m, StoreDtype::F16).unwrap();
        let shipped_bytes = std::fs::read(&path).unwrap();
        let fresh = safetensors::SafeTensors::deserialize(&fresh_bytes).unwrap();
        let shipped = safetensors::SafeTensors::deserialize(&shipped_bytes).unwrap();
        let mut names = shipped.names();
        names.sort_unstable();
        let mut want = fresh.names();
        want.sort_unstable();
        assert_eq!(names, want, "{}: tensor names", path.display());
        for n in names {
            let (a, b) = (shipped.tensor(n).unwrap(), fresh.tensor(n).unwrap());
            assert!(
                a.dtype() == b.dtype() && a.shape() == b.shape() && a.data() == b.data(),
                "{}: tensor {n} differs",
                path.display()
            );
        }
        let meta = |b: &[u8]| {
            safetensors::SafeTensors::read_metadata(b)
                .unwrap()
                .1
                .metadata()
                .clone()
        };
        assert_eq!(
            meta(&shipped_bytes),
            meta(&fresh_bytes),
            "{}: metadata",
            path.display()
        );
    }
}

#[test]
fn pydnet_names_and_shapes_match_the_authors_manifest() {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/pydnet_mobile_v2_tfjs_model.json"),
    )
    .unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut manifest: Vec<(String, Vec<usize>)> = Vec::new();
    for group in json["weightsManifest"].as_array().unwrap() {
        for w in group["weights"].as_array().unwrap() {
            if w["dtype"] == "float32" {
                let shape = w["shape"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|d| d.as_u64().unwrap() as usize)
                    .collect();
                manifest.push((w["name"].as_str().unwrap().to_string(), shape));
            }
        }
    }
    manifest.sort();
    let mut ours = pydnet::tensor_specs();
    ours.sort();
    assert_eq!(ours, manifest);
    let n: usize = ours.iter().map(|(_, s)| s.iter().product::<usize>()).sum();
    assert_eq!(n, 1_971_697, "spec: 1,971,697 weights and biases");
}

#[test]
fn fastdepth_reference_has_the_spec_parameter_count() {
    let specs = fastdepth::tensor_specs(&Channels::reference());
    let total: usize = specs.iter().map(|(_, s)| s.iter().product::<usize>()).sum();
    let conv: usize = specs
        .iter()
        .filter(|(_, s)| s.len() == 4)
        .map(|(_, s)| s.iter().product::<usize>())
        .sum();
    assert_eq!(conv, 3_933_088);
    assert_eq!(total, 3_988_772);
}

#[test]
fn f32_f16_and_bf16_checkpoints_load() {
    let (t, m) = pydnet::ARCH.synthetic_weights(5);
    let name = "encoder/conv2b/weights";
    let exact = &t[name].1;
    for dtype in [StoreDtype::F32, StoreDtype::F16, StoreDtype::BF16] {
        let w = file(&t, &m, dtype);
        let (shape, got) = w
            .get(name, &[Dim::Is(3), Dim::Is(3), Dim::Is(32), Dim::Is(32)])
            .unwrap();
        assert_eq!(shape, vec![3, 3, 32, 32]);
        for (&g, &e) in got.iter().zip(exact) {
            let want = match dtype {
                StoreDtype::F32 => e,
                StoreDtype::F16 => half::f16::from_f32(e).to_f32(),
                StoreDtype::BF16 => half::bf16::from_f32(e).to_f32(),
            };
            assert_eq!(g, want, "{dtype:?} value");
        }
        models::build_graph(&w, &config(pydnet::ARCH)).unwrap();
    }
}

#[test]
fn batch_norm_folding_equals_conv_then_batch_norm() {
    let mut rng = Rng::new(9);
    let (h, w, cin, cout) = (7, 6, 5, 6);
    let x = Tensor::new(h, w, cin, rng.vec(h * w * cin, 1.0));
    let wts = rng.vec(9 * cin * cout, 0.5);
    let gamma: Vec<f32> = (0..cout).map(|_| rng.uniform(0.5, 1.5)).collect();
    let beta = rng.vec(cout, 0.3);
    let mean = rng.vec(cout, 0.3);
    let var: Vec<f32> = (0..cout).map(|_| rng.uniform(0.2, 2.0)).collect();
    // conv without bias, then BN by its definition.
    let mut g = Graph::new(Shape { h, w, c: cin });
    g.conv2d(
        "c",
        &[Graph::INPUT],
        (3, 3, cout),
        2,
        Padding::Explicit(1),
        wts.clone(),
        vec![0.0; cout],
        Activation::None,
    )
    .unwrap();
    let conv = g.run_cpu(&x).unwrap();
    let bn: Vec<f32> = conv
        .data
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let c = i % cout;
            (v - mean[c]) / (var[c] + 1e-5).sqrt() * gamma[c] + beta[c]
        })
        .collect();
    // The folded conv.
    let (fw, fb) = fastdepth::fold_batch_norm(&wts, cout, &gamma, &beta, &mean, &var, 1e-5);
    let mut g2 = Graph::new(Shape { h, w, c: cin });
    g2.conv2d(
        "c",
        &[Graph::INPUT],
        (3, 3, cout),
        2,
        Padding::Explicit(1),
        fw,
        fb,
        Activation::None,
    )
    .unwrap();
    let folded = g2.run_cpu(&x).unwrap();
    for (i, (&a, &b)) in folded.data.iter().zip(&bn).enumerate() {
        assert!(
            (a - b).abs() <= 1e-5 + 1e-5 * b.abs(),
            "element {i}: folded {a} vs conv+BN {b}"
        );
    }
}

#[test]
fn architecture_is_detected_from_metadata_then_tensor_names() {
    for arch in Arch::ALL {
        let (t, m) = arch.synthetic_weights(1);
        assert_eq!(
            models::detect_arch(&file(&t, &m, StoreDtype::F16), None).unwrap(),
            (arch, "metadata")
        );
        assert_eq!(
            models::detect_arch(&file(&t, &HashMap::new(), StoreDtype::F16), None).unwrap(),
            (arch, "tensor names")
        );
    }
    let (t, _) = pydnet::ARCH.synthetic_weights(1);
    let meta = HashMap::from([("arch".to_string(), "resnet".to_string())]);
    let e = models::detect_arch(&file(&t, &meta, StoreDtype::F16), None).unwrap_err();
    assert!(e.to_string().contains("metadata arch 'resnet'"), "{e}");
}

#[test]
fn head_comes_from_flag_then_metadata_then_default() {
    let (t, mut m) = pydnet::ARCH.synthetic_weights(1);
    m.insert("head".into(), "sigmoid*0.3".into());
    let w = file(&t, &m, StoreDtype::F16);
    assert_eq!(
        models::resolve_config(&w, pydnet::ARCH, None, None, None)
            .unwrap()
            .head,
        Head::ScaledSigmoid(0.3)
    );
    assert_eq!(
        models::resolve_config(&w, pydnet::ARCH, None, Some(Head::Sigmoid), None)
            .unwrap()
            .head,
        Head::Sigmoid
    );
    m.remove("head");
    let w = file(&t, &m, StoreDtype::F16);
    assert_eq!(
        models::resolve_config(&w, pydnet::ARCH, None, None, None)
            .unwrap()
            .head,
        Head::None
    );
}

#[test]
fn pydnet_missing_tensor_wrong_shape_and_dtype_are_named() {
    let (mut t, m) = pydnet::ARCH.synthetic_weights(2);
    t.remove("decoder/L3/estimator/build_estimator/disp-4/biases");
    let e = build_err(&file(&t, &m, StoreDtype::F32), pydnet::ARCH);
    assert!(
        e.contains("missing tensor 'decoder/L3/estimator/build_estimator/disp-4/biases'"),
        "{e}"
    );

    let (mut t, m) = pydnet::ARCH.synthetic_weights(2);
    t.insert(
        "encoder/conv3a/weights".into(),
        (vec![3, 3, 31, 64], vec![0.0; 9 * 31 * 64]),
    );
    let e = build_err(&file(&t, &m, StoreDtype::F32), pydnet::ARCH);
    assert!(
        e.contains("'encoder/conv3a/weights' has shape [3, 3, 31, 64], expected [3, 3, 32, _]"),
        "{e}"
    );

    // An int64 tensor where a float one belongs (written by hand: our writer only does floats).
    let (mut t, m) = pydnet::ARCH.synthetic_weights(2);
    t.remove("encoder/conv1a/biases");
    let mut bytes = weights::to_bytes(&t, &m, StoreDtype::F32).unwrap();
    bytes = add_i64_tensor(&bytes, "encoder/conv1a/biases", 16);
    let w = WeightFile::from_bytes(&bytes, "test.safetensors").unwrap();
    let e = build_err(&w, pydnet::ARCH);
    assert!(
        e.contains("'encoder/conv1a/biases' has dtype I64; expected F32, F16 or BF16"),
        "{e}"
    );
}

/// Re-serialises `bytes` with one extra I64 tensor of `n` zeros.
fn add_i64_tensor(bytes: &[u8], name: &str, n: usize) -> Vec<u8> {
    let st = safetensors::SafeTensors::deserialize(bytes).unwrap();
    let zeros = vec![0u8; n * 8];
    let mut views: Vec<(String, safetensors::tensor::TensorView)> = st.tensors();
    views.push((
        name.to_string(),
        safetensors::tensor::TensorView::new(safetensors::Dtype::I64, vec![n], &zeros).unwrap(),
    ));
    safetensors::serialize(views, None).unwrap()
}

#[test]
fn truncated_and_corrupt_files_are_one_line_errors() {
    let (t, m) = pydnet::ARCH.synthetic_weights(3);
    let bytes = weights::to_bytes(&t, &m, StoreDtype::F16).unwrap();
    for (what, data, needle) in [
        ("truncated", bytes[..bytes.len() / 2].to_vec(), "truncated"),
        ("tiny", bytes[..5].to_vec(), "truncated"),
        (
            "garbage header",
            [&bytes[..8], b"{not json!!", &bytes[19..]].concat(),
            "not valid JSON",
        ),
    ] {
        let e = WeightFile::from_bytes(&data, "x.safetensors")
            .err()
            .unwrap_or_else(|| panic!("{what} accepted"));
        let s = e.to_string();
        assert!(
            matches!(e, Error::WeightsCorrupt { .. })
                && s.contains("x.safetensors")
                && s.contains(needle)
                && !s.contains('\n'),
            "{what}: {s}"
        );
    }
}

#[test]
fn fastdepth_bad_checkpoints_are_named() {
    // Missing batch-norm statistic.
    let (mut t, m) = fastdepth::synthetic(&Channels::reference(), 4);
    t.remove("conv7.4.running_var");
    let e = build_err(&file(&t, &m, StoreDtype::F16), fastdepth::ARCH);
    assert!(e.contains("missing tensor 'conv7.4.running_var'"), "{e}");

    // Skip channels that disagree: decode_conv3 gives 100 channels, conv3 (x2) gives 128.
    let mut ch = Channels::reference();
    ch.decoder[2] = 100;
    let (t, m) = fastdepth::synthetic(&ch, 4);
    let e = build_err(&file(&t, &m, StoreDtype::F16), fastdepth::ARCH);
    assert!(
        e.contains("'decode_conv3.1.0.weight' gives 100")
            && e.contains("'conv3.3.weight' gives 128"),
        "{e}"
    );

    // Wrong rank: a pointwise weight stored as [cout, cin].
    let (mut t, m) = fastdepth::synthetic(&Channels::reference(), 4);
    let (_, v) = t.remove("conv2.3.weight").unwrap();
    t.insert("conv2.3.weight".into(), (vec![128, 64], v));
    let e = build_err(&file(&t, &m, StoreDtype::F16), fastdepth::ARCH);
    assert!(
        e.contains("'conv2.3.weight' has shape [128, 64], expected [_, 64, 1, 1]"),
        "{e}"
    );

    // num_batches_tracked (int64 in PyTorch) is ignored.
    let (t, m) = fastdepth::synthetic(&Channels::reference(), 4);
    let bytes = add_i64_tensor(
        &weights::to_bytes(&t, &m, StoreDtype::F16).unwrap(),
        "conv0.1.num_batches_tracked",
        1,
    );
    let w = WeightFile::from_bytes(&bytes, "t").unwrap();
    models::build_graph(&w, &config(fastdepth::ARCH)).unwrap();
}

#[test]
fn bad_sizes_are_rejected_per_architecture() {
    for (arch, size, ok) in [
        (pydnet::ARCH, Size::new(640, 384), true),
        (pydnet::ARCH, Size::new(640, 380), false),
        (pydnet::ARCH, Size::new(96, 64), false),
        (fastdepth::ARCH, Size::new(224, 224), true),
        (fastdepth::ARCH, Size::new(96, 64), true),
        (fastdepth::ARCH, Size::new(225, 224), false),
        (fastdepth::ARCH, Size::new(0, 224), false),
    ] {
        let r = arch.check_size(size);
        assert_eq!(r.is_ok(), ok, "{arch} {size:?}: {r:?}");
        if let Err(e) = r {
            assert!(
                e.to_string()
                    .contains(&format!("multiples of {}", arch.size_multiple()))
            );
        }
    }
}

#[test]
fn a_checkpoint_loads_the_same_from_bytes_as_from_its_file() {
    // What the browser build does with fetched weights, for both formats it takes.
    for (arch, file) in [
        (
            models::fastdepth::ARCH,
            "weights/fastdepth_synthetic.safetensors",
        ),
        (models::pydnet_kitti::ARCH, "weights/pydnet_kitti.tflite"),
    ] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file);
        let bytes = std::fs::read(&path).unwrap();
        let req = models::LoadRequest {
            arch: Some(arch),
            ..Default::default()
        };
        let from_bytes = models::load_bytes(&bytes, file, &req).unwrap();
        let from_file = models::load(&models::LoadRequest {
            weights: Some(path),
            ..req.clone()
        })
        .unwrap();
        assert_eq!(from_bytes.graph, from_file.graph, "{file}");
    }
    let Err(e) = models::load_bytes(b"{}", "model.json", &Default::default()) else {
        panic!("a model.json loaded from bytes");
    };
    assert!(
        e.to_string()
            .contains("'model.json' must be a .tflite or .safetensors file to load from memory"),
        "{e}"
    );
}

#[test]
fn safetensors_headers_claiming_huge_or_overflowing_tensors_fail_fast() {
    // A 100 GB tensor and a shape whose byte size overflows, each in a file of a few bytes:
    // refused from the header against the data present, nothing that large allocated.
    for (shape, needle) in [
        (
            "[100000, 100000, 25]",
            "a tensor's shape and dtype do not match the size of its data offsets",
        ),
        (
            "[4611686018427387904, 8]",
            "a tensor's shape is too large to address",
        ),
    ] {
        let header = format!(r#"{{"w":{{"dtype":"F32","shape":{shape},"data_offsets":[0,4]}}}}"#);
        let mut bytes = (header.len() as u64).to_le_bytes().to_vec();
        bytes.extend_from_slice(header.as_bytes());
        bytes.extend_from_slice(&[0; 4]);
        let t = std::time::Instant::now();
        let Err(e) = WeightFile::from_bytes(&bytes, "huge.safetensors") else {
            panic!("{shape} loaded");
        };
        let msg = e.to_string();
        assert!(matches!(e, Error::WeightsCorrupt { .. }), "{shape}: {e:?}");
        assert!(
            msg.contains("huge.safetensors") && msg.contains(needle) && !msg.contains('\n'),
            "{shape}: {msg}"
        );
        assert!(t.elapsed() < std::time::Duration::from_secs(1), "{shape}");
    }
}
