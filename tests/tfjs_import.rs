//! The TF.js graph-model importer: a test-only writer makes `model.json` + shard folders
//! from the synthetic PyDNet weights (float32, float16, uint8/uint16 quantized, like the
//! TF.js converter), and the importer must give back exactly what was stored, run the same
//! network as the safetensors file of the same tensors, read the authors' real manifest, and
//! turn every broken file into one error line that names it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde_json::{Value, json};
use wgdepth::import::{self, Imported};
use wgdepth::models::{self, LoadRequest, pydnet};
use wgdepth::weights::{self, StoreDtype, TensorMap};
use wgdepth::{Error, Size};

/// The converter's default shard size.
const SHARD_4MB: usize = 4 * 1024 * 1024;

/// How the writer stores float32 weights.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Store {
    F32,
    /// `"quantization": {"dtype": "float16"}`, as `--quantize_float16` writes.
    F16Quantized,
    /// A plain `"dtype": "float16"` entry.
    F16,
    /// Affine uint8, the older converters' keys.
    U8,
    /// Affine uint16, with the newer converters' `original_dtype` key.
    U16,
}

/// A weight to write.
enum Data {
    F32(Vec<f32>),
    I32(Vec<i32>),
}

struct Weight {
    name: String,
    shape: Vec<usize>,
    data: Data,
}

/// What the writer wrote: `model.json`, the shards, what an import must return for the
/// float32 weights, and each quantized tensor's scale.
struct Written {
    json: PathBuf,
    shards: Vec<PathBuf>,
    expected: TensorMap,
    scales: HashMap<String, f32>,
}

/// The converter's affine quantization of `values` to `bits`: (min, scale, codes).
fn quantize(values: &[f32], bits: u32) -> (f32, f32, Vec<u32>) {
    let min = values.iter().copied().fold(f32::INFINITY, f32::min);
    let max = values.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let top = ((1u32 << bits) - 1) as f32;
    let mut scale = (max - min) / top;
    if scale == 0.0 {
        scale = 1.0;
    }
    let q = values
        .iter()
        .map(|&v| ((v - min) / scale).round().clamp(0.0, top) as u32)
        .collect();
    (min, scale, q)
}

/// Writes `weights` as a one-group TF.js graph model in `dir`, shards of `shard_size` bytes
/// (the last one shorter), float32 weights stored as `store`.
fn write_model(dir: &Path, weights: &[Weight], store: Store, shard_size: usize) -> Written {
    let mut bytes = Vec::new();
    let mut entries = Vec::new();
    let mut expected = TensorMap::new();
    let mut scales = HashMap::new();
    for w in weights {
        let mut entry = json!({"name": w.name, "shape": w.shape, "dtype": "float32"});
        match &w.data {
            Data::I32(v) => {
                entry["dtype"] = json!("int32");
                bytes.extend(v.iter().flat_map(|x| x.to_le_bytes()));
            }
            Data::F32(v) => {
                let stored: Vec<f32> = match store {
                    Store::F32 => {
                        bytes.extend(v.iter().flat_map(|x| x.to_le_bytes()));
                        v.clone()
                    }
                    Store::F16 | Store::F16Quantized => {
                        if store == Store::F16 {
                            entry["dtype"] = json!("float16");
                        } else {
                            entry["quantization"] = json!({"dtype": "float16"});
                        }
                        bytes.extend(v.iter().flat_map(|&x| half::f16::from_f32(x).to_le_bytes()));
                        v.iter().map(|&x| half::f16::from_f32(x).to_f32()).collect()
                    }
                    Store::U8 | Store::U16 => {
                        let bits = if store == Store::U8 { 8 } else { 16 };
                        let (min, scale, q) = quantize(v, bits);
                        if bits == 8 {
                            entry["quantization"] =
                                json!({"dtype": "uint8", "min": min, "scale": scale});
                            bytes.extend(q.iter().map(|&q| q as u8));
                        } else {
                            entry["quantization"] = json!({
                                "dtype": "uint16", "min": min, "scale": scale,
                                "original_dtype": "float32"
                            });
                            bytes.extend(q.iter().flat_map(|&q| (q as u16).to_le_bytes()));
                        }
                        scales.insert(w.name.clone(), scale);
                        q.iter().map(|&q| q as f32 * scale + min).collect()
                    }
                };
                expected.insert(w.name.clone(), (w.shape.clone(), stored));
            }
        }
        entries.push(entry);
    }
    let chunks: Vec<&[u8]> = bytes.chunks(shard_size).collect();
    let n = chunks.len();
    let names: Vec<String> = (1..=n)
        .map(|i| format!("group1-shard{i}of{n}.bin"))
        .collect();
    let mut shards = Vec::new();
    for (name, chunk) in names.iter().zip(&chunks) {
        let p = dir.join(name);
        std::fs::write(&p, chunk).unwrap();
        shards.push(p);
    }
    let model = json!({
        "format": "graph-model",
        "modelTopology": {},
        "weightsManifest": [{"paths": names, "weights": entries}],
    });
    let json_path = dir.join("model.json");
    std::fs::write(&json_path, serde_json::to_vec(&model).unwrap()).unwrap();
    Written {
        json: json_path,
        shards,
        expected,
        scales,
    }
}

