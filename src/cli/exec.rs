//! `exec` (any importable ONNX graph on `.npy` inputs in its own NCHW layout), `info MODEL`
//! (what a graph holds and whether wgdepth can run it) and `export` (a graph wgdepth reads
//! from a checkpoint or a TFLite file, written as ONNX for other engines).

use std::path::{Path, PathBuf};

use clap::Args;
use wgdepth::gpu::{GpuContext, GpuGraph};
use wgdepth::import::onnx::{Dim, OnnxModel, fold, lower};
use wgdepth::tensor::Size;
use wgdepth::{Error, Result, Tensor, npy};

use super::args::AdapterArgs;
use wgdepth::output::write_atomically;

/// `exec`.
#[derive(Args)]
pub struct ExecArgs {
    /// The model (.onnx).
    pub model: PathBuf,
    /// NAME=FILE.npy: the graph input NAME from a float32 array in the graph's layout (NCHW,
    /// batch 1); NAME may be left out (FILE.npy) for a graph of one input.
    #[arg(long = "input", required = true)]
    pub inputs: Vec<String>,
    /// NAME=FILE.npy: where to write the graph output NAME (float32, NCHW), once per output
    /// to write (NAME may be left out for a graph of one output); default: every output, as
    /// NAME.npy next to the input.
    #[arg(long = "output")]
    pub outputs: Vec<String>,
    /// Run the CPU reference instead of the GPU.
    #[arg(long)]
    pub cpu: bool,
    #[command(flatten)]
    pub adapter: AdapterArgs,
}

/// `info` with a model.
#[derive(Args)]
pub struct InfoArgs {
    /// A model (.onnx or .tflite graph) to describe; without one (or --model), the GPU
    /// adapters.
    pub model: Option<PathBuf>,
    /// A network to describe instead: its sizes, output, and where its weights come from.
    #[arg(long = "model", value_parser = super::args::parse_arch, conflicts_with = "model")]
    pub network: Option<wgdepth::models::Arch>,
    /// Input size WIDTHxHEIGHT for graphs whose size is free (MACs are counted at it).
    #[arg(long)]
    pub size: Option<Size>,
    /// The output to lower, for a TFLite graph of several (a tensor name).
    #[arg(long)]
    pub output: Option<String>,
    #[command(flatten)]
    pub adapter: AdapterArgs,
}

/// `export`.
#[derive(Args)]
pub struct ExportArgs {
    /// The network: one whose official file --weights gives (midas-small, monodepth2, dsnet),
    /// or a bundled one read from its TFLite file (pydnet-v1, fastdepth, pydnet-kitti).
    #[arg(long, value_parser = super::args::parse_arch)]
    pub model: Option<wgdepth::models::Arch>,
    /// What to read: the network's official file or folder, or any .tflite graph.
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// The .onnx file to write.
    #[arg(long)]
    pub output: PathBuf,
}

/// `NAME=FILE` split; a bare `FILE` names no value.
fn binding(arg: &str) -> (Option<&str>, &Path) {
    match arg.split_once('=') {
        Some((name, file)) if !name.is_empty() => (Some(name), Path::new(file)),
        _ => (None, Path::new(arg)),
    }
}

