//! A CI-sized soak: 300 small frames must not grow the process or wgpu's resources after
//! the first tenth (warm-up).

mod common;

use wgdepth::Size;
use wgdepth::bench::soak;
use wgdepth::gpu::GpuOptions;
use wgdepth::models::fastdepth;

/// Resident memory may move by allocator noise; a leak of even 30 KB per frame would pass
/// this over 270 frames.
const RSS_BOUND_KIB: u64 = 8 * 1024;

#[test]
fn three_hundred_frames_do_not_grow() {
    let Some(ctx) = common::gpu() else { return };
    let model = common::load(fastdepth::ARCH, Size::new(64, 64));
    let r = soak::soak(ctx, &model, 300, GpuOptions::default(), |_| {}).unwrap();
    assert_eq!(r.samples.len(), 11, "start and every tenth");
    let (warm, end) = (r.samples[1], r.samples[10]);
    assert_eq!(end.frame, 300);
    assert!(
        end.rss_kib <= warm.rss_kib + RSS_BOUND_KIB,
        "RSS grew from {} to {} KiB after warm-up",
        warm.rss_kib,
        end.rss_kib
    );
    assert_eq!(end.buffers, warm.buffers, "wgpu buffers leaked");
    assert_eq!(end.bind_groups, warm.bind_groups, "bind groups leaked");
    assert!(r.first_ms > 0.0 && r.last_ms > 0.0);
}
