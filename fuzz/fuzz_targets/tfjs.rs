//! A TF.js `model.json` and its shards (the input split at its first NUL byte: the JSON, then
//! the bytes every shard name reads) through the importer and the graph build.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = wgdepth::fuzzing::tfjs(data);
});
