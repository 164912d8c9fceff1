//! Whole networks on the GPU against the CPU reference, on the bundled synthetic weights and
//! real photos, at the default sizes and at other sizes, for every decoder variant, plus
//! pruned-style FastDepth checkpoints whose channel counts differ from the reference table.

mod common;

use std::path::Path;

use common::{gpu_matches_cpu, random_tensor};
use wgdepth::Size;
use wgdepth::image_io::load_input;
use wgdepth::models::fastdepth::{self, Channels};
use wgdepth::models::{self, Arch, Head, LoadRequest, Upsample, pydnet};
use wgdepth::rng::Rng;
use wgdepth::weights::{self, StoreDtype, WeightFile};

/// Some 40 layers of f32 sums in a different order on each side: relative 1e-3 plus
/// absolute 1e-4 on outputs of order 1.
const RTOL: f32 = 1e-3;
const ATOL: f32 = 1e-4;

fn photo(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("data/images")
        .join(name)
}

fn check_bundled(
    arch: Arch,
    size: Size,
    head: Option<Head>,
    upsample: Option<Upsample>,
    image: &str,
) {
    let req = LoadRequest {
        size: Some(size),
        head,
        upsample,
        ..common::synthetic(arch)
    };
    let model = models::load(&req).unwrap();
    let input = load_input(&photo(image), size).unwrap();
    let what = format!("{arch} {size} head {} {:?}", model.config.head, upsample);
    gpu_matches_cpu(&what, &model.graph, &input.tensor, RTOL, ATOL);
}

#[test]
fn pydnet_gpu_matches_cpu_at_640x384() {
    check_bundled(pydnet::ARCH, Size::new(640, 384), None, None, "street.png");
}

#[test]
fn pydnet_gpu_matches_cpu_at_320x192_with_sigmoid_heads() {
    check_bundled(
        pydnet::ARCH,
        Size::new(320, 192),
        Some(Head::Sigmoid),
        None,
        "castle.png",
    );
    check_bundled(
        pydnet::ARCH,
        Size::new(128, 256),
        Some(Head::ScaledSigmoid(0.3)),
        None,
        "forest.png",
    );
}

#[test]
fn fastdepth_gpu_matches_cpu_at_224_both_decoders() {
    check_bundled(
        fastdepth::ARCH,
        Size::new(224, 224),
        None,
        Some(Upsample::Nearest),
        "nyu_indoor.png",
    );
    check_bundled(
        fastdepth::ARCH,
        Size::new(224, 224),
        Some(Head::Sigmoid),
        Some(Upsample::Bilinear),
        "nyu_indoor.png",
    );
}

#[test]
fn fastdepth_gpu_matches_cpu_at_320x192_both_decoders() {
    check_bundled(
        fastdepth::ARCH,
        Size::new(320, 192),
        None,
        Some(Upsample::Nearest),
        "table.png",
    );
    check_bundled(
        fastdepth::ARCH,
        Size::new(320, 192),
        None,
        Some(Upsample::Bilinear),
        "table.png",
    );
}

/// A random channel plan in the style of the NetAdapt-pruned release: every layer narrower,
/// with each decoder output that meets a skip equal to its skip source.
fn pruned_channels(rng: &mut Rng) -> Channels {
    let r = Channels::reference();
    let mut encoder = r.encoder;
    for c in encoder.iter_mut() {
        *c = rng.range(3, *c / 4);
    }
    let mut decoder = r.decoder;
    for c in decoder.iter_mut() {
        *c = rng.range(2, *c / 4);
    }
    decoder[1] = encoder[4]; // after decode_conv2 += conv5 (x3)
    decoder[2] = encoder[2]; // after decode_conv3 += conv3 (x2)
    decoder[3] = encoder[0]; // after decode_conv4 += conv1 (x1)
    Channels {
        stem: rng.range(5, 24),
        encoder,
        decoder,
    }
}

#[test]
fn pruned_fastdepth_checkpoints_load_and_match() {
    let mut rng = Rng::new(77);
    for (i, size) in [Size::new(224, 224), Size::new(160, 96)]
        .into_iter()
        .enumerate()
    {
        let ch = pruned_channels(&mut rng);
        let (tensors, meta) = fastdepth::synthetic(&ch, 100 + i as u64);
        let bytes = weights::to_bytes(&tensors, &meta, StoreDtype::F32).unwrap();
        let file = WeightFile::from_bytes(&bytes, "pruned.safetensors").unwrap();
        let (arch, _) = models::detect_arch(&file, None).unwrap();
        let cfg = models::resolve_config(&file, arch, Some(size), None, None).unwrap();
        let graph = models::build_graph(&file, &cfg).unwrap();
        let input = random_tensor(&mut rng, size.h, size.w, 3);
        gpu_matches_cpu(
            &format!("pruned fastdepth {ch:?} at {size}"),
            &graph,
            &input,
            RTOL,
            ATOL,
        );
    }
}