/// The synthetic PyDNet weights, in an order neither sorted nor the builder's, with an
/// int32 shape constant and a float32 constant PyDNet does not read among them.
fn synthetic_weights() -> (TensorMap, Vec<Weight>) {
    let (map, _) = pydnet::ARCH.synthetic_weights(7);
    let mut weights: Vec<Weight> = pydnet::tensor_specs()
        .iter()
        .rev()
        .map(|(name, _)| {
            let (shape, values) = &map[name];
            Weight {
                name: name.clone(),
                shape: shape.clone(),
                data: Data::F32(values.clone()),
            }
        })
        .collect();
    weights.rotate_left(17);
    weights.insert(
        3,
        Weight {
            name: "decoder/half/resize/size".into(),
            shape: vec![2],
            data: Data::I32(vec![384, 640]),
        },
    );
    weights.insert(
        40,
        Weight {
            name: "decoder/L3/extra/const".into(),
            shape: vec![3, 5],
            data: Data::F32((0..15).map(|i| i as f32 * 0.25 - 1.0).collect()),
        },
    );
    (map, weights)
}

fn assert_bits_eq(got: &TensorMap, want: &TensorMap) {
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>(),
        "tensor names"
    );
    for (name, (shape, values)) in want {
        let (gs, gv) = &got[name];
        assert_eq!(gs, shape, "{name}: shape");
        let gb: Vec<u32> = gv.iter().map(|v| v.to_bits()).collect();
        let wb: Vec<u32> = values.iter().map(|v| v.to_bits()).collect();
        assert!(gb == wb, "{name}: values differ");
    }
}

/// The one-line message of the error `result` must be.
fn error_line(result: wgdepth::Result<Imported>) -> (Error, String) {
    let e = result.expect_err("the import should fail");
    let msg = e.to_string();
    assert!(!msg.contains('\n'), "error is not one line: {msg}");
    eprintln!("{msg}");
    (e, msg)
}

fn float32_model(dir: &Path) -> (TensorMap, Written) {
    let (map, weights) = synthetic_weights();
    (map, write_model(dir, &weights, Store::F32, SHARD_4MB))
}

#[test]
fn specs_are_the_authors_network() {
    let specs = pydnet::tensor_specs();
    let values: usize = specs.iter().map(|(_, s)| s.iter().product::<usize>()).sum();
    assert_eq!(values, 1_971_697);
    assert!(specs.contains(&("encoder/conv1a/weights".into(), vec![3, 3, 3, 16])));
}