/// A value name as a file stem: characters other than letters, digits, `-`, `_` and `.`
/// become `_` (a name's slashes and colons would make paths).
fn file_stem(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// `exec`: reads the model and input, lowers the graph to each output wanted at the input's
/// size, runs it, and writes the output in the model's layout.
pub fn exec(args: &ExecArgs) -> Result<()> {
    let [input] = args.inputs.as_slice() else {
        return Err(Error::argument(
            "--input",
            "wgdepth runs graphs of one input; give --input once",
        ));
    };
    let (name, file) = binding(input);
    let source = Source::read(&args.model)?;
    let wanted = wanted_outputs(&source.output_names(), &args.outputs, file)?;
    if wanted.is_empty() {
        return Err(Error::checkpoint(
            args.model.display().to_string(),
            "the graph has no output",
        ));
    }
    let layout = source.layout();
    let models = wanted
        .iter()
        .map(|(out, _)| source.model(out))
        .collect::<Result<Vec<_>>>()?;
    let first = &models[0];
    let port = first
        .inputs
        .first()
        .ok_or_else(|| Error::checkpoint(&first.file, "the graph has no input"))?;
    if let Some(name) = name
        && name != port.name
    {
        return Err(Error::argument(
            "--input",
            format!(
                "the graph has no input '{name}'; its input is '{}'",
                port.name
            ),
        ));
    }
    let tensor = read_input(file, port, layout)?;
    // Every output lowered before any runs, so a graph that cannot be leaves no file written.
    let size = Some(Size::new(tensor.w, tensor.h));
    let mut lowered = Vec::new();
    for ((out_name, _), model) in wanted.iter().zip(&models) {
        let l = lower::lower_output(model, size, out_name)?;
        let want = l.graph.shape(0);
        if want.c != tensor.c {
            return Err(Error::input(
                file,
                format!(
                    "has {} channels; input '{}' takes {}",
                    tensor.c, port.name, want.c
                ),
            ));
        }
        lowered.push(l);
    }
    let ctx: Option<GpuContext> = args.adapter.context_unless(args.cpu)?;
    for (((out_name, out_path), model), lowered) in wanted.iter().zip(&models).zip(&lowered) {
        let out = match &ctx {
            Some(ctx) => GpuGraph::new(ctx, &lowered.graph)?.run(&tensor)?,
            None => lowered.graph.run_cpu(&tensor)?,
        };
        let declared = output_dims(model, out_name, lowered.graph.shape(lowered.graph.output));
        let (dims, values) = match layout {
            Layout::Nchw => (declared, out.to_nchw()),
            // A declared `[1, H, W]` (one channel dropped) is written so; HWC is NHWC's order.
            Layout::Nhwc if declared.len() == 3 => (declared, out.data.clone()),
            Layout::Nhwc => (vec![1, out.h, out.w, out.c], out.data.clone()),
        };
        write_atomically(out_path, &npy::to_bytes(&dims, &values))?;
        println!(
            "{}: {} nodes lowered to {} kernels on {}; wrote {out_name} {dims:?} to {}",
            model.file,
            model.nodes.len(),
            lowered.graph.nodes.len(),
            super::device_name(ctx.as_ref()),
            out_path.display()
        );
    }
    Ok(())
}

/// The graph `exec` runs: an ONNX model as read, or a TFLite graph, rewritten as ONNX nodes
/// for each output it is run to.
enum Source {
    Onnx(OnnxModel),
    Tflite(wgdepth::import::tflite::Graph),
}

impl Source {
    /// Reads `path` by its extension (`.tflite`, else ONNX).
    fn read(path: &Path) -> Result<Self> {
        Ok(if is_tflite(path) {
            Source::Tflite(wgdepth::import::tflite::to_onnx::read_graph(path)?)
        } else {
            Source::Onnx(read_model(path, None)?.0)
        })
    }

    fn output_names(&self) -> Vec<String> {
        match self {
            Source::Onnx(m) => m.outputs.iter().map(|p| p.name.clone()).collect(),
            Source::Tflite(g) => g
                .outputs
                .iter()
                .map(|&t| g.tensors[t].name.clone())
                .collect(),
        }
    }

    fn layout(&self) -> Layout {
        match self {
            Source::Onnx(_) => Layout::Nchw,
            Source::Tflite(_) => Layout::Nhwc,
        }
    }

    /// The model holding the output `name`.
    fn model(&self, name: &str) -> Result<std::borrow::Cow<'_, OnnxModel>> {
        use std::borrow::Cow;
        match self {
            Source::Onnx(m) => Ok(Cow::Borrowed(m)),
            Source::Tflite(g) => Ok(Cow::Owned(wgdepth::import::tflite::to_onnx::to_onnx(
                g,
                Some(name),
            )?)),
        }
    }
}

/// The outputs to write and their files: every one of `names` as `NAME.npy` beside `input`
/// where `--output` is not given, else those it names (a bare FILE for a graph of one output).
fn wanted_outputs(
    names: &[String],
    outputs: &[String],
    input: &Path,
) -> Result<Vec<(String, PathBuf)>> {
    if outputs.is_empty() {
        let beside = |n: &String| input.with_file_name(format!("{}.npy", file_stem(n)));
        return Ok(names.iter().map(|n| (n.clone(), beside(n))).collect());
    }
    outputs
        .iter()
        .map(|o| {
            let (name, file) = binding(o);
            let name = match (name, names) {
                (Some(n), _) if names.iter().any(|m| m == n) => n.to_string(),
                (Some(n), _) => return Err(Error::no_such_output(n, names)),
                (None, [one]) => one.clone(),
                (None, _) => {
                    return Err(Error::argument(
                        "--output",
                        format!(
                            "the graph has {} outputs ({}); give each as --output NAME=FILE",
                            names.len(),
                            names.join(", ")
                        ),
                    ));
                }
            };
            Ok((name, file.to_path_buf()))
        })
        .collect()
}

