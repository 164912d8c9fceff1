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
    // spec/networks.md: PyDNet 9.24 GMAC at 640x384; FastDepth 0.737 GMAC at 224x224 and
    // 3.608 GMAC at 640x384.
    let gmac = |arch, (w, h)| {
        let req = LoadRequest {
            size: Some(Size::new(w, h)),
            ..common::synthetic(arch)
        };
        models::load(&req).unwrap().graph.macs() as f64 / 1e9
    };
    assert!((gmac(pydnet::ARCH, (640, 384)) - 9.24).abs() < 0.005);
    assert!((gmac(fastdepth::ARCH, (224, 224)) - 0.737).abs() < 0.0005);
    assert!((gmac(fastdepth::ARCH, (640, 384)) - 3.608).abs() < 0.0005);
}

#[test]
fn fastdepth_with_the_tiled_pointwise_kernel_matches_cpu() {
    // CPU adapters choose the direct 1x1 kernel; GPUs the tiled one. Run the whole network
    // with the tiled one too, so both are covered wherever the tests run.
    use wgdepth::gpu::GpuOptions;
    use wgdepth::gpu::kernels::pointwise::PointwiseVariant;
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
    // both networks with the GPU path too, so it is covered wherever the tests run.
    use wgdepth::gpu::GpuOptions;
    use wgdepth::gpu::kernels::conv2d::ConvWeightLoads;
    let opts = GpuOptions {
        conv_weights: Some(ConvWeightLoads::PerInvocation),
        ..Default::default()
    };
    for (arch, size, image) in [
        (pydnet::ARCH, Size::new(320, 192), "castle.png"),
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
