//! GPU-side failures come back as errors the caller can act on, and the process goes on.

mod common;

use wgdepth::gpu::GpuGraph;
use wgdepth::graph::Graph;
use wgdepth::ops::{Activation, Padding};
use wgdepth::{Error, Shape, Tensor};

fn small_graph() -> Graph {
    let mut g = Graph::new(Shape { h: 8, w: 8, c: 4 });
    g.conv2d(
        "conv",
        &[Graph::INPUT],
        (3, 3, 8),
        1,
        Padding::Same,
        vec![0.1; 9 * 4 * 8],
        vec![0.0; 8],
        Activation::Relu,
    )
    .unwrap();
    g
}

#[test]
fn a_validation_error_is_an_error_and_the_next_graph_runs() {
    let Some(ctx) = common::gpu() else { return };
    let g = small_graph();
    let x = Tensor::new(8, 8, 4, vec![0.5; 256]);
    let mut broken = GpuGraph::new(ctx, &g).unwrap();
    broken.break_first_dispatch_for_tests();
    match broken.run(&x) {
        Err(Error::Gpu(m)) => {
            assert!(
                m.starts_with("running a frame: the GPU reported a validation error"),
                "{m}"
            );
            assert!(!m.contains('\n'), "{m}");
        }
        other => panic!("expected a GPU error, got {other:?}"),
    }
    // The device and the process go on: a correct graph runs and matches the CPU.
    let good = GpuGraph::new(ctx, &g).unwrap();
    let got = good.run(&x).unwrap();
    common::assert_close("after the error", &got, &g.run_cpu(&x).unwrap(), 1e-4, 1e-5);
}

#[test]
fn an_absurd_tensor_is_refused_before_any_allocation() {
    let Some(ctx) = common::gpu() else { return };
    // 32768 x 32768 x 64 floats: 256 GiB, past every adapter's binding limit.
    let mut g = Graph::new(Shape {
        h: 32768,
        w: 32768,
        c: 64,
    });
    g.pointwise(
        "huge",
        Graph::INPUT,
        64,
        vec![0.0; 64 * 64],
        vec![0.0; 64],
        Activation::None,
    )
    .unwrap();
    match GpuGraph::new(ctx, &g) {
        Err(Error::Gpu(m)) => assert!(m.contains("exceeds the adapter's"), "{m}"),
        Err(e) => panic!("unexpected error {e:?}"),
        Ok(_) => panic!("a 256 GiB tensor was accepted"),
    }
}

#[test]
fn an_allocation_the_device_refuses_is_an_error_and_the_device_goes_on() {
    // A real out-of-memory cannot be forced on lavapipe: llvmpipe allocates lazily, and 40
    // buffers of 2 GiB (80 GiB on this 24 GiB machine) were all accepted when tried. What the
    // device does refuse at once is a buffer past its limits, reported through the same
    // scopes a frame runs in; the device must stay usable after it.
    let Some(ctx) = common::gpu() else { return };
    let size = 1u64 << 40;
    let r = wgdepth::gpu::errors::scoped(&ctx.device, "allocating 1 TiB", || {
        Ok(ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("absurd"),
            size,
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        }))
    });
    match r {
        Err(Error::Gpu(m)) => {
            assert!(m.starts_with("allocating 1 TiB: the GPU reported"), "{m}");
            assert!(!m.contains('\n'), "{m}");
        }
        Err(e) => panic!("unexpected error {e:?}"),
        Ok(_) => panic!("a 1 TiB buffer was accepted"),
    }
    ctx.health.check().unwrap();
    let g = small_graph();
    let x = Tensor::new(8, 8, 4, vec![0.25; 256]);
    let got = GpuGraph::new(ctx, &g).unwrap().run(&x).unwrap();
    common::assert_close(
        "after the refusal",
        &got,
        &g.run_cpu(&x).unwrap(),
        1e-4,
        1e-5,
    );
}