/// True for a `.tflite` path.
fn is_tflite(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("tflite"))
}

/// The `.npy` input `file` for `port` in the model's `layout` (batch 1), as the engine's HWC.
fn read_input(file: &Path, port: &wgdepth::import::onnx::Port, layout: Layout) -> Result<Tensor> {
    let (dims, values) = npy::read_f32(file)?;
    let nchw = match (layout, &dims[..]) {
        (Layout::Nchw, &[1, c, h, w]) => [1, c, h, w],
        (Layout::Nhwc, &[1, h, w, c]) => [1, c, h, w],
        _ => {
            let want = if layout == Layout::Nchw {
                "[1, C, H, W] (NCHW"
            } else {
                "[1, H, W, C] (NHWC"
            };
            return Err(Error::input(
                file,
                format!(
                    "has shape {dims:?}; expected {want}, batch 1) for input '{}'",
                    port.name
                ),
            ));
        }
    };
    check_fixed_dims(&port.dims, &nchw, &port.name, file)?;
    let [_, c, h, w] = nchw;
    Ok(match layout {
        Layout::Nchw => Tensor::from_nchw(c, h, w, &values),
        Layout::Nhwc => Tensor::new(h, w, c, values),
    })
}

/// The shape the graph's output `name` is written in: the file's declared one where it fixes
/// one of this many values (a squeezed `[1, H, W]`), else NCHW of the engine's `out`.
fn output_dims(model: &OnnxModel, name: &str, out: wgdepth::Shape) -> Vec<usize> {
    let declared: Option<Vec<usize>> =
        model.outputs.iter().find(|p| p.name == name).and_then(|p| {
            p.dims
                .iter()
                .map(|d| match d {
                    Dim::Fixed(v) => Some(*v),
                    Dim::Free(_) | Dim::Resizable(_) => None,
                })
                .collect()
        });
    declared
        .filter(|d| d.iter().product::<usize>() == out.len())
        .unwrap_or_else(|| vec![1, out.c, out.h, out.w])
}

/// Fails where the array's shape contradicts a fixed dimension of the model's input (the
/// array fixes the free ones), naming the array as the input at fault.
fn check_fixed_dims(want: &[Dim], dims: &[usize], name: &str, file: &Path) -> Result<()> {
    let fits = want.len() == dims.len()
        && want.iter().zip(dims).all(|(d, &n)| match d {
            Dim::Fixed(v) => *v == n,
            Dim::Free(_) | Dim::Resizable(_) => true,
        });
    if fits {
        return Ok(());
    }
    let want: Vec<String> = want.iter().map(|d| d.to_string()).collect();
    Err(Error::input(
        file,
        format!(
            "has shape {dims:?} but the model's input '{name}' is [{}]",
            want.join(", ")
        ),
    ))
}

/// How a model lays out its image tensors: ONNX's NCHW or TFLite's NHWC (the engine's HWC).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Layout {
    Nchw,
    Nhwc,
}

/// Reads a model by its extension: an ONNX file as it is, a TFLite file rewritten as ONNX
/// nodes ending in its output `output` (needed where it has several).
fn read_model(path: &Path, output: Option<&str>) -> Result<(OnnxModel, Layout)> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("onnx") => Ok((OnnxModel::read(path)?, Layout::Nchw)),
        Some("tflite") => Ok((
            wgdepth::import::tflite::to_onnx::read(path, output)?,
            Layout::Nhwc,
        )),
        _ => Err(Error::argument(
            "model",
            format!(
                "'{}' is not an .onnx or .tflite file (exec and info MODEL read those)",
                path.display()
            ),
        )),
    }
}

