//! Reproducibility and sharing: the same input gives bit-identical output across frames,
//! across two GPU graphs of one model, across processes, and with two models used from two
//! threads on one device.

mod common;

use common::{tmp, wgdepth_on_any};
use wgdepth::Size;
use wgdepth::gpu::{GpuContext, GpuGraph};
use wgdepth::graph::Graph;
use wgdepth::models::{self, fastdepth, pydnet_v1};

fn assert_send_sync<T: Send + Sync>() {}

#[test]
fn the_shared_types_are_send_and_sync() {
    // A context and its graphs can be shared by threads (wgpu's native handles are); the
    // README says so.
    assert_send_sync::<GpuContext>();
    assert_send_sync::<GpuGraph>();
    assert_send_sync::<Graph>();
    assert_send_sync::<models::LoadedModel>();
}

fn bits(t: &wgdepth::Tensor) -> Vec<u32> {
    t.data.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn frames_graphs_and_threads_agree_bit_for_bit() {
    let Some(ctx) = common::gpu() else { return };
    let a = common::load(pydnet_v1::ARCH, Size::new(256, 192));
    let b = common::load(fastdepth::ARCH, Size::new(160, 128));
    let (xa, xb) = (
        wgdepth::bench::bench_input(&a.graph),
        wgdepth::bench::bench_input(&b.graph),
    );
    let ga = GpuGraph::new(ctx, &a.graph).unwrap();
    let first = bits(&ga.run(&xa).unwrap());
    for frame in 1..4 {
        assert_eq!(bits(&ga.run(&xa).unwrap()), first, "frame {frame}");
    }
    let ga2 = GpuGraph::new(ctx, &a.graph).unwrap();
    assert_eq!(bits(&ga2.run(&xa).unwrap()), first, "a second graph");
    let gb = GpuGraph::new(ctx, &b.graph).unwrap();
    let alone_b = bits(&gb.run(&xb).unwrap());
    // Both models from two threads at once, several frames each.
    std::thread::scope(|s| {
        let ta = s.spawn(|| {
            (0..3)
                .map(|_| bits(&ga.run(&xa).unwrap()))
                .collect::<Vec<_>>()
        });
        let tb = s.spawn(|| {
            (0..3)
                .map(|_| bits(&gb.run(&xb).unwrap()))
                .collect::<Vec<_>>()
        });
        for out in ta.join().unwrap() {
            assert_eq!(out, first, "pydnet-v1 beside fastdepth");
        }
        for out in tb.join().unwrap() {
            assert_eq!(out, alone_b, "fastdepth beside pydnet-v1");
        }
    });
    // One graph from two threads: their frames take turns.
    std::thread::scope(|s| {
        let t: Vec<_> = (0..2)
            .map(|_| s.spawn(|| bits(&ga.run(&xa).unwrap())))
            .collect();
        for h in t {
            assert_eq!(h.join().unwrap(), first, "one graph, two threads");
        }
    });
}

#[test]
fn two_processes_give_the_same_bits() {
    let outs: Vec<Vec<u8>> = (0..2)
        .map(|i| {
            let raw = tmp(&format!("process{i}.npy"));
            let args = vec![
                "run",
                "--model",
                "fastdepth",
                "--input",
                "data/images/nyu_indoor.png",
                "--raw",
                raw.to_str().unwrap(),
            ];
            let (code, _, stderr) = wgdepth_on_any(&args);
            assert_eq!(code, 0, "{stderr}");
            std::fs::read(&raw).unwrap()
        })
        .collect();
    assert_eq!(outs[0], outs[1]);
}
