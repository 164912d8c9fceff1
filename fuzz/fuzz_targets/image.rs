//! An input image (PNG or JPEG) through decoding and the resize to a network's size.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = wgdepth::fuzzing::image(data);
});
