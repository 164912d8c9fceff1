//! Replays every committed fuzz input through the same harness the fuzzer ran
//! (`wgdepth::fuzzing`): the seeds in `fuzz/corpus/<target>/` and the crashes, hangs and
//! out-of-memory inputs found by the campaign in `fuzz/regressions/<target>/`. Each must end
//! (in `Ok` or an error with a one-line message) without a panic, within a time bound that a
//! hang or a huge allocation would exceed. Runs on the stable toolchain, without libFuzzer.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

type Harness = fn(&[u8]) -> wgdepth::error::Result<()>;

const TARGETS: [(&str, Harness); 9] = [
    ("safetensors", wgdepth::fuzzing::checkpoint),
    ("tflite", wgdepth::fuzzing::tflite),
    ("onnx", wgdepth::fuzzing::onnx),
    ("pth", wgdepth::fuzzing::pth),
    ("tf_checkpoint", wgdepth::fuzzing::tf_checkpoint),
    ("tfjs", wgdepth::fuzzing::tfjs),
    ("npy", wgdepth::fuzzing::npy),
    ("image", wgdepth::fuzzing::image),
    ("points", wgdepth::fuzzing::points),
];

/// Generous for the slowest seed under the unoptimised test profile; a decompression bomb or
/// a loop over a claimed 100 GB tensor takes far longer.
const PER_INPUT: Duration = Duration::from_secs(20);

fn inputs(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.retain(|p| p.is_file() && p.file_name().is_some_and(|n| n != "README.md"));
    files.sort();
    files
}

fn replay(kind: &str, min_files: usize) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz")
        .join(kind);
    let mut total = 0;
    for (target, harness) in TARGETS {
        let files = inputs(&root.join(target));
        for file in &files {
            let bytes = std::fs::read(file).unwrap();
            let t = Instant::now();
            let outcome = std::panic::catch_unwind(|| harness(&bytes));
            let took = t.elapsed();
            match outcome {
                Err(_) => panic!("{target} harness panicked on {}", file.display()),
                Ok(Err(e)) => {
                    let msg = e.to_string();
                    assert!(
                        !msg.is_empty() && !msg.contains('\n'),
                        "{target} on {}: the error is not one line: {msg:?}",
                        file.display()
                    );
                }
                Ok(Ok(())) => {}
            }
            assert!(
                took < PER_INPUT,
                "{target} took {took:?} on {} (bound {PER_INPUT:?})",
                file.display()
            );
        }
        total += files.len();
    }
    assert!(
        total >= min_files,
        "found {total} inputs under {}; expected at least {min_files}",
        root.display()
    );
}

#[test]
fn every_seed_ends_in_a_result() {
    replay("corpus", 20);
}

#[test]
fn every_input_the_fuzzer_broke_us_with_now_ends_in_an_error() {
    replay("regressions", 0);
}
