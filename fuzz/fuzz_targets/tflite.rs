//! A `.tflite` file through the generic rewrite and lowering `wgdepth exec` runs, then the
//! importer and the graph build `wgdepth import` checks it with.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = wgdepth::fuzzing::tflite(data);
});