#[test]
fn float32_round_trip_is_bit_exact() {
    let dir = tempfile::tempdir().unwrap();
    let (map, w) = float32_model(dir.path());
    assert_eq!(w.shards.len(), 2, "7.9 MB of weights in 4 MB shards");
    let imported = models::import_tfjs(&w.json).unwrap();
    assert_bits_eq(&imported.tensors, &map);

    let json_bytes = std::fs::read(&w.json).unwrap();
    let shard_bytes: Vec<u8> = w
        .shards
        .iter()
        .flat_map(|p| std::fs::read(p).unwrap())
        .collect();
    let m = &imported.metadata;
    assert_eq!(m["arch"], "pydnet");
    assert_eq!(m["source"], "model.json");
    assert_eq!(m["source_sha256"], import::sha256_hex(&json_bytes));
    assert_eq!(m["shards_sha256"], import::sha256_hex(&shard_bytes));
    assert_eq!(m.len(), 4);
}

#[test]
fn float32_model_runs_like_its_safetensors() {
    let dir = tempfile::tempdir().unwrap();
    let (map, w) = float32_model(dir.path());
    let (_, meta) = pydnet::ARCH.synthetic_weights(7);
    let st = dir.path().join("same.safetensors");
    std::fs::write(
        &st,
        weights::to_bytes(&map, &meta, StoreDtype::F32).unwrap(),
    )
    .unwrap();

    let load = |p: &Path| {
        models::load(&LoadRequest {
            weights: Some(p.to_path_buf()),
            size: Some(Size::new(128, 64)),
            ..Default::default()
        })
        .unwrap()
    };
    let from_json = load(&w.json);
    let from_st = load(&st);
    assert_eq!(from_json.config.arch, pydnet::ARCH);
    assert_eq!(from_json.arch_source, "metadata");
    let input = wgdepth::bench::bench_input(&from_json.graph);
    let a = from_json.graph.run_cpu(&input).unwrap();
    let b = from_st.graph.run_cpu(&input).unwrap();
    assert_eq!(a.shape(), [64, 128, 1]);
    assert_eq!(a.shape(), b.shape());
    let ab: Vec<u32> = a.data.iter().map(|v| v.to_bits()).collect();
    let bb: Vec<u32> = b.data.iter().map(|v| v.to_bits()).collect();
    assert!(ab == bb, "TF.js and safetensors outputs differ");
    assert!(a.data.iter().all(|v| v.is_finite()));
}

fn check_quantized(store: Store, shard_size: usize) {
    let dir = tempfile::tempdir().unwrap();
    let (map, weights) = synthetic_weights();
    let w = write_model(dir.path(), &weights, store, shard_size);
    assert!(w.shards.len() > 2, "tensors must straddle shard boundaries");
    let imported = models::import_tfjs(&w.json).unwrap();
    // The writer's dequantization is `q as f32 * scale + min`, as the importer's must be.
    let want: TensorMap = w
        .expected
        .into_iter()
        .filter(|(name, _)| map.contains_key(name))
        .collect();
    assert_bits_eq(&imported.tensors, &want);
    for (name, (_, orig)) in &map {
        let half_step = w.scales[name] / 2.0;
        let got = &imported.tensors[name].1;
        for (i, (&g, &o)) in got.iter().zip(orig).enumerate() {
            assert!(
                (g - o).abs() <= half_step + 1e-6,
                "{name}[{i}]: {g} is more than scale/2 = {half_step} from {o}"
            );
        }
    }
}

#[test]
fn uint8_quantized_dequantizes_exactly() {
    check_quantized(Store::U8, 100_003);
}

#[test]
fn uint16_quantized_dequantizes_exactly() {
    check_quantized(Store::U16, 1_000_001);
}

#[test]
fn float16_matches_rounded_originals() {
    for store in [Store::F16Quantized, Store::F16] {
        let dir = tempfile::tempdir().unwrap();
        let (map, weights) = synthetic_weights();
        let w = write_model(dir.path(), &weights, store, 333_333);
        let imported = models::import_tfjs(&w.json).unwrap();
        let want: TensorMap = map
            .iter()
            .map(|(name, (shape, v))| {
                let r = v.iter().map(|&x| half::f16::from_f32(x).to_f32()).collect();
                (name.clone(), (shape.clone(), r))
            })
            .collect();
        assert_bits_eq(&imported.tensors, &want);
    }
}

