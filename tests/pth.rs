//! PyTorch checkpoints and MonoDepth2 from its release files. The release folders are
//! PyTorch's own files (`tests/data/pth/monodepth2_release.py`), rebuilt here byte for byte
//! from their committed skeletons (SHA-256 checked), so the reader reads what `torch.save`
//! wrote, in both of its formats; the references are PyTorch's outputs.

mod common;

use std::path::{Path, PathBuf};

use wgdepth::Tensor;
use wgdepth::gpu::{GpuOptions, Workload};
use wgdepth::import::pth::{Checkpoint, Entry};
use wgdepth::models::monodepth2::{self, MAX_DEPTH, MIN_DEPTH, STEREO_SCALE_FACTOR};

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/pth");

/// `DIR/FOLDER/NAME.pth` as PyTorch wrote it: the skeleton with each hole filled.
fn rebuilt(folder: &str, name: &str) -> Vec<u8> {
    let base = Path::new(DIR).join(folder).join(name);
    common::unskeleton(
        &base.with_extension("pth.skel"),
        &base.with_extension("pth.json"),
    )
}

/// Release `folder` rebuilt into a fresh folder of that name.
fn release(folder: &str) -> PathBuf {
    let dir = common::tmp(folder);
    std::fs::create_dir_all(&dir).unwrap();
    for name in ["encoder.pth", "depth.pth"] {
        std::fs::write(dir.join(name), rebuilt(folder, name)).unwrap();
    }
    dir
}

/// PyTorch's scale-0 disparity and the input it was given (`fill("input", ...)`, NCHW there).
fn reference(folder: &str, w: usize, h: usize) -> (Tensor, Vec<f32>) {
    let nchw = common::fill("input", 3 * h * w, 0.5, 0.5);
    let hwc = (0..h * w * 3)
        .map(|i| nchw[(i % 3) * h * w + i / 3])
        .collect();
    let (dims, disp) =
        wgdepth::npy::read_f32(&Path::new(DIR).join(format!("{folder}_disp.npy"))).unwrap();
    assert_eq!(dims, [1, 1, h, w]);
    (Tensor::new(h, w, 3, hwc), disp)
}

/// wgdepth's depth read back as the disparity it came from (`disp_to_depth` inverted in f64)
/// within `atol` of PyTorch's, element by element, naming the worst.
fn assert_disp_close(what: &str, depth: &Tensor, want: &[f32], stereo: bool, atol: f64) {
    let k = if stereo { STEREO_SCALE_FACTOR } else { 1.0 } as f64;
    let (lo, hi) = (1.0 / MAX_DEPTH as f64, 1.0 / MIN_DEPTH as f64);
    assert_eq!(depth.data.len(), want.len(), "{what}: size");
    let (mut worst, mut at) = (0.0f64, 0);
    for (i, (&d, &w)) in depth.data.iter().zip(want).enumerate() {
        let disp = (k / d as f64 - lo) / (hi - lo);
        // A NaN counts as the worst.
        let err = (disp - w as f64).abs();
        let err = if err.is_nan() { f64::INFINITY } else { err };
        if err > worst {
            (worst, at) = (err, i);
        }
    }
    let (y, x) = (at / depth.w, at % depth.w);
    assert!(
        worst <= atol,
        "{what}: worst disparity error {worst:.3e} > {atol:e} at index {at} (y {y}, x {x}): depth {}, PyTorch's disparity {}",
        depth.data[at],
        want[at]
    );
    eprintln!("{what}: worst disparity error {worst:.3e}");
}

