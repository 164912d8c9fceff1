//! A `.tflite` file through the importer, then the graph build `wgdepth import` checks it with.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = wgdepth::fuzzing::tflite(data);
});