#[test]
fn authors_manifest_imports() {
    let src =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/pydnet_mobile_v2_tfjs_model.json");
    let json_bytes = std::fs::read(&src).unwrap();
    let model: Value = serde_json::from_slice(&json_bytes).unwrap();
    let group = &model["weightsManifest"][0];
    let (map, _) = pydnet::ARCH.synthetic_weights(7);
    let mut bytes = Vec::new();
    let mut floats = 0;
    for entry in group["weights"].as_array().unwrap() {
        let name = entry["name"].as_str().unwrap();
        let shape: Vec<usize> = entry["shape"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| d.as_u64().unwrap() as usize)
            .collect();
        let n: usize = shape.iter().product();
        assert!(entry.get("quantization").is_none());
        match entry["dtype"].as_str().unwrap() {
            "float32" => {
                let (s, v) = &map[name];
                assert_eq!(s, &shape, "{name}");
                bytes.extend(v.iter().flat_map(|x| x.to_le_bytes()));
                floats += 1;
            }
            "int32" => bytes.extend((0..n as i32).flat_map(|x| (x * 64 + 6).to_le_bytes())),
            other => panic!("{name}: dtype {other}"),
        }
    }
    assert_eq!(
        floats,
        map.len(),
        "the manifest holds every tensor PyDNet reads"
    );

    let dir = tempfile::tempdir().unwrap();
    let paths: Vec<&str> = group["paths"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap())
        .collect();
    let chunks: Vec<&[u8]> = bytes.chunks(SHARD_4MB).collect();
    assert_eq!(chunks.len(), paths.len());
    for (p, c) in paths.iter().zip(&chunks) {
        std::fs::write(dir.path().join(p), c).unwrap();
    }
    let json = dir.path().join("model.json");
    std::fs::write(&json, &json_bytes).unwrap();

    let imported = models::import_tfjs(&json).unwrap();
    assert_bits_eq(&imported.tensors, &map);
    assert_eq!(
        imported.metadata["source_sha256"],
        import::sha256_hex(&json_bytes)
    );
    assert_eq!(
        imported.metadata["shards_sha256"],
        import::sha256_hex(&bytes)
    );

    // And through `--weights model.json`, at the authors' input size.
    let loaded = models::load(&LoadRequest {
        weights: Some(json),
        ..Default::default()
    })
    .unwrap();
    assert_eq!(loaded.config.arch, pydnet::ARCH);
    assert_eq!(loaded.config.size, Size::new(640, 384));
}

#[test]
fn missing_shard_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let (_, w) = float32_model(dir.path());
    std::fs::remove_file(&w.shards[1]).unwrap();
    let (e, msg) = error_line(models::import_tfjs(&w.json));
    assert!(matches!(e, Error::WeightsCorrupt { .. }), "{e:?}");
    assert!(msg.contains("model.json"), "{msg}");
    assert!(msg.contains("group1-shard2of2.bin"), "{msg}");
    assert!(msg.contains("shard 2 of 2"), "{msg}");
}

#[test]
fn short_shard_says_expected_and_found() {
    let dir = tempfile::tempdir().unwrap();
    let (_, w) = float32_model(dir.path());
    let last = std::fs::read(&w.shards[1]).unwrap();
    std::fs::write(&w.shards[1], &last[..last.len() - 10]).unwrap();
    let (e, msg) = error_line(models::import_tfjs(&w.json));
    assert!(matches!(e, Error::WeightsCorrupt { .. }), "{e:?}");
    assert!(msg.contains("group1-shard2of2.bin"), "{msg}");
    let (found, expected) = (last.len() - 10, last.len());
    assert!(
        msg.contains(&format!("holds {found} bytes, expected {expected} bytes")),
        "{msg}"
    );

    // A cut shard before the last is the one blamed, not the intact last one.
    let d3 = dir.path().join("three");
    std::fs::create_dir(&d3).unwrap();
    let (_, weights) = synthetic_weights();
    let w3 = write_model(&d3, &weights, Store::F32, 3_000_000);
    std::fs::write(&w3.shards[0], vec![0u8; 2_999_000]).unwrap();
    let (_, msg) = error_line(models::import_tfjs(&w3.json));
    assert!(msg.contains("group1-shard1of3.bin"), "{msg}");
    assert!(
        msg.contains("holds 2999000 bytes, expected 3000000 bytes"),
        "{msg}"
    );

    // Bytes past the last weight are as wrong as missing ones.
    let (_, w) = float32_model(dir.path());
    let mut long = std::fs::read(&w.shards[1]).unwrap();
    let want = long.len();
    long.extend([0u8; 8]);
    std::fs::write(&w.shards[1], &long).unwrap();
    let (_, msg) = error_line(models::import_tfjs(&w.json));
    assert!(msg.contains("group1-shard2of2.bin"), "{msg}");
    assert!(
        msg.contains(&format!("holds {} bytes, expected {want} bytes", want + 8)),
        "{msg}"
    );
}

