//! A TensorFlow checkpoint (index and data shard) through the table and bundle readers, then
//! DSNet's graph built from it and lowered.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = wgdepth::fuzzing::tf_checkpoint(data);
});
