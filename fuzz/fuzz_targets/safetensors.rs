//! A safetensors checkpoint through the checks `wgdepth run` makes before any GPU work: parse,
//! detect the network, resolve its size, build the graph.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = wgdepth::fuzzing::checkpoint(data);
});