#[test]
fn invalid_json_is_one_line_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let (_, w) = float32_model(dir.path());
    let text = std::fs::read(&w.json).unwrap();
    for bad in [
        &text[..text.len() / 2],
        b"not json at all",
        b"{}",
        b"[1, 2]",
    ] {
        std::fs::write(&w.json, bad).unwrap();
        let (e, msg) = error_line(models::import_tfjs(&w.json));
        assert!(
            matches!(
                e,
                Error::WeightsCorrupt {
                    format: "TF.js",
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(msg.contains(&w.json.display().to_string()), "{msg}");
    }
    let (e, msg) = error_line(models::import_tfjs(&dir.path().join("absent.json")));
    assert!(matches!(e, Error::WeightsUnreadable { .. }), "{e:?}");
    assert!(msg.contains("absent.json"), "{msg}");
}

/// Writes the synthetic model after `edit` has changed its weight list.
fn edited(dir: &Path, edit: impl FnOnce(&mut Vec<Weight>)) -> Written {
    let (_, mut weights) = synthetic_weights();
    edit(&mut weights);
    write_model(dir, &weights, Store::F32, SHARD_4MB)
}

#[test]
fn wrong_shape_names_tensor_and_shapes() {
    let dir = tempfile::tempdir().unwrap();
    let w = edited(dir.path(), |ws| {
        let b = ws
            .iter_mut()
            .find(|w| w.name == "encoder/conv2a/biases")
            .unwrap();
        b.shape = vec![16];
        b.data = Data::F32(vec![0.5; 16]);
    });
    let (e, msg) = error_line(models::import_tfjs(&w.json));
    assert!(matches!(e, Error::TensorShape { .. }), "{e:?}");
    assert!(msg.contains("model.json"), "{msg}");
    assert!(msg.contains("'encoder/conv2a/biases'"), "{msg}");
    assert!(msg.contains("[16]") && msg.contains("[32]"), "{msg}");
}

#[test]
fn missing_tensor_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let gone = "decoder/L2/upsampler/bilinear_upsampling_by_convolution/weights";
    let w = edited(dir.path(), |ws| ws.retain(|w| w.name != gone));
    let (e, msg) = error_line(models::import_tfjs(&w.json));
    assert!(matches!(e, Error::MissingTensor { .. }), "{e:?}");
    assert!(msg.contains("model.json") && msg.contains(gone), "{msg}");
}

#[test]
fn needed_tensor_of_unsupported_dtype_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let w = edited(dir.path(), |ws| {
        let b = ws
            .iter_mut()
            .find(|w| w.name == "decoder/L1/estimator/get_disp/biases")
            .unwrap();
        b.data = Data::I32(vec![1]);
    });
    let (e, msg) = error_line(models::import_tfjs(&w.json));
    assert!(matches!(e, Error::WeightsCorrupt { .. }), "{e:?}");
    assert!(msg.contains("model.json"), "{msg}");
    assert!(
        msg.contains("'decoder/L1/estimator/get_disp/biases'"),
        "{msg}"
    );
    assert!(msg.contains("int32"), "{msg}");
}

/// A change to a parsed `model.json`.
type Edit = Box<dyn Fn(&mut Value)>;

