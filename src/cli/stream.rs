//! `stream`: depth for raw frames piped through stdin and stdout (e.g. from and to ffmpeg),
//! two frames in flight; the frame codec is the library's [`wgdepth::stream`].

use std::io::Write;

use clap::{Args, ValueEnum};
use web_time::Instant;
use wgdepth::gpu::GpuGraph;
use wgdepth::models;
use wgdepth::stream::{self, FrameEncoding};
use wgdepth::{Error, Result, Tensor};

use super::args::{ModelArgs, parse_choice, with_values};

#[derive(Args)]
pub struct StreamArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// The frames' pixel format.
    #[arg(long, value_enum, default_value_t = FrameFormat::Rgb24)]
    pub format: FrameFormat,
    #[arg(long, value_parser = parse_choice::<FrameEncoding>,
        default_value_t = FrameEncoding::Gray8, help = with_values(
            "What each output frame holds: the raw output (little-endian f32), or 8- or 16-bit \
             grey (near = bright, normalised per frame between its 1st and 99th percentile)",
            FrameEncoding::names(),
        ))]
    pub out: FrameEncoding,
    /// One frame at a time instead of reading and writing while the GPU works.
    #[arg(long)]
    pub no_pipeline: bool,
}

/// `--format`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FrameFormat {
    /// 3 bytes per pixel, R G B, rows top to bottom.
    Rgb24,
}

/// `stream`: frames in until stdin ends (or stdout closes), then a rate line on stderr.
pub fn stream(args: &StreamArgs) -> Result<()> {
    let Some(size) = args.model.size else {
        return Err(Error::argument(
            "--size",
            "--size WxH (the frames' size, which the network runs at) is required",
        ));
    };
    let FrameFormat::Rgb24 = args.format;
    let model = models::load(&args.model.request())?;
    let larger = model.larger;
    let ctx = args.model.device.context()?;
    let gpu = GpuGraph::with_options(&ctx, &model.graph, args.model.gpu_options())?;
    let mut pipeline = gpu.pipeline::<usize>(if args.no_pipeline { 1 } else { 2 });
    let mut stdin = std::io::stdin().lock();
    let mut out = FrameSink {
        stdout: std::io::BufWriter::new(std::io::stdout().lock()),
        encoding: args.out,
        larger,
        written: 0,
    };
    let mut buf = vec![0u8; stream::rgb24_len(size)];
    let t0 = Instant::now();
    let mut frame = 0;
    while stream::read_frame(&mut stdin, &mut buf, frame + 1)? {
        frame += 1;
        let input = stream::decode_rgb24(&buf, size);
        if let Some((_, depth)) = pipeline.submit(&[&input], frame)?
            && !out.emit(&depth)?
        {
            return Ok(());
        }
    }
    while let Some((_, depth)) = pipeline.pop()? {
        if !out.emit(&depth)? {
            return Ok(());
        }
    }
    let secs = t0.elapsed().as_secs_f64();
    eprintln!(
        "{} frames of {} at {size} on {}: {:.2} frames/s{}",
        out.written,
        model.name(),
        ctx.describe(),
        out.written as f64 / secs.max(1e-9),
        if args.no_pipeline {
            ""
        } else {
            ", 2 frames in flight"
        }
    );
    Ok(())
}

/// Where depth frames go, counting them.
struct FrameSink<W: Write> {
    stdout: W,
    encoding: FrameEncoding,
    larger: models::Larger,
    written: usize,
}

impl<W: Write> FrameSink<W> {
    /// Writes one frame; `false` when stdout was closed (the reader went away), which ends
    /// the stream quietly.
    fn emit(&mut self, depth: &Tensor) -> Result<bool> {
        let bytes = stream::encode_frame(depth, self.encoding, self.larger);
        match self
            .stdout
            .write_all(&bytes)
            .and_then(|_| self.stdout.flush())
        {
            Ok(()) => {
                self.written += 1;
                Ok(true)
            }
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(false),
            Err(e) => Err(Error::output("stdout", e)),
        }
    }
}
