//! Getting set up: `info` (the adapters there are and the one wgdepth would use), `import`
//! (a trained network into a checked safetensors checkpoint), `synth-weights` (the
//! deterministic synthetic weights that ship in weights/) and `shaders` (every kernel's
//! WGSL, the generated ones included).

use std::path::{Path, PathBuf};

use clap::Args;
use wgdepth::gpu::context;
use wgdepth::models::{self, Arch};
use wgdepth::output::write_atomically;
use wgdepth::weights::{self, StoreDtype};
use wgdepth::{Error, Result, synth};

use super::args::{AdapterArgs, parse_arch};

#[derive(Args)]
pub struct ImportArgs {
    /// The .tflite file or TF.js model.json.
    pub input: PathBuf,
    /// The safetensors file to write.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Args)]
pub struct SynthWeightsArgs {
    /// Which network's weights (default: every network).
    #[arg(long, value_parser = parse_arch)]
    pub model: Option<Arch>,
    /// Output directory.
    #[arg(long, default_value = "weights")]
    pub out_dir: PathBuf,
    /// Random seed.
    #[arg(long, default_value_t = synth::DEFAULT_SEED)]
    pub seed: u64,
}

#[derive(Args)]
pub struct ShadersArgs {
    /// Write every kernel's complete WGSL here (NAME.wgsl, and NAME.f16.wgsl for kernels
    /// that also store f16), as the GPU compiles it.
    #[arg(long, value_name = "DIR", conflicts_with = "compile")]
    pub dump: Option<PathBuf>,
    /// Compile every kernel once on the adapter and print how long its pipeline creation
    /// and its first dispatch took (MESA_SHADER_CACHE_DISABLE=true for a cold cache).
    #[arg(long)]
    pub compile: bool,
    /// With --compile: only the kernels whose names contain one of these (comma-separated),
    /// e.g. `winograd,depthwise_px16`.
    #[arg(
        long,
        value_name = "NAMES",
        requires = "compile",
        value_delimiter = ','
    )]
    pub only: Vec<String>,
    #[command(flatten)]
    pub adapter: AdapterArgs,
}

/// `shaders`: the kernel table, the kernels written to a folder, or their compile times.
pub fn shaders(args: &ShadersArgs) -> Result<()> {
    if args.compile {
        let kernels: Vec<_> = wgdepth::gpu::all_kernels()
            .into_iter()
            .filter(|k| {
                args.only.is_empty() || args.only.iter().any(|o| k.name.contains(o.as_str()))
            })
            .collect();
        if kernels.is_empty() {
            return Err(Error::argument(
                "only",
                format!(
                    "no kernel's name contains any of {:?} (`wgdepth shaders` lists them)",
                    args.only
                ),
            ));
        }
        let ctx = args.adapter.context()?;
        eprintln!(
            "compiling {} kernels on {}...",
            kernels.len(),
            ctx.describe()
        );
        let times = wgdepth::gpu::compile::compile_times(&ctx, &kernels, |t| {
            eprintln!("  {} {:.0} ms", t.kernel, t.create_ms + t.first_dispatch_ms)
        })?;
        print!("{}", wgdepth::gpu::compile::table(&times));
        return Ok(());
    }
    match &args.dump {
        None => print!("{}", wgdepth::gpu::dump::table()),
        Some(dir) => {
            let files = wgdepth::gpu::dump::dump(dir)?;
            println!("wrote {} files to {}", files.len(), dir.display());
        }
    }
    Ok(())
}

/// `info`: the adapter report.
pub fn info(args: &AdapterArgs) -> Result<()> {
    context::info_report(args.adapter.as_deref()).map(|s| print!("{s}"))
}

/// `info --model M`: the network's sizes, what its output means, and where its weights come
/// from (bundled, or the official file a user brings).
pub fn network_info(arch: Arch) -> String {
    let def = arch.def();
    let weights = match models::imported::network(arch) {
        Some(net) => net.source.to_string(),
        None => {
            let kind = if def.trained_weights.is_some() {
                "trained"
            } else {
                "synthetic"
            };
            format!("bundled, {kind}: {}", arch.bundled_weights())
        }
    };
    let default = match models::imported::network(arch) {
        Some(net) => net.size_rule.to_string(),
        None => arch.default_size().to_string(),
    };
    format!(
        "network      {arch}\nsize         default {default}, multiples of {}\noutput       {}, larger = {}\nweights      {weights}\n",
        arch.size_multiple(),
        def.output_meaning,
        arch.larger(),
    )
}

/// `import`: converts, builds the network from the result to check it, then writes it.
pub fn import(args: &ImportArgs) -> Result<()> {
    let (input, out) = (&args.input, &args.out);
    let Some(importer) = models::importer_for(input) else {
        return Err(Error::argument(
            "input",
            format!(
                "'{}' is not a file wgdepth imports: expected a .tflite file or a TF.js model.json",
                input.display()
            ),
        ));
    };
    let imported = importer(input)?;
    // Build the network at its default size, so the file is checked against everything the
    // graph reads before anything is written.
    let file = weights::WeightFile::from_tensors(
        &input.display().to_string(),
        imported.tensors.clone(),
        imported.metadata.clone(),
    );
    let (arch, _) = models::detect_arch(&file, None)?;
    let config = models::resolve_config(&file, arch, None, None, None)?;
    arch.build(&file, &config)?;
    let bytes = weights::to_bytes(&imported.tensors, &imported.metadata, StoreDtype::F32)?;
    write_atomically(out, &bytes)?;
    let n: usize = imported.tensors.values().map(|(_, v)| v.len()).sum();
    println!(
        "wrote {}: {arch} from {} ({} tensors, {n} values, f32)",
        out.display(),
        input.display(),
        imported.tensors.len()
    );
    Ok(())
}

/// `synth-weights`: one file per network asked for.
pub fn synth_weights(args: &SynthWeightsArgs) -> Result<()> {
    let (out_dir, seed) = (&args.out_dir, args.seed);
    std::fs::create_dir_all(out_dir).map_err(|e| Error::output(out_dir, e))?;
    // Without --model: every network that ships synthetic weights, so the shipped files can
    // be remade exactly.
    let archs: Vec<Arch> = args.model.map_or_else(
        || {
            Arch::ALL
                .into_iter()
                .filter(|a| a.def().synthetic_weights.is_some())
                .collect()
        },
        |a| vec![a],
    );
    for arch in archs {
        if let Some(net) = models::imported::network(arch) {
            return Err(Error::argument(
                "--model",
                format!(
                    "{arch} runs from its authors' files and has no synthetic checkpoint; it is {}",
                    net.source
                ),
            ));
        }
        let (tensors, meta) = arch.synthetic_weights(seed);
        let bytes = weights::to_bytes(&tensors, &meta, StoreDtype::F16)?;
        let path = out_dir.join(synthetic_file_name(arch));
        write_atomically(&path, &bytes)?;
        let n: usize = tensors.values().map(|(_, v)| v.len()).sum();
        println!(
            "wrote {} ({} tensors, {n} values, f16, seed {seed})",
            path.display(),
            tensors.len()
        );
    }
    Ok(())
}

/// The file name `arch`'s synthetic weights ship under.
fn synthetic_file_name(arch: Arch) -> String {
    arch.def().synthetic_weights.map_or_else(
        || format!("{}_synthetic.safetensors", arch.name()),
        |p| {
            Path::new(p)
                .file_name()
                .expect("file name")
                .to_string_lossy()
                .into_owned()
        },
    )
}
