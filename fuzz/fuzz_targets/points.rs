//! A points CSV (`wgdepth scale --points`) through the reader and the scale fit.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = wgdepth::fuzzing::points(data);
});
