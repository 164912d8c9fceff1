//! The `wgdepth` command line: parses the arguments and hands each subcommand to its module
//! under `cli/`; a failure becomes one `error:` line and the error's exit code.

// The command line is native only (clap is not built for wasm32, where the library is used
// from the page: web/), but `cargo test --target wasm32-unknown-unknown` builds this binary.

#[cfg(not(target_arch = "wasm32"))]
mod cli;

#[cfg(not(target_arch = "wasm32"))]
use clap::{Parser, Subcommand};
#[cfg(not(target_arch = "wasm32"))]
use cli::args::AdapterArgs;
#[cfg(not(target_arch = "wasm32"))]
use cli::{bench, eval, exec, photo, run, setup, stream};
use std::process::ExitCode;

#[cfg(not(target_arch = "wasm32"))]
#[derive(Parser)]
#[command(
    name = "wgdepth",
    version,
    about = "Monocular depth (PyDNet, FastDepth) on any GPU through wgpu"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[cfg(not(target_arch = "wasm32"))]
#[derive(Subcommand)]
enum Command {
    /// List GPU adapters, the one wgdepth would use, and its relevant features and limits;
    /// with a MODEL (.onnx), its inputs, outputs, ops, what wgdepth cannot run, and its MACs.
    Info(exec::InfoArgs),
    /// Run any importable ONNX graph on .npy inputs in its own layout (NCHW) and write its
    /// output as .npy.
    Exec(exec::ExecArgs),
    /// Write the graph wgdepth reads from a checkpoint, release folder or TFLite file as an
    /// ONNX file (for onnxruntime or any ONNX engine).
    Export(exec::ExportArgs),
    /// Run a network on one image or array and write the depth map.
    Run(run::RunArgs),
    /// Blur the far side of a photo by its depth, as the seed paper's bokeh filter, on the GPU
    /// after the network (or from a given depth map).
    Bokeh(photo::BokehArgs),
    /// Fit the network's output to points of known depth (RANSAC) and write it in metres.
    Scale(photo::ScaleArgs),
    /// Place a virtual object in the photo at a depth, hidden where the scene is nearer.
    Occlude(photo::OccludeArgs),
    /// Evaluate predictions against ground truth with the standard depth metrics.
    Eval(eval::EvalArgs),
    /// Depth for a stream of raw frames: rgb24 frames of --size on stdin, depth frames on
    /// stdout (for ffmpeg pipes).
    Stream(stream::StreamArgs),
    /// Run many frames, watching memory, wgpu's resource counts and latency drift.
    Soak(bench::SoakArgs),
    /// Benchmark one model: latency, GPU time per kernel, roofline fractions.
    Bench(bench::BenchArgs),
    /// Write a Chrome trace (Perfetto, chrome://tracing) of profiled frames.
    Profile(bench::ProfileArgs),
    /// Measure the adapter's FMA throughput and memory bandwidth.
    Roofline(AdapterArgs),
    /// Convert a trained network (.tflite, or a TF.js model.json with its shards) into a
    /// safetensors checkpoint, after checking it against the network it holds.
    Import(setup::ImportArgs),
    /// Write the deterministic synthetic weights that ship in weights/.
    SynthWeights(setup::SynthWeightsArgs),
    /// List every WGSL kernel (hand-written and generated) and the generated families'
    /// variants; with --dump, write each kernel's complete source for reading and diffing.
    Shaders(setup::ShadersArgs),
}

/// Parses the command line; usage mistakes become one line on stderr and exit code 2.
#[cfg(not(target_arch = "wasm32"))]
fn parse_cli() -> Result<Cli, ExitCode> {
    Cli::try_parse().map_err(|e| {
        use clap::error::ErrorKind;
        if matches!(
            e.kind(),
            ErrorKind::DisplayHelp
                | ErrorKind::DisplayVersion
                | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
        ) {
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        // clap's message up to its first blank line, folded onto one line.
        let text = e.render().to_string();
        let head: Vec<&str> = text
            .lines()
            .take_while(|l| !l.trim().is_empty())
            .map(str::trim)
            .collect();
        eprintln!("{} (see wgdepth --help)", head.join(" "));
        ExitCode::from(2)
    })
}

#[cfg(not(target_arch = "wasm32"))]
fn dispatch(command: &Command) -> wgdepth::Result<()> {
    match command {
        Command::Info(args) => match (&args.model, args.network) {
            (Some(model), _) => exec::info(args, model),
            (None, Some(arch)) => {
                print!("{}", setup::network_info(arch));
                Ok(())
            }
            (None, None) => setup::info(&args.adapter),
        },
        Command::Exec(args) => exec::exec(args),
        Command::Export(args) => exec::export(args),
        Command::Run(args) => run::run(args),
        Command::Bokeh(args) => photo::bokeh(args),
        Command::Scale(args) => photo::scale(args),
        Command::Occlude(args) => photo::occlude(args),
        Command::Eval(args) => eval::eval(args),
        Command::Stream(args) => stream::stream(args),
        Command::Soak(args) => bench::soak(args),
        Command::Bench(args) => bench::bench(args),
        Command::Profile(args) => bench::profile(args),
        Command::Roofline(args) => bench::roofline(args),
        Command::Import(args) => setup::import(args),
        Command::SynthWeights(args) => setup::synth_weights(args),
        Command::Shaders(args) => setup::shaders(args),
    }
}

/// There is no command line in the browser build.
#[cfg(target_arch = "wasm32")]
fn main() -> ExitCode {
    ExitCode::FAILURE
}

#[cfg(not(target_arch = "wasm32"))]
fn main() -> ExitCode {
    // Mesa's Vulkan drivers print "error: XDG_RUNTIME_DIR is invalid or not set" on every
    // device open without it, which reads like a failure; give them the temp directory.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        // SAFETY: nothing else runs yet, so no thread reads the environment meanwhile.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir()) };
    }
    let cli = match parse_cli() {
        Ok(c) => c,
        Err(code) => return code,
    };
    match dispatch(&cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
