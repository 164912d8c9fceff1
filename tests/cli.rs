//! The `wgdepth` binary end to end: the main job on bundled weights and photos, and every kind
//! of bad input, each of which must exit non-zero with one `error:` line, no panic, and no
//! output file left behind.

mod common;

use common::{tmp, wgdepth};

use std::path::Path;
use std::process::Command;

use wgdepth::models::fastdepth::{self, Channels};
use wgdepth::models::pydnet;
use wgdepth::npy;
use wgdepth::weights::{self, StoreDtype};

/// `--cpu` when this machine has no GPU outside CI (where [`common::gpu`] fails instead).
fn device_args() -> Vec<&'static str> {
    if common::gpu().is_some() {
        vec![]
    } else {
        vec!["--cpu"]
    }
}

fn png_size(p: &Path) -> (u32, u32) {
    image::image_dimensions(p).unwrap()
}

#[test]
fn pydnet_runs_on_a_bundled_photo_and_writes_png_and_raw() {
    let (png, raw) = (tmp("pydnet.png"), tmp("pydnet.npy"));
    let mut args = vec![
        "run",
        "--model",
        "pydnet",
        "--input",
        "data/images/street.png",
    ];
    args.extend([
        "--output",
        png.to_str().unwrap(),
        "--raw",
        raw.to_str().unwrap(),
    ]);
    args.extend(device_args());
    let (code, stdout, stderr) = wgdepth(&args);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("pydnet") && stdout.contains("640x384") && stdout.contains("ms"),
        "{stdout}"
    );
    assert_eq!(png_size(&png), (640, 320), "colour map at the photo's size");
    let (shape, values) = npy::read_f32(&raw).unwrap();
    assert_eq!(shape, vec![384, 640], "raw at network resolution");
    let (lo, hi) = values
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    assert!(
        hi > lo && values.iter().all(|v| v.is_finite()),
        "raw map is flat or not finite"
    );
}

#[test]
fn trained_fastdepth_runs_on_the_indoor_photo() {
    let (png, raw) = (tmp("fd.png"), tmp("fd.npy"));
    let mut args = vec![
        "run",
        "--model",
        "fastdepth",
        "--input",
        "data/images/nyu_indoor.png",
        "--output",
        png.to_str().unwrap(),
    ];
    args.extend(["--raw", raw.to_str().unwrap()]);
    args.extend(device_args());
    let (code, stdout, stderr) = wgdepth(&args);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("fastdepth")
            && stdout.contains("224x224")
            && stdout.contains("weights/fastdepth_quant.tflite"),
        "{stdout}"
    );
    assert_eq!(png_size(&png), (224, 224));
    assert_eq!(npy::read_f32(&raw).unwrap().0, vec![224, 224]);
}

#[test]
fn the_default_is_the_trained_pydnet_v1_at_640x448_and_prints_no_mesa_warning() {
    let png = tmp("default.png");
    let mut args = vec![
        "run",
        "--input",
        "data/images/table.png",
        "--output",
        png.to_str().unwrap(),
    ];
    args.extend(device_args());
    // Without XDG_RUNTIME_DIR, as on a fresh machine: Mesa must not print its warning.
    let out = Command::new(env!("CARGO_BIN_EXE_wgdepth"))
        .args(&args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env_remove("XDG_RUNTIME_DIR")
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("XDG_RUNTIME_DIR"), "{stderr}");
    assert!(
        stdout.contains("pydnet-v1 (weights/optimized_pydnet++.tflite via default")
            && stdout.contains("640x448")
            && stdout.contains("bright = nearer"),
        "{stdout}"
    );
    assert_eq!(png_size(&png), (640, 320));
}

#[test]
fn npy_inputs_run_as_given() {
    for (name, shape) in [
        ("hw3.npy", vec![64, 128, 3]),
        ("1hw3.npy", vec![1, 64, 128, 3]),
    ] {
        let input = tmp(name);
        std::fs::write(&input, npy::to_bytes(&shape, &vec![0.5; 64 * 128 * 3])).unwrap();
        let raw = tmp(&format!("out-{name}"));
        let (code, _, stderr) = wgdepth(&[
            "run",
            "--model",
            "pydnet",
            "--size",
            "128x64",
            "--input",
            input.to_str().unwrap(),
            "--raw",
            raw.to_str().unwrap(),
            "--cpu",
        ]);
        assert_eq!(code, 0, "{stderr}");
        assert_eq!(npy::read_f32(&raw).unwrap().0, vec![64, 128]);
    }
}