#[test]
fn macs_match_the_spec() {
    // docs/networks.md: PyDNet 9.24 GMAC at 640x384; FastDepth 0.737 GMAC at 224x224 and
    // 3.608 GMAC at 640x384, less 3/4 of its 32 -> 1 head at full size (h * w * 32 MACs),
    // which wgdepth runs before the last nearest upsample: 0.0012 and 0.0059 GMAC.
    let gmac = |arch, (w, h)| {
        let req = LoadRequest {
            size: Some(Size::new(w, h)),
            ..common::synthetic(arch)
        };
        models::load(&req).unwrap().graph.macs() as f64 / 1e9
    };
    assert!((gmac(pydnet::ARCH, (640, 384)) - 9.24).abs() < 0.005);
    let head = |w: usize, h: usize| 0.75 * (w * h * 32) as f64 / 1e9;
    assert!((gmac(fastdepth::ARCH, (224, 224)) - (0.737 - head(224, 224))).abs() < 0.0005);
    assert!((gmac(fastdepth::ARCH, (640, 384)) - (3.608 - head(640, 384))).abs() < 0.0005);
}

#[test]
fn fastdepth_runs_its_head_before_a_nearest_upsample_only() {
    // A nearest upsample commutes with the 1x1 head and its ReLU (it copies pixels), a
    // bilinear one does not (it blends them before the ReLU): the head's map is 112x112
    // under nearest and 224x224 under bilinear, and the output is 224x224x1 either way.
    for (upsample, head_size) in [(Upsample::Nearest, 112), (Upsample::Bilinear, 224)] {
        let req = LoadRequest {
            upsample: Some(upsample),
            ..common::synthetic(fastdepth::ARCH)
        };
        let g = models::load(&req).unwrap().graph;
        let node = |name: &str| {
            let i = g.nodes.iter().position(|n| n.name == name).unwrap();
            (i, g.shape(g.nodes[i].output))
        };
        let (head, shape) = node("decode_conv6.0");
        assert_eq!(
            (shape.h, shape.w, shape.c),
            (head_size, head_size, 1),
            "{upsample:?}"
        );
        let (up, _) = node("decode_conv5/upsample");
        assert_eq!(head < up, upsample == Upsample::Nearest, "{upsample:?}");
        let out = g.shape(g.output);
        assert_eq!((out.h, out.w, out.c), (224, 224, 1), "{upsample:?}");
    }
}

#[test]
fn fastdepth_with_the_tiled_pointwise_kernel_matches_cpu() {
    // CPU adapters choose the direct 1x1 kernel; GPUs the tiled one. Run the whole network
    // with the tiled one too, so both are covered wherever the tests run.
    use wgdepth::gpu::GpuOptions;
    use wgdepth::gpu::PointwiseVariant;
    let req = common::synthetic(fastdepth::ARCH);
    let model = models::load(&req).unwrap();
    let input = load_input(&photo("nyu_indoor.png"), Size::new(224, 224)).unwrap();
    let opts = GpuOptions {
        pointwise: Some(PointwiseVariant::Tiled),
        ..Default::default()
    };
    common::gpu_matches_cpu_with(
        "fastdepth 224 tiled pointwise",
        &model.graph,
        &input.tensor,
        RTOL,
        ATOL,
        opts,
    );
}

#[test]
fn whole_networks_with_per_invocation_weight_loads_match_cpu() {
    // On lavapipe convs default to subgroup weight loads; GPUs use per-invocation loads. Run
    // both networks with the GPU path too, so it is covered wherever the tests run. PyDNet at
    // 192x128: on lavapipe, where every storage load is a loop over the lanes, these loads
    // take 32 s a frame at 640x384 (tests/checksums.rs pins their bits at 320x192).
    use wgdepth::gpu::ConvWeightLoads;
    use wgdepth::gpu::GpuOptions;
    let opts = GpuOptions {
        conv_weights: Some(ConvWeightLoads::PerInvocation),
        ..Default::default()
    };
    for (arch, size, image) in [
        (pydnet::ARCH, Size::new(192, 128), "castle.png"),
        (fastdepth::ARCH, Size::new(224, 224), "nyu_indoor.png"),
    ] {
        let req = LoadRequest {
            size: Some(size),
            ..common::synthetic(arch)
        };
        let model = models::load(&req).unwrap();
        let input = load_input(&photo(image), size).unwrap();
        common::gpu_matches_cpu_with(
            &format!("{arch} per-invocation loads"),
            &model.graph,
            &input.tensor,
            RTOL,
            ATOL,
            opts,
        );
    }
}