/// Release `folder` through `models::load` as `--model monodepth2 --weights DIR` loads it, at
/// its training size, against PyTorch's exact (float64) result: within 1e-5 on the CPU and
/// on the GPU as `run` plans it (direct convs), as close as PyTorch's own float32 run (7.8e-6
/// and 8.7e-6 of it); where `frames` is set, also as `bench` and `stream` plan it, whose
/// Winograd F(4x4, 3x3) layers round more (2.2e-5 measured): within 3e-5.
fn matches_pytorch(folder: &str, (w, h): (usize, usize), stereo: bool, frames: bool) {
    let dir = release(folder);
    let r = monodepth2::read_release(&dir).unwrap();
    assert_eq!((r.size.w, r.size.h, r.stereo), (w, h, stereo));
    let req = wgdepth::models::LoadRequest {
        arch: Some(wgdepth::models::imported::MONODEPTH2),
        weights: Some(dir.clone()),
        ..Default::default()
    };
    let loaded = wgdepth::models::load(&req).unwrap();
    assert_eq!((loaded.config.size.w, loaded.config.size.h), (w, h));
    assert_eq!(loaded.metric, stereo);
    let (x, want) = reference(folder, w, h);
    let cpu = loaded.graph.run_cpu(&x).unwrap();
    assert_disp_close(&format!("{folder} on the CPU"), &cpu, &want, stereo, 1e-5);
    let Some(ctx) = common::gpu() else { return };
    let plans = [(Workload::OneImage, 1e-5), (Workload::Frames, 3e-5)];
    for (workload, atol) in &plans[..if frames { 2 } else { 1 }] {
        let opts = GpuOptions {
            workload: *workload,
            ..Default::default()
        };
        let got = wgdepth::gpu::GpuGraph::with_options(ctx, &loaded.graph, opts)
            .unwrap()
            .run(&x)
            .unwrap();
        let what = format!("{folder} on the GPU, planned for {workload}");
        assert_disp_close(&what, &got, &want, stereo, *atol);
    }
}

/// The legacy stream format (PyTorch before 1.6, as the released models were saved), 640x192.
#[test]
fn monodepth2_mono_640x192_legacy_format_matches_pytorch() {
    matches_pytorch("mono_640x192", (640, 192), false, true);
}

/// The zip format (PyTorch 1.6 and later), 1024x320, stereo-trained: depth in metres.
#[test]
fn monodepth2_stereo_1024x320_zip_format_matches_pytorch() {
    matches_pytorch("mono+stereo_1024x320", (1024, 320), true, false);
}

/// Both formats give the same entries: the encoder's tensors, its `height`, `width` and
/// `use_stereo`, batch norms' `num_batches_tracked` as int tensors.
#[test]
fn both_formats_read_the_same_state_dict() {
    let legacy = Checkpoint::parse(&rebuilt("mono_640x192", "encoder.pth"), "legacy").unwrap();
    let zip = Checkpoint::parse(&rebuilt("mono+stereo_1024x320", "encoder.pth"), "zip").unwrap();
    assert_eq!(legacy.entries.len(), zip.entries.len());
    assert_eq!(legacy.entries.len(), 122 + 3);
    for ((a, x), (b, y)) in legacy.entries.iter().zip(&zip.entries) {
        assert_eq!(a, b);
        if !["height", "width", "use_stereo"].contains(&a.as_str()) {
            assert_eq!(x, y, "{a}");
        }
    }
    assert_eq!(legacy.get("height"), Some(&Entry::Int(192)));
    assert_eq!(zip.get("width"), Some(&Entry::Int(1024)));
    assert_eq!(zip.get("use_stereo"), Some(&Entry::Bool(true)));
    let (shape, w) = legacy.tensor("encoder.conv1.weight").unwrap();
    assert_eq!(shape, [64, 3, 7, 7]);
    let scale = (6.0f32 / (3.0 * 49.0)).sqrt();
    assert_eq!(
        w,
        common::fill("encoder.conv1.weight", 64 * 147, scale, 0.0)
    );
    assert!(matches!(
        legacy.get("encoder.bn1.num_batches_tracked"),
        Some(Entry::IntTensor(s, _)) if s.is_empty()
    ));
}

/// `release(folder)` packed as its authors publish it: `FOLDER.zip` holding `FOLDER/*.pth`,
/// deflated, beside the pose networks a release also holds (not read).
fn release_zip(folder: &str) -> PathBuf {
    use std::io::Write;
    let dir = release(folder);
    let path = common::tmp(&format!("{folder}.zip"));
    let mut z = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .compression_level(Some(1));
    for name in ["encoder.pth", "depth.pth", "pose.pth"] {
        z.start_file(format!("{folder}/{name}"), opts).unwrap();
        let bytes = std::fs::read(dir.join(name)).unwrap_or_else(|_| b"not read".to_vec());
        z.write_all(&bytes).unwrap();
    }
    z.finish().unwrap();
    path
}