/// Asserts a failing run: non-zero exit, exactly one line on stderr, starting `error`,
/// containing `needle`, no panic, and `output` not written.
fn assert_fails(args: &[&str], needle: &str, output: &Path) {
    let (code, _, stderr) = wgdepth(args);
    assert_ne!(code, 0, "{args:?} succeeded");
    assert!(
        !stderr.contains("panicked") && !stderr.contains("backtrace"),
        "{args:?} panicked: {stderr}"
    );
    assert_eq!(
        stderr.lines().count(),
        1,
        "{args:?}: not one line: {stderr}"
    );
    assert!(stderr.starts_with("error"), "{args:?}: {stderr}");
    assert!(
        stderr.contains(needle),
        "{args:?}: expected '{needle}' in: {stderr}"
    );
    assert!(
        !output.exists(),
        "{args:?} left {} behind",
        output.display()
    );
}

fn run_args<'a>(input: &'a str, weights: Option<&'a str>, out: &'a Path) -> Vec<&'a str> {
    let mut v = vec![
        "run",
        "--input",
        input,
        "--output",
        out.to_str().unwrap(),
        "--cpu",
    ];
    if let Some(w) = weights {
        v.extend(["--weights", w]);
    }
    v
}

#[test]
fn bad_inputs_fail_with_one_line() {
    let out = tmp("never.png");
    let photo = "data/images/nyu_indoor.png";
    assert_fails(
        &run_args("no/such/photo.png", None, &out),
        "input 'no/such/photo.png' does not exist",
        &out,
    );

    let text = tmp("not_an_image.png");
    std::fs::write(&text, "hello, I am text").unwrap();
    assert_fails(
        &run_args(text.to_str().unwrap(), None, &out),
        "is not a readable PNG or JPEG image",
        &out,
    );

    let wrong_shape = tmp("wrong_shape.npy");
    std::fs::write(
        &wrong_shape,
        npy::to_bytes(&[224, 224], &vec![0.0; 224 * 224]),
    )
    .unwrap();
    let mut a = run_args(wrong_shape.to_str().unwrap(), None, &out);
    a.extend(["--model", "fastdepth"]);
    assert_fails(&a, "has shape [224, 224]; expected [224, 224, 3]", &out);

    // An array runs at its own size unless --size says otherwise.
    let wrong_size = tmp("wrong_size.npy");
    std::fs::write(
        &wrong_size,
        npy::to_bytes(&[32, 32, 3], &vec![0.0; 32 * 32 * 3]),
    )
    .unwrap();
    let mut a = run_args(wrong_size.to_str().unwrap(), None, &out);
    a.extend(["--model", "fastdepth", "--size", "224x224"]);
    assert_fails(&a, "is 32x32 (HxW) but the network runs at 224x224", &out);
    let mut a = run_args(wrong_size.to_str().unwrap(), None, &out);
    a.extend(["--model", "pydnet"]);
    assert_fails(
        &a,
        "--size 32x32 is invalid for pydnet: width and height must be positive multiples of 64",
        &out,
    );

    // An int32 array: the same header layout with '<i4'.
    let i32_npy = tmp("i32.npy");
    let mut bytes = npy::to_bytes(&[224, 224, 3], &vec![0.0; 224 * 224 * 3]);
    let at = bytes.windows(4).position(|w| w == b"<f4'").unwrap();
    bytes[at + 1] = b'i';
    std::fs::write(&i32_npy, bytes).unwrap();
    let mut a = run_args(i32_npy.to_str().unwrap(), None, &out);
    a.extend(["--model", "fastdepth"]);
    assert_fails(
        &a,
        "dtype '<i4'; expected float32 ('<f4') or float64 ('<f8')",
        &out,
    );

    let bad_ext = tmp("depth.bmp");
    assert_fails(
        &run_args(photo, None, &bad_ext),
        "must end in .png, .jpg or .jpeg",
        &bad_ext,
    );

    let mut a = run_args(photo, None, &out);
    a.extend(["--model", "pydnet", "--size", "640x380"]);
    assert_fails(
        &a,
        "--size 640x380 is invalid for pydnet: width and height must be positive multiples of 64",
        &out,
    );
    // A size typed by mistake is refused before anything that size is allocated.
    let mut a = run_args(photo, None, &out);
    a.extend(["--model", "pydnet", "--size", "64000x64000"]);
    assert_fails(
        &a,
        "--size 64000x64000 is too large: wgdepth runs networks at up to 8192 pixels a side",
        &out,
    );
    let mut a = run_args(photo, None, &out);
    a.extend(["--size", "big"]);
    assert_fails(&a, "'big' is not WIDTHxHEIGHT", &out);
    let mut a = run_args(photo, None, &out);
    a.extend(["--head", "tanh"]);
    assert_fails(&a, "unknown head 'tanh'", &out);
    assert_fails(&["run", "--output", out.to_str().unwrap()], "--input", &out);
}

