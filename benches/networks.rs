//! Each whole network at its default size, end to end (upload, every dispatch, readback,
//! which waits for the GPU), on the default adapter or `WGDEPTH_ADAPTER`.

use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use wgdepth::bench::{bench_context, bench_input};
use wgdepth::gpu::GpuGraph;
use wgdepth::models::{self, Arch, LoadRequest};

fn networks(c: &mut Criterion) {
    let Some(ctx) = bench_context() else { return };
    let mut group = c.benchmark_group("networks");
    for arch in Arch::ALL {
        let model = models::load(&LoadRequest {
            arch: Some(arch),
            ..Default::default()
        })
        .unwrap();
        let gpu = GpuGraph::new(&ctx, &model.graph).unwrap();
        let input = bench_input(&model.graph);
        let size = model.config.size;
        group.bench_function(format!("{arch} {size}"), |b| {
            b.iter(|| gpu.run(&input).unwrap())
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(10));
    targets = networks
}
criterion_main!(benches);
