//! Per-dispatch GPU timing with the adapter's timestamp queries: our own small query pool
//! rather than `wgpu-profiler`, because the engine already knows its flat list of dispatches
//! and needs exactly one start/end pair per dispatch mapped back to a layer, nothing more.
//! Profiling is opt-in: [`super::GpuGraph::run`] never touches any of this.

use crate::error::Result;

/// How dispatches are timed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TimingMode {
    /// One compute pass, a timestamp written between dispatches (TIMESTAMP_QUERY_INSIDE_PASSES).
    InsidePass,
    /// One compute pass per dispatch, timestamps at pass start and end (TIMESTAMP_QUERY).
    PassPerKernel,
    /// No timestamp support: only whole-submission CPU timing is available.
    CpuOnly,
}

impl TimingMode {
    /// The best mode `features` allow.
    pub fn best(features: wgpu::Features) -> Self {
        if features.contains(
            wgpu::Features::TIMESTAMP_QUERY | wgpu::Features::TIMESTAMP_QUERY_INSIDE_PASSES,
        ) {
            TimingMode::InsidePass
        } else if features.contains(wgpu::Features::TIMESTAMP_QUERY) {
            TimingMode::PassPerKernel
        } else {
            TimingMode::CpuOnly
        }
    }

    /// A short description for reports.
    pub fn describe(self) -> &'static str {
        match self {
            TimingMode::InsidePass => "GPU timestamps between dispatches in one pass",
            TimingMode::PassPerKernel => "GPU timestamps around one pass per dispatch",
            TimingMode::CpuOnly => {
                "no GPU timestamps on this adapter: whole-submission CPU timing only"
            }
        }
    }
}

/// GPU times of one frame.
#[derive(Clone, Debug, Default)]
pub struct FrameTiming {
    /// Nanoseconds of each dispatch, in execution order.
    pub kernels_ns: Vec<f64>,
    /// Nanoseconds from the first dispatch's start to the last one's end.
    pub frame_ns: f64,
}

/// The query pool for one graph's dispatches.
pub struct Profiler {
    mode: TimingMode,
    dispatches: usize,
    /// Timestamps written per frame.
    count: usize,
    query_set: Option<wgpu::QuerySet>,
    resolve: Option<wgpu::Buffer>,
    readback: Option<wgpu::Buffer>,
    period_ns: f64,
}

impl Profiler {
    /// A pool for `dispatches` launches in `mode` (which the device must support).
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        dispatches: usize,
        mode: TimingMode,
    ) -> Self {
        let count = match mode {
            TimingMode::InsidePass => dispatches + 1,
            TimingMode::PassPerKernel => 2 * dispatches,
            TimingMode::CpuOnly => 0,
        } as u32;
        if count == 0 {
            return Profiler {
                mode,
                dispatches,
                count: 0,
                query_set: None,
                resolve: None,
                readback: None,
                period_ns: 1.0,
            };
        }
        let query_set = device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("kernel timestamps"),
            ty: wgpu::QueryType::Timestamp,
            count,
        });
        let bytes = count as u64 * 8;
        let resolve = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("timestamp resolve"),
            size: bytes,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("timestamp readback"),
            size: bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Profiler {
            mode,
            dispatches,
            count: count as usize,
            query_set: Some(query_set),
            resolve: Some(resolve),
            readback: Some(readback),
            period_ns: queue.get_timestamp_period() as f64,
        }
    }

    /// The timing mode.
    pub fn mode(&self) -> TimingMode {
        self.mode
    }

    /// Records `dispatches` (the graph's, in order) with timestamps, then resolves them.
    pub fn encode(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        dispatches: &[super::launch::Dispatch],
    ) {
        assert_eq!(
            dispatches.len(),
            self.dispatches,
            "profiler sized for another graph"
        );
        let qs = self.query_set.as_ref();
        match (self.mode, qs) {
            (TimingMode::InsidePass, Some(qs)) => {
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("inference (profiled)"),
                    timestamp_writes: None,
                });
                for (i, d) in dispatches.iter().enumerate() {
                    pass.write_timestamp(qs, i as u32);
                    d.record(&mut pass);
                }
                pass.write_timestamp(qs, dispatches.len() as u32);
            }
            (TimingMode::PassPerKernel, Some(qs)) => {
                for (i, d) in dispatches.iter().enumerate() {
                    let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                        label: Some(&d.name),
                        timestamp_writes: Some(wgpu::ComputePassTimestampWrites {
                            query_set: qs,
                            beginning_of_pass_write_index: Some(2 * i as u32),
                            end_of_pass_write_index: Some(2 * i as u32 + 1),
                        }),
                    });
                    d.record(&mut pass);
                }
            }
            _ => super::launch::record_pass(encoder, "inference", dispatches),
        }
        if let (Some(qs), Some(resolve), Some(readback)) = (qs, &self.resolve, &self.readback) {
            encoder.resolve_query_set(qs, 0..self.count as u32, resolve, 0);
            encoder.copy_buffer_to_buffer(resolve, 0, readback, 0, self.count as u64 * 8);
        }
    }

    /// Maps the timestamps of the last submitted frame (after the device was polled to
    /// completion) and converts them to nanoseconds. `None` in CPU-only mode.
    pub fn read(&self, device: &wgpu::Device) -> Result<Option<FrameTiming>> {
        let Some(readback) = &self.readback else {
            return Ok(None);
        };
        let n = self.dispatches;
        let ticks: Vec<u64> = pollster::block_on(super::read_buffer_async(
            device,
            readback,
            self.count,
            "the timestamps",
            None,
        ))?;
        let ns = |a: u64, b: u64| b.saturating_sub(a) as f64 * self.period_ns;
        let timing = match self.mode {
            TimingMode::InsidePass => FrameTiming {
                kernels_ns: (0..n).map(|i| ns(ticks[i], ticks[i + 1])).collect(),
                frame_ns: ns(ticks[0], ticks[n]),
            },
            _ => FrameTiming {
                kernels_ns: (0..n).map(|i| ns(ticks[2 * i], ticks[2 * i + 1])).collect(),
                frame_ns: ns(ticks[0], ticks[2 * n - 1]),
            },
        };
        Ok(Some(timing))
    }
}