/// A release's folder, its .zip (from its path and as bytes, as the browser gives it) and its
/// encoder.pth's path load the same graph; `run --model monodepth2` of the .zip writes the
/// graph's output for the same input (a `.npy` at the network's size, so no resize comes
/// between) and names the network and its output; without `--weights` one line says where the
/// release comes from.
#[test]
fn run_reads_the_release_zip_and_its_files() {
    let folder = "mono_640x192";
    let zip = release_zip(folder);
    let (x, _) = reference(folder, 640, 192);
    let input = common::tmp("md2_input.npy");
    std::fs::write(&input, wgdepth::npy::to_bytes(&[x.h, x.w, x.c], &x.data)).unwrap();
    let req = wgdepth::models::LoadRequest {
        arch: Some(wgdepth::models::imported::MONODEPTH2),
        ..Default::default()
    };
    let load = |weights: &Path| {
        wgdepth::models::load(&wgdepth::models::LoadRequest {
            weights: Some(weights.to_path_buf()),
            ..req.clone()
        })
        .unwrap()
        .graph
    };
    let graph = load(&release(folder));
    // The same graph from the .zip, from encoder.pth's path, and (the browser's path) from the
    // .zip's bytes.
    assert!(load(&zip) == graph && load(&release(folder).join("encoder.pth")) == graph);
    let bytes = std::fs::read(&zip).unwrap();
    let from_bytes = wgdepth::models::load_bytes(&bytes, "mono_640x192.zip", &req).unwrap();
    assert!(from_bytes.graph == graph);
    let want = graph.run_cpu(&x).unwrap();
    let raw = common::tmp("md2_raw.npy");
    let (w, i, r) = (zip.display(), input.display(), raw.display());
    let (w, i, r) = (w.to_string(), i.to_string(), r.to_string());
    let args = [
        "run",
        "--model",
        "monodepth2",
        "--weights",
        &w,
        "--input",
        &i,
        "--raw",
        &r,
    ];
    let (code, stdout, stderr) = common::wgdepth_on_any(&args);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("monodepth2") && stdout.contains("at 640x192"),
        "{stdout}"
    );
    assert!(stdout.contains("disp_to_depth(0.1, 100)"), "{stdout}");
    let (dims, got) = wgdepth::npy::read_f32(&raw).unwrap();
    assert_eq!(dims, [192, 640]);
    let got = Tensor::new(192, 640, 1, got);
    common::assert_close("run --weights the .zip", &got, &want, 1e-4, 1e-5);
    let bare = [
        "run",
        "--model",
        "monodepth2",
        "--input",
        "x.png",
        "--raw",
        "x.npy",
    ];
    let (code, _, stderr) = common::wgdepth(&bare);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("monodepth2 is not bundled: bring an official release folder"),
        "{stderr}"
    );
}

/// `bokeh` and `occlude` on a MonoDepth2 release: a stereo-trained one is metric, so
/// `occlude` places an object without `--points`; a mono one is relative and asks for them.
#[test]
fn bokeh_and_occlude_take_the_release() {
    let photo = "data/images/street.png";
    let stereo = release("mono+stereo_1024x320");
    let mono = release("mono_640x192");
    let out = common::tmp("md2_bokeh.png");
    let (s, o) = (stereo.display().to_string(), out.display().to_string());
    // At 320x96, not the release's 1024x320: what is checked here is the path, not the numbers.
    let bokeh = [
        "bokeh",
        "--size",
        "320x96",
        "--model",
        "monodepth2",
        "--weights",
        &s,
        "--input",
        photo,
        "--output",
        &o,
    ];
    let (code, _, stderr) = common::wgdepth_on_any(&bokeh);
    assert_eq!(code, 0, "{stderr}");
    let (pw, ph) =
        image::image_dimensions(Path::new(env!("CARGO_MANIFEST_DIR")).join(photo)).unwrap();
    assert_eq!(image::image_dimensions(&out).unwrap(), (pw, ph));
    let occ = common::tmp("md2_occlude.png");
    let oc = occ.display().to_string();
    let occlude = |weights: &str| {
        common::wgdepth_on_any(&[
            "occlude",
            "--size",
            "320x96",
            "--model",
            "monodepth2",
            "--weights",
            weights,
            "--input",
            photo,
            "--output",
            &oc,
            "--at",
            "200,300",
            "--depth",
            "3",
        ])
    };
    let (code, _, stderr) = occlude(&s);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(image::image_dimensions(&occ).unwrap(), (pw, ph));
    let (code, _, stderr) = occlude(&mono.display().to_string());
    assert_eq!(code, 2);
    assert!(stderr.contains("--points"), "{stderr}");
}