/// `info MODEL`: inputs, outputs, op counts, the ops wgdepth cannot run, and what the graph
/// lowers to at its size.
pub fn info(args: &InfoArgs, model_path: &Path) -> Result<()> {
    let (model, layout) = read_model(model_path, args.output.as_deref())?;
    let dims = |d: &[Dim]| {
        d.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!(
        "model        {} (opset {}, {})",
        model.file,
        model.opset,
        if model.producer.is_empty() {
            "no producer named"
        } else {
            &model.producer
        }
    );
    for p in &model.inputs {
        println!(
            "input        {} {} [{}] ({})",
            p.name,
            p.elem,
            dims(&p.dims),
            if layout == Layout::Nchw {
                "NCHW"
            } else {
                "NCHW here; NHWC in the file"
            }
        );
    }
    for p in &model.outputs {
        println!("output       {} {} [{}]", p.name, p.elem, dims(&p.dims));
    }
    let counts: Vec<String> = model
        .op_counts()
        .iter()
        .map(|(op, n)| format!("{op} {n}"))
        .collect();
    println!("nodes        {} ({})", model.nodes.len(), counts.join(", "));
    let unsupported: Vec<&str> = model
        .nodes
        .iter()
        .map(|n| n.op_type())
        .filter(|op| !lower::LOWERED.contains(op) && !fold::FOLDED.contains(op))
        .collect();
    if unsupported.is_empty() {
        println!("unsupported  none by op type");
    } else {
        for n in model
            .nodes
            .iter()
            .filter(|n| unsupported.contains(&n.op_type()))
        {
            println!(
                "unsupported  node '{}' ({})",
                if n.name().is_empty() {
                    n.output.first().map_or("", |s| s)
                } else {
                    n.name()
                },
                n.op_type()
            );
        }
    }
    match lower::lower(&model, args.size) {
        Ok(l) => {
            let s = l.graph.shape(0);
            let dims = output_dims(&model, &l.output, l.graph.shape(l.graph.output));
            println!(
                "lowered      at {}x{}: {} kernels, {:.3} MMAC, output {dims:?}",
                s.w,
                s.h,
                l.graph.nodes.len(),
                l.graph.macs() as f64 / 1e6,
            );
            Ok(())
        }
        // A free input size is not a fault of the file: say how to lower it.
        Err(Error::Argument {
            arg: "--size",
            message,
        }) if args.size.is_none() => {
            println!("lowered      not yet: {message}");
            Ok(())
        }
        Err(e) => Err(e),
    }
}

/// `export`: the graph `run` would lower for `--model`/`--weights`, written as an ONNX file
/// with the input and output it takes and gives.
pub fn export(args: &ExportArgs) -> Result<()> {
    use wgdepth::import::tflite::to_onnx;
    use wgdepth::models::{self, imported};
    // Every output of a TFLite graph (pydnet-v1's has three scales).
    let tflite = |path: &Path| to_onnx::to_onnx_all(&to_onnx::read_graph(path)?);
    let net = args.model.and_then(imported::network);
    let (model, input) = match (args.model, &args.weights) {
        (Some(arch), weights) if let Some(net) = net => {
            let Some(path) = weights else {
                return Err(Error::argument(
                    "--weights",
                    format!("{arch} is {}", net.source),
                ));
            };
            let three = |v: [f32; 3]| v.map(|x| x.to_string()).join(", ");
            let norm = format!(
                "the photo as RGB in 0..1, less mean [{}], over std [{}]",
                three(net.mean),
                three(net.std)
            );
            ((net.read)(path)?.model, norm)
        }
        (_, Some(path))
            if path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("tflite")) =>
        {
            (tflite(path)?, "as the TFLite file takes it, in NCHW".into())
        }
        (Some(arch), None) if arch.bundled_weights().ends_with(".tflite") => (
            tflite(&models::bundled_weights_path(arch))?,
            "as the TFLite file takes it, in NCHW".into(),
        ),
        (model, weights) => {
            return Err(Error::argument(
                if weights.is_some() {
                    "--weights"
                } else {
                    "--model"
                },
                match (model, weights) {
                    (_, Some(w)) => format!(
                        "'{}' is not a .tflite graph or an official file of midas-small, \
                         monodepth2 or dsnet (give --model with those)",
                        w.display()
                    ),
                    (Some(a), None) => format!(
                        "{a} bundles a safetensors checkpoint, not a graph; export writes the \
                         graphs of TFLite files and of midas-small, monodepth2 and dsnet"
                    ),
                    (None, None) => "give --model, --weights or both".into(),
                },
            ));
        }
    };
    let bytes = wgdepth::import::onnx::write::encode(&model)?;
    write_atomically(&args.output, &bytes)?;
    let dims = |p: &wgdepth::import::onnx::Port| {
        let d: Vec<String> = p.dims.iter().map(|x| x.to_string()).collect();
        format!("'{}' [{}]", p.name, d.join(", "))
    };
    let weights: usize = model.initializers.values().map(|v| v.len()).sum();
    println!(
        "wrote {} (opset {}, {} nodes, {:.2} M constants, {:.1} MB): input {} ({input}), output {}",
        args.output.display(),
        model.opset,
        model.nodes.len(),
        weights as f64 / 1e6,
        bytes.len() as f64 / 1e6,
        model.inputs.first().map_or("none".into(), dims),
        model
            .outputs
            .iter()
            .map(dims)
            .collect::<Vec<_>>()
            .join(", "),
    );
    Ok(())
}