#[test]
fn f16_storage_matches_cpu_within_f16_rounding_on_both_kernel_families() {
    // --precision f16: every network kernel reads and writes f16 (inputs, weights, biases and
    // activations rounded to 11 significant bits, 4.9e-4 relative) and sums in f32. Both
    // kernel families, so the px kernels (lavapipe) and the generic ones (GPUs) are covered,
    // on PyDNet v2 and FastDepth (synthetic: every conv shape, depthwise, 1x1, resizes and
    // skip adds) and pydnet-v1 (trained: transposed convs). Tolerance: 1% of the output's
    // maximum per element (a worst case over tens of layers of rounding), and relative RMS
    // under 5e-3; measured on lavapipe, both families alike: PyDNet 7.0e-4, synthetic
    // FastDepth 2.2e-3 (its random weights keep no activation small), pydnet-v1 5.5e-4.
    // Without Winograd (the one-image plan), whose f16 kernels tests/trained.rs runs on the
    // trained networks: each is a compile of tens of seconds on llvmpipe.
    use wgdepth::gpu::{ConvKernel, GpuGraph, GpuOptions, Precision, Workload};
    let Some(ctx) = common::gpu_with_f16() else {
        return;
    };
    for (req, size, image) in [
        (
            common::synthetic(pydnet::ARCH),
            Size::new(192, 128),
            "castle.png",
        ),
        (
            common::synthetic(fastdepth::ARCH),
            Size::new(96, 64),
            "nyu_indoor.png",
        ),
        (
            LoadRequest {
                arch: Some(wgdepth::models::pydnet_v1::ARCH),
                ..Default::default()
            },
            Size::new(256, 192),
            "street.png",
        ),
    ] {
        let model = models::load(&LoadRequest {
            size: Some(size),
            ..req
        })
        .unwrap();
        let input = load_input(&photo(image), size).unwrap().tensor;
        let want = model.graph.run_cpu(&input).unwrap();
        let peak = want.data.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        for family in [ConvKernel::Px4, ConvKernel::Generic] {
            let opts = GpuOptions {
                precision: Precision::F16,
                conv_kernel: Some(family),
                workload: Workload::OneImage,
                ..Default::default()
            };
            let got = GpuGraph::with_options(ctx, &model.graph, opts)
                .unwrap()
                .run(&input)
                .unwrap();
            let what = format!("{} {size} f16 {family:?}", model.config.arch);
            common::assert_close(&what, &got, &want, 0.0, 1e-2 * peak);
            let (d, n) = got
                .data
                .iter()
                .zip(&want.data)
                .fold((0.0, 0.0), |(d, n), (&a, &b)| {
                    (d + ((a - b) as f64).powi(2), n + (b as f64).powi(2))
                });
            let rms = (d / n).sqrt();
            assert!(rms < 5e-3, "{what}: relative RMS {rms:.3e}");
        }
    }
}

#[test]
fn f16_refuses_ops_without_f16_storage_by_name() {
    // The bokeh ops store f32 only: a graph with them fails before running, naming one.
    use wgdepth::gpu::{GpuGraph, GpuOptions, Precision};
    let Some(ctx) = common::gpu_with_f16() else {
        return;
    };
    let mut g = common::load(fastdepth::ARCH, Size::new(96, 64)).graph;
    let opts = wgdepth::bokeh::BokehOptions {
        kernel: 5,
        ..Default::default()
    };
    wgdepth::bokeh::append(
        &mut g,
        Size::new(96, 64),
        wgdepth::models::Larger::Farther,
        &opts,
    )
    .unwrap();
    let opts = GpuOptions {
        precision: Precision::F16,
        ..Default::default()
    };
    let err = GpuGraph::with_options(ctx, &g, opts)
        .err()
        .expect("f16 bokeh must fail");
    let msg = err.to_string();
    assert!(
        msg.contains("--precision f16") && msg.contains("stores f32 only"),
        "{msg}"
    );
}
