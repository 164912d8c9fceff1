//! An `.onnx` file through the verifier, then the lowering `wgdepth exec` runs it through.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = wgdepth::fuzzing::onnx(data);
});
