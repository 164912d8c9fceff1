//! Pins each network's output on a bundled photo, bit for bit: the CPU reference everywhere,
//! and every GPU kernel variant on the lavapipe build CI installs (other adapters sum in other
//! orders, so only the CPU values bind there). The values were computed before the op and
//! model redesign of issue 7, so a refactor that changes any bit of either network fails here.
//! PyDNet's per-invocation weight loads (the generic kernel real GPUs run, 32 s a frame at
//! 640x384 on lavapipe, where every storage load is a loop over the lanes) are pinned at
//! 320x192 instead (issue 25), computed by the kernels whose 640x384 output still equalled
//! its pin of issue 7, 0xdf3c_6c61_6923_ef09; their 1x1 variant is not pinned on PyDNet,
//! which has no 1x1 convs, so it ran the same dispatches and gave the same value.

mod common;

use std::path::Path;

use wgdepth::Size;
use wgdepth::Tensor;
use wgdepth::gpu::ConvWeightLoads;
use wgdepth::gpu::GpuOptions;
use wgdepth::gpu::PointwiseVariant;
use wgdepth::image_io::load_input;
use wgdepth::models::{self, LoadRequest};

/// The adapter whose GPU outputs are pinned (Mesa 22.3.6 on this machine kind and in CI).
const PINNED_ADAPTER: &str = "llvmpipe (LLVM 15.0.6, 256 bits)";

/// FNV-1a over the f32 bit patterns: any changed bit changes it.
fn checksum(t: &Tensor) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in &t.data {
        for b in v.to_bits().to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

struct Pinned {
    model: &'static str,
    image: &'static str,
    cpu: u64,
    /// (conv weight loads, 1x1 kernel, input size where not the default, checksum) on
    /// [`PINNED_ADAPTER`].
    gpu: &'static [(ConvWeightLoads, PointwiseVariant, Option<Size>, u64)],
}

const PINNED: [Pinned; 2] = [
    Pinned {
        model: "pydnet",
        image: "street.png",
        cpu: 0x8470_b96f_1e6b_b3c1,
        gpu: &[
            // lavapipe's default: subgroup loads, which sum in the reference's order.
            (
                ConvWeightLoads::Subgroup,
                PointwiseVariant::Direct,
                None,
                0x8470_b96f_1e6b_b3c1,
            ),
            (
                ConvWeightLoads::PerInvocation,
                PointwiseVariant::Direct,
                Some(Size::new(320, 192)),
                0xbe4a_701e_e2d4_28ba,
            ),
        ],
    },
    Pinned {
        model: "fastdepth",
        image: "nyu_indoor.png",
        cpu: 0x14c7_3469_6ec3_d44d,
        gpu: &[
            (
                ConvWeightLoads::Subgroup,
                PointwiseVariant::Direct,
                None,
                0x14c7_3469_6ec3_d44d,
            ),
            (
                ConvWeightLoads::PerInvocation,
                PointwiseVariant::Direct,
                None,
                0x7b71_6fe8_a868_89f5,
            ),
            (
                ConvWeightLoads::Subgroup,
                PointwiseVariant::Tiled,
                None,
                0x539b_e9d4_8efc_4cad,
            ),
        ],
    },
];

/// `p.model` on its synthetic weights at `size` (its default where `None`) and the photo
/// resized to it.
fn model_and_photo(p: &Pinned, size: Option<Size>) -> (models::LoadedModel, Tensor) {
    let req = LoadRequest {
        size,
        ..common::synthetic(p.model.parse().unwrap())
    };
    let m = models::load(&req).unwrap();
    let photo = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("data/images")
        .join(p.image);
    let input = load_input(&photo, m.config.size).unwrap().tensor;
    (m, input)
}

#[test]
fn pydnet_outputs_are_bit_for_bit_what_they_were() {
    outputs_are_what_they_were(&PINNED[0]);
}

#[test]
fn fastdepth_outputs_are_bit_for_bit_what_they_were() {
    outputs_are_what_they_were(&PINNED[1]);
}

/// `p`'s CPU output, and on [`PINNED_ADAPTER`] each pinned GPU variant's, against the pins.
fn outputs_are_what_they_were(p: &Pinned) {
    let (m, input) = model_and_photo(p, None);
    let cpu = checksum(&m.graph.run_cpu(&input).unwrap());
    assert_eq!(cpu, p.cpu, "{} CPU reference: {cpu:#018x}", p.model);
    let Some(ctx) = common::gpu() else { return };
    if ctx.info.name != PINNED_ADAPTER {
        eprintln!(
            "{}: GPU checksums are pinned on {PINNED_ADAPTER} only",
            ctx.describe()
        );
        return;
    }
    for &(conv_weights, pointwise, size, want) in p.gpu {
        let other = size.map(|s| model_and_photo(p, Some(s)));
        let (m, input) = other.as_ref().map_or((&m, &input), |(m, x)| (m, x));
        // The kernels as they were: the px convs (issue 9) sum in another order.
        let opts = GpuOptions {
            conv_weights: Some(conv_weights),
            pointwise: Some(pointwise),
            conv_kernel: Some(wgdepth::gpu::ConvKernel::Generic),
            ..Default::default()
        };
        let g = wgdepth::gpu::GpuGraph::with_options(ctx, &m.graph, opts).unwrap();
        let got = checksum(&g.run(input).unwrap());
        assert_eq!(
            got, want,
            "{} GPU {conv_weights:?} {pointwise:?} at {}: {got:#018x}",
            p.model, m.config.size
        );
    }
}