/// Broken and hostile files are one line naming the file and what is wrong, before anything
/// runs; a pickle that would call code is refused by the global's name.
#[test]
fn bad_checkpoints_are_refused_by_name() {
    let good = rebuilt("mono_640x192", "depth.pth");
    let parse = |bytes: &[u8]| {
        Checkpoint::parse(bytes, "depth.pth")
            .unwrap_err()
            .to_string()
    };
    // The pickle of `os.system("true")`: PROTO 2, GLOBAL 'os system', the argument, REDUCE.
    let evil = b"\x80\x02cos\nsystem\nq\x00X\x04\x00\x00\x00trueq\x01\x85q\x02Rq\x03.";
    let e = parse(evil);
    assert!(e.contains("global 'os.system' at byte"), "{e}");
    assert!(e.contains("runs no code from a pickle"), "{e}");
    for cut in [20, 400, good.len() / 2, good.len() - 3] {
        let e = parse(&good[..cut]);
        assert!(
            e.starts_with("weights file 'depth.pth' is not a valid PyTorch checkpoint"),
            "{cut}: {e}"
        );
    }
    let e = parse(b"GIF89a");
    assert!(e.contains("neither a zip archive"), "{e}");
    // A storage count that disagrees with its persistent id (the last storage's count field).
    let zip = rebuilt("mono+stereo_1024x320", "depth.pth");
    assert!(Checkpoint::parse(&zip, "z").is_ok());
    let mut short = good.clone();
    let holes = serde_json::from_slice::<serde_json::Value>(
        &std::fs::read(Path::new(DIR).join("mono_640x192/depth.pth.json")).unwrap(),
    )
    .unwrap();
    let last = holes["holes"].as_array().unwrap().last().unwrap()[0]
        .as_u64()
        .unwrap() as usize;
    short[last - 8] ^= 1;
    let e = parse(&short);
    assert!(e.contains("elements; its persistent id says"), "{e}");
    // A release folder without its decoder.
    let dir = common::tmp("md2_no_decoder");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("encoder.pth"),
        rebuilt("mono_640x192", "encoder.pth"),
    )
    .unwrap();
    let e = monodepth2::read_release(&dir).unwrap_err().to_string();
    assert!(
        e.starts_with("cannot read weights file") && e.contains("depth.pth"),
        "{e}"
    );
    // The decoder given as the encoder: no training size.
    std::fs::write(dir.join("depth.pth"), &good).unwrap();
    std::fs::write(dir.join("encoder.pth"), &good).unwrap();
    let e = monodepth2::read_release(&dir).unwrap_err().to_string();
    assert!(e.contains("entry: not a MonoDepth2 encoder.pth"), "{e}");
}

/// Strided views as PyTorch lays them out, in both formats (`tests/data/pth/fuzz_seeds.py`):
/// `arange(12)` as 3x4 transposed (strides 1, 4) reads column by column; its second row is
/// the storage from offset 4; float16 widens; int64, plain values and nested dicts keep
/// their kinds (a nested dict's entries under `outer.inner`).
#[test]
fn strided_views_read_as_pytorch_lays_them_out() {
    let seeds = concat!(env!("CARGO_MANIFEST_DIR"), "/fuzz/corpus/pth");
    for fmt in ["zip", "legacy"] {
        let ck = Checkpoint::read(&Path::new(seeds).join(format!("views_{fmt}.pth"))).unwrap();
        let t: Vec<f32> = [0, 4, 8, 1, 5, 9, 2, 6, 10, 3, 7, 11]
            .map(|v| v as f32)
            .to_vec();
        assert_eq!(ck.get("t"), Some(&Entry::Tensor(vec![4, 3], t)), "{fmt}");
        let row = vec![4.0, 5.0, 6.0, 7.0];
        assert_eq!(ck.get("row"), Some(&Entry::Tensor(vec![4], row)), "{fmt}");
        let half: Vec<f32> = (0..12).map(|v| v as f32).collect();
        assert_eq!(
            ck.get("half"),
            Some(&Entry::Tensor(vec![3, 4], half)),
            "{fmt}"
        );
        assert_eq!(
            ck.get("ints"),
            Some(&Entry::IntTensor(vec![3], vec![0, 1, 2]))
        );
        assert_eq!(ck.get("n"), Some(&Entry::Int(7)));
        assert_eq!(ck.get("flag"), Some(&Entry::Bool(true)));
        assert_eq!(
            ck.get("nested.w"),
            Some(&Entry::Tensor(vec![2], vec![1.0, 1.0]))
        );
        assert!(ck.tensor("ints").is_err() && ck.tensor("absent").is_err());
    }
}