#[test]
fn bad_checkpoints_fail_with_one_line() {
    let out = tmp("never2.png");
    let photo = "data/images/nyu_indoor.png";
    let (t, m) = pydnet::ARCH.synthetic_weights(11);
    let good = weights::to_bytes(&t, &m, StoreDtype::F16).unwrap();

    assert_fails(
        &run_args(photo, Some("no/such.safetensors"), &out),
        "cannot read weights file 'no/such.safetensors'",
        &out,
    );

    let truncated = tmp("truncated.safetensors");
    std::fs::write(&truncated, &good[..good.len() - 1000]).unwrap();
    assert_fails(
        &run_args(photo, Some(truncated.to_str().unwrap()), &out),
        "truncated",
        &out,
    );

    let corrupt = tmp("corrupt.safetensors");
    std::fs::write(&corrupt, b"this is not a safetensors file at all").unwrap();
    assert_fails(
        &run_args(photo, Some(corrupt.to_str().unwrap()), &out),
        "is not a valid safetensors file",
        &out,
    );

    let mut missing = t.clone();
    missing.remove("decoder/L2/upsampler/bilinear_upsampling_by_convolution/weights");
    let p = tmp("missing.safetensors");
    std::fs::write(
        &p,
        weights::to_bytes(&missing, &m, StoreDtype::F16).unwrap(),
    )
    .unwrap();
    assert_fails(
        &run_args(photo, Some(p.to_str().unwrap()), &out),
        "missing tensor 'decoder/L2/upsampler/bilinear_upsampling_by_convolution/weights'",
        &out,
    );

    let mut wrong = t.clone();
    wrong.insert("encoder/conv1b/biases".into(), (vec![15], vec![0.0; 15]));
    let p = tmp("wrong.safetensors");
    std::fs::write(&p, weights::to_bytes(&wrong, &m, StoreDtype::F16).unwrap()).unwrap();
    assert_fails(
        &run_args(photo, Some(p.to_str().unwrap()), &out),
        "tensor 'encoder/conv1b/biases' has shape [15], expected [16]",
        &out,
    );

    let mut ch = Channels::reference();
    ch.decoder[3] = 48;
    let (ft, fm) = fastdepth::synthetic(&ch, 3);
    let p = tmp("skip.safetensors");
    std::fs::write(&p, weights::to_bytes(&ft, &fm, StoreDtype::F16).unwrap()).unwrap();
    assert_fails(
        &run_args(photo, Some(p.to_str().unwrap()), &out),
        "skip add after decode_conv4",
        &out,
    );
}

