//! `wgdepth shaders --compile`: every kernel compiled once on the adapter and timed, apart:
//! the pipeline's creation (WGSL generated where it is, parsed, translated, handed to the
//! driver), then its first dispatch, where llvmpipe compiles the shader, less a second
//! dispatch (what running it costs). One workgroup over placeholder buffers and zeroed
//! parameters, so the kernel's work is next to nothing. With Mesa's shader cache disabled
//! (`MESA_SHADER_CACHE_DISABLE=true`) these are the costs a fresh machine pays.

use web_time::Instant;

use super::context::GpuContext;
use super::launch::{Bind, Launcher, ParamsBytes, record_pass};
use super::shader::{Binding, Kernel, Precision};
use crate::error::Result;

/// One kernel's compile, timed.
#[derive(Clone, Debug)]
pub struct CompileTime {
    /// The kernel.
    pub kernel: &'static str,
    /// Lines of its complete WGSL.
    pub lines: usize,
    /// Creating its pipeline, milliseconds.
    pub create_ms: f64,
    /// Its first dispatch less its second, milliseconds (the driver's compile where it
    /// compiles at first use).
    pub first_dispatch_ms: f64,
}

/// A uniform of `kernel`'s declared layout, all zeros.
struct Zeroed {
    bytes: Vec<u8>,
    name: &'static str,
}

impl ParamsBytes for Zeroed {
    fn bytes(&self) -> &[u8] {
        &self.bytes
    }
    fn layout_name(&self) -> &'static str {
        self.name
    }
}

/// Compiles and times each of `kernels` that `ctx` can run (those that use subgroups need the
/// device's subgroup operations), at f32 storage, calling `each` after each one.
pub fn compile_times(
    ctx: &GpuContext,
    kernels: &[&'static Kernel],
    mut each: impl FnMut(&CompileTime),
) -> Result<Vec<CompileTime>> {
    let subgroups = ctx.features.contains(wgpu::Features::SUBGROUP);
    let output = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("compile output"),
        size: 1024,
        usage: wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    let mut times = Vec::new();
    for &kernel in kernels {
        if kernel.subgroups && !subgroups {
            continue;
        }
        let t = time_one(ctx, kernel, &output)?;
        each(&t);
        times.push(t);
    }
    Ok(times)
}

/// Creates `kernel`'s pipeline on a launcher of its own (so nothing is shared with another
/// kernel) and dispatches it twice.
fn time_one(
    ctx: &GpuContext,
    kernel: &'static Kernel,
    output: &wgpu::Buffer,
) -> Result<CompileTime> {
    let params = Zeroed {
        bytes: vec![0; kernel.params.map_or(16, |p| p.size)],
        name: kernel.params.map_or("", |p| p.name),
    };
    let zeros = [0.0f32; 4];
    let binds: Vec<Bind> = kernel
        .bindings
        .iter()
        .map(|b| match b {
            Binding::Uniform => Bind::Params(&params),
            Binding::Read => Bind::Data(&zeros),
            Binding::ReadWrite => Bind::Buffer(output),
        })
        .collect();
    let mut launcher = Launcher::isolated(ctx, Precision::F32);
    let start = Instant::now();
    let dispatch = launcher.launch(kernel.name, kernel, &[], &binds, [1, 1, 1]);
    let create_ms = start.elapsed().as_secs_f64() * 1e3;
    let run = || -> Result<f64> {
        let start = Instant::now();
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        record_pass(&mut encoder, kernel.name, std::slice::from_ref(&dispatch));
        ctx.queue.submit([encoder.finish()]);
        super::wait_idle(&ctx.device)?;
        Ok(start.elapsed().as_secs_f64() * 1e3)
    };
    let first = run()?;
    let second = run()?;
    Ok(CompileTime {
        kernel: kernel.name,
        lines: kernel.source().lines().count(),
        create_ms,
        first_dispatch_ms: (first - second).max(0.0),
    })
}

/// The table `wgdepth shaders --compile` prints: a row per kernel and the totals.
pub fn table(times: &[CompileTime]) -> String {
    let mut s = format!(
        "{:<32} {:>6} {:>10} {:>15}\n",
        "kernel", "lines", "create ms", "first dispatch"
    );
    for t in times {
        s.push_str(&format!(
            "{:<32} {:>6} {:>10.1} {:>12.1} ms\n",
            t.kernel, t.lines, t.create_ms, t.first_dispatch_ms
        ));
    }
    let create: f64 = times.iter().map(|t| t.create_ms).sum();
    let first: f64 = times.iter().map(|t| t.first_dispatch_ms).sum();
    s.push_str(&format!(
        "{:<32} {:>6} {:>10.1} {:>12.1} ms\n",
        "total",
        times.iter().map(|t| t.lines).sum::<usize>(),
        create,
        first
    ));
    s
}