#[test]
fn malformed_manifest_entries_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (_, w) = float32_model(dir.path());
    let original: Value = serde_json::from_slice(&std::fs::read(&w.json).unwrap()).unwrap();
    let needed = "encoder/conv1a/weights";
    let cases: Vec<(&str, Edit)> = vec![
        (
            "unknown dtype of an unneeded weight",
            Box::new(|m| m["weightsManifest"][0]["weights"][3]["dtype"] = json!("float64")),
        ),
        (
            "quantization without scale",
            Box::new(move |m| {
                for e in m["weightsManifest"][0]["weights"].as_array_mut().unwrap() {
                    if e["name"] == needed {
                        e["quantization"] = json!({"dtype": "uint8", "min": 0.0});
                    }
                }
            }),
        ),
        (
            "unknown quantization dtype",
            Box::new(move |m| {
                for e in m["weightsManifest"][0]["weights"].as_array_mut().unwrap() {
                    if e["name"] == needed {
                        e["quantization"] = json!({"dtype": "int4", "min": 0.0, "scale": 1.0});
                    }
                }
            }),
        ),
        (
            "shape too large to address",
            Box::new(|m| {
                m["weightsManifest"][0]["weights"][3]["shape"] = json!([u64::MAX, u64::MAX, 2])
            }),
        ),
        (
            "huge claimed size",
            Box::new(|m| m["weightsManifest"][0]["weights"][3]["shape"] = json!([1u64 << 40])),
        ),
        (
            "absolute shard path",
            Box::new(|m| m["weightsManifest"][0]["paths"][0] = json!("/etc/passwd")),
        ),
        (
            "no shards",
            Box::new(|m| m["weightsManifest"][0]["paths"] = json!([])),
        ),
        (
            "negative dimension",
            Box::new(|m| m["weightsManifest"][0]["weights"][3]["shape"] = json!([-2])),
        ),
        (
            "name with a newline",
            Box::new(|m| {
                let e = &mut m["weightsManifest"][0]["weights"][3];
                e["name"] = json!("a\nb");
                e["dtype"] = json!("x\ny");
            }),
        ),
    ];
    for (what, edit) in cases {
        let mut m = original.clone();
        edit(&mut m);
        std::fs::write(&w.json, serde_json::to_vec(&m).unwrap()).unwrap();
        let (e, msg) = error_line(models::import_tfjs(&w.json));
        assert!(matches!(e, Error::WeightsCorrupt { .. }), "{what}: {e:?}");
        assert!(
            msg.contains("model.json") || msg.contains(".bin"),
            "{what}: {msg}"
        );
    }
}

#[test]
fn load_reports_importer_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (_, w) = float32_model(dir.path());
    std::fs::remove_file(&w.shards[0]).unwrap();
    let err = models::load(&LoadRequest {
        weights: Some(w.json.clone()),
        ..Default::default()
    })
    .err()
    .expect("load should fail");
    let msg = err.to_string();
    assert!(
        !msg.contains('\n') && msg.contains("group1-shard1of2.bin"),
        "{msg}"
    );
}

#[test]
fn wgdepth_import_writes_the_same_tensors_as_safetensors() {
    let dir = tempfile::tempdir().unwrap();
    let (map, w) = float32_model(dir.path());
    let out = dir.path().join("pydnet.safetensors");
    let result = std::process::Command::new(env!("CARGO_BIN_EXE_wgdepth"))
        .args([
            "import",
            w.json.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    assert!(stdout.contains("pydnet from"), "{stdout}");
    let file = weights::WeightFile::load(&out).unwrap();
    assert_eq!(file.meta("arch"), Some("pydnet"));
    for (name, (shape, values)) in &map {
        let (s, v) = file
            .get(
                name,
                &shape
                    .iter()
                    .map(|&d| weights::Dim::Is(d))
                    .collect::<Vec<_>>(),
            )
            .unwrap();
        assert_eq!(&s, shape);
        assert!(
            v.iter()
                .zip(values)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "{name} differs"
        );
    }
}
