//! A PyTorch checkpoint through the pickle reader and both containers, then MonoDepth2's
//! graph built from it and lowered.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = wgdepth::fuzzing::pth(data);
});
