//! A `.npy` file through the reader and the network-input checks made on it.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = wgdepth::fuzzing::npy(data);
});