#[test]
fn no_adapter_and_unknown_adapter_are_clear_errors() {
    // No Vulkan driver at all: the error says how to get lavapipe.
    let out = Command::new(env!("CARGO_BIN_EXE_wgdepth"))
        .args(["info"])
        .env("VK_ICD_FILENAMES", "/nonexistent.json")
        .env("VK_DRIVER_FILES", "/nonexistent.json")
        .env("WGPU_BACKEND", "vulkan")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(0));
    assert!(
        stderr.contains("no GPU adapter found") && stderr.contains("mesa-vulkan-drivers"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");

    let out = tmp("never3.png");
    assert_fails(
        &[
            "run",
            "--input",
            "data/images/nyu_indoor.png",
            "--output",
            out.to_str().unwrap(),
            "--adapter",
            "no-such-gpu-9000",
        ],
        "no adapter matches 'no-such-gpu-9000'",
        &out,
    );
}

#[test]
fn jpeg_inputs_and_outputs_work() {
    // A JPEG made from a bundled photo, run through FastDepth on the CPU reference.
    let rgb = image::open("data/images/castle.png").unwrap().to_rgb8();
    let jpg = tmp("castle.jpg");
    rgb.save(&jpg).unwrap();
    let out = tmp("castle_depth.jpg");
    let (code, _, stderr) = wgdepth(&[
        "run",
        "--input",
        jpg.to_str().unwrap(),
        "--output",
        out.to_str().unwrap(),
        "--cpu",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(image::image_dimensions(&out).unwrap(), (640, 320));
}

#[test]
fn model_flag_that_contradicts_the_file_says_what_the_file_is() {
    let out = tmp("never4.png");
    let pydnet = wgdepth::models::bundled_weights_path(wgdepth::models::pydnet::ARCH);
    let mut a = run_args(
        "data/images/nyu_indoor.png",
        Some(pydnet.to_str().unwrap()),
        &out,
    );
    a.extend(["--model", "fastdepth"]);
    assert_fails(
        &a,
        "missing tensor 'conv0.0.weight' (the file looks like pydnet by its metadata",
        &out,
    );
}

/// `info --model M`: each network's size rule, output sense and where its weights come from,
/// bundled or the official file a user brings.
#[test]
fn info_names_each_networks_sizes_and_weights() {
    let lines = [
        (
            "fastdepth",
            "size         default 224x224, multiples of 32\noutput       depth in metres, larger = farther\nweights      bundled, trained: weights/fastdepth_quant.tflite\n",
        ),
        (
            "pydnet",
            "weights      bundled, synthetic: weights/pydnet_synthetic.safetensors\n",
        ),
        (
            "midas-small",
            "size         default the file's; where it leaves it free, the photo fitted to 256x256 in multiples of 32 (MiDaS's upper_bound resize), 256x256 without a photo, multiples of 32\n",
        ),
        (
            "monodepth2",
            "size         default the release's training size (encoder.pth's width and height: 640x192 or 1024x320), multiples of 32\noutput       depth from disp_to_depth(0.1, 100)",
        ),
        (
            "dsnet",
            "size         default 640x192 (the authors' single_inference.py), multiples of 32\noutput       relative inverse depth",
        ),
    ];
    for (model, want) in lines {
        let (code, stdout, stderr) = wgdepth(&["info", "--model", model]);
        assert_eq!(code, 0, "{stderr}");
        assert!(
            stdout.starts_with(&format!("network      {model}\n")),
            "{stdout}"
        );
        assert!(stdout.contains(want), "{model}: {stdout}");
    }
    let (_, stdout, _) = wgdepth(&["info", "--model", "midas-small"]);
    assert!(
        stdout.contains("weights      not bundled: bring the official midas_v21_small_256.onnx")
            && stdout.contains("MIT License"),
        "{stdout}"
    );
    let (_, stdout, _) = wgdepth(&["info", "--model", "monodepth2"]);
    assert!(
        stdout.contains("github.com/nianticlabs/monodepth2")
            && stdout.contains("non-commercial use only"),
        "{stdout}"
    );
    let (_, stdout, _) = wgdepth(&["info", "--model", "dsnet"]);
    assert!(
        stdout.contains("github.com/CVLAB-Unibo/omeganet") && stdout.contains("Apache License 2.0"),
        "{stdout}"
    );
    let (code, _, stderr) = wgdepth(&["info", "--model", "midas"]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains(
            "pydnet-v1, pydnet, fastdepth, pydnet-kitti, midas-small, monodepth2 or dsnet"
        ),
        "{stderr}"
    );
}

#[test]
fn usage_mistakes_exit_2_and_other_errors_exit_1() {
    let out = tmp("never5.png");
    let photo = "data/images/nyu_indoor.png";
    let mut a = run_args(photo, None, &out);
    a.extend(["--size", "100x100"]);
    assert_eq!(wgdepth(&a).0, 2, "invalid --size value");
    let a = run_args(photo, Some("no/such.safetensors"), &out);
    assert_eq!(wgdepth(&a).0, 1, "unreadable weights");
}

#[test]
fn a_folder_of_20_frames_matches_20_single_runs_and_names_the_bad_one() {
    let dir = tmp("frames");
    std::fs::create_dir_all(&dir).unwrap();
    // 19 frames cut from the bundled photos at different offsets and sizes, and one corrupt.
    let photos = ["castle", "forest", "street", "table"];
    for i in 0..19 {
        let img = image::open(format!("data/images/{}.png", photos[i % 4])).unwrap();
        let crop = img.crop_imm(8 * i as u32, 4 * i as u32, 300 + 4 * i as u32, 200);
        crop.to_rgb8()
            .save(dir.join(format!("frame{i:02}.png")))
            .unwrap();
    }
    std::fs::write(dir.join("frame19.png"), b"not a png").unwrap();
    let (out, raw) = (tmp("frames_out"), tmp("frames_raw"));
    let mut args = vec![
        "run",
        "--model",
        "fastdepth",
        "--input",
        dir.to_str().unwrap(),
        "--output-dir",
        out.to_str().unwrap(),
        "--raw-dir",
        raw.to_str().unwrap(),
    ];
    args.extend(device_args());
    let (code, stdout, stderr) = wgdepth(&args);
    assert_ne!(code, 0, "a failed frame must fail the run");
    assert!(
        stderr.contains("frame19.png' is not a readable PNG"),
        "{stderr}"
    );
    assert!(
        stderr.contains("had 1 of 20 images that failed"),
        "{stderr}"
    );
    assert!(stdout.contains("19 of 20 frames"), "{stdout}");
    for i in 0..19 {
        let name = format!("frame{i:02}");
        let single = tmp(&format!("{name}_single.npy"));
        let mut one = vec!["run", "--model", "fastdepth", "--input"];
        let input = dir.join(format!("{name}.png"));
        one.push(input.to_str().unwrap());
        one.extend(["--raw", single.to_str().unwrap()]);
        one.extend(device_args());
        let (code, _, stderr) = wgdepth(&one);
        assert_eq!(code, 0, "{stderr}");
        let (a, b) = (
            npy::read_f32(&raw.join(format!("{name}.npy"))).unwrap(),
            npy::read_f32(&single).unwrap(),
        );
        assert_eq!(a.0, b.0);
        assert!(
            a.1.iter()
                .zip(&b.1)
                .all(|(x, y)| x.to_bits() == y.to_bits()),
            "{name}: the folder run differs from the single run"
        );
        assert!(out.join(format!("{name}.png")).exists());
    }
    assert!(!raw.join("frame19.npy").exists());
}

#[test]
fn stream_pipes_frames_like_single_runs() {
    use std::io::Write;
    let (w, h, n) = (96usize, 64usize, 6usize);
    let mut rng = wgdepth::rng::Rng::new(12);
    let frames: Vec<u8> = (0..w * h * 3 * n).map(|_| rng.next_u64() as u8).collect();
    let run_stream = |bytes: &[u8], extra: &[&str]| {
        let mut args = vec!["stream", "--model", "fastdepth", "--size", "96x64"];
        args.extend(extra);
        let mut child = Command::new(env!("CARGO_BIN_EXE_wgdepth"))
            .args(&args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let mut stdin = child.stdin.take().unwrap();
        let data = bytes.to_vec();
        let writer = std::thread::spawn(move || {
            let _ = stdin.write_all(&data);
        });
        let out = child.wait_with_output().unwrap();
        writer.join().unwrap();
        out
    };
    let Some(_) = common::gpu() else { return };
    for extra in [
        &["--out", "raw-f32"][..],
        &["--out", "raw-f32", "--no-pipeline"][..],
    ] {
        let out = run_stream(&frames, extra);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(out.stdout.len(), n * w * h * 4, "{extra:?}: frame count");
        for k in 0..n {
            // The same frame as an .npy input to a single run.
            let pixels: Vec<f32> = frames[k * w * h * 3..(k + 1) * w * h * 3]
                .iter()
                .map(|&b| b as f32 / 255.0)
                .collect();
            let input = tmp(&format!("frame{k}.npy"));
            std::fs::write(&input, npy::to_bytes(&[h, w, 3], &pixels)).unwrap();
            let raw = tmp(&format!("frame{k}_out.npy"));
            let (code, _, stderr) = wgdepth(&[
                "run",
                "--model",
                "fastdepth",
                "--input",
                input.to_str().unwrap(),
                "--raw",
                raw.to_str().unwrap(),
            ]);
            assert_eq!(code, 0, "{stderr}");
            let (_, want) = npy::read_f32(&raw).unwrap();
            let got: Vec<f32> = out.stdout[k * w * h * 4..(k + 1) * w * h * 4]
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            assert!(
                got.iter()
                    .zip(&want)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{extra:?}: frame {k} differs from its single run"
            );
        }
    }
    // Grey frames: one byte per pixel; a short last frame is an error naming it.
    let out = run_stream(&frames, &[]);
    assert_eq!(out.stdout.len(), n * w * h);
    let out = run_stream(&frames[..frames.len() - 10], &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains(&format!("ends inside frame {n}")),
        "{stderr}"
    );
}
