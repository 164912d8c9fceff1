//! Deterministic synthetic weights: what `wgdepth synth-weights` writes to `weights/`. They
//! are untrained. Conv weights are uniform with He variance for the layer's activation (so
//! signals neither vanish nor explode through the depth of the network), biases small, and
//! FastDepth's batch-norm statistics vary per channel so that folding is exercised.

use std::collections::HashMap;

use crate::models::fastdepth::{self, Channels};
use crate::models::{Arch, pydnet};
use crate::rng::Rng;
use crate::weights::TensorMap;

/// The seed of the bundled files.
pub const DEFAULT_SEED: u64 = 2026;

/// Uniform bound for a given variance: U(-a, a) has variance a^2 / 3.
fn bound(var: f32) -> f32 {
    (3.0 * var).sqrt()
}

/// Synthetic PyDNet weights (authors' channel counts) and their metadata.
pub fn pydnet(seed: u64) -> (TensorMap, HashMap<String, String>) {
    let mut rng = Rng::new(seed);
    let mut map = TensorMap::new();
    for (name, shape) in pydnet::tensor_specs() {
        let n: usize = shape.iter().product();
        let values = if shape.len() == 4 {
            let fan_in = (shape[0] * shape[1] * shape[2]) as f32;
            // He for LeakyReLU(0.2): var = 2 / ((1 + alpha^2) * fan_in).
            rng.vec(n, bound(2.0 / (1.04 * fan_in)))
        } else {
            rng.vec(n, 0.05)
        };
        map.insert(name, (shape, values));
    }
    (map, metadata(Arch::PyDNet, "none", seed))
}

/// Synthetic FastDepth weights with channel plan `ch` and their metadata.
pub fn fastdepth(ch: &Channels, seed: u64) -> (TensorMap, HashMap<String, String>) {
    let mut rng = Rng::new(seed);
    let mut map = TensorMap::new();
    for (name, shape) in fastdepth::tensor_specs(ch) {
        let n: usize = shape.iter().product();
        let values = if shape.len() == 4 {
            let fan_in = (shape[1] * shape[2] * shape[3]) as f32;
            rng.vec(n, bound(2.0 / fan_in))
        } else if name.ends_with(".running_var") || name.ends_with(".weight") {
            (0..n).map(|_| rng.uniform(0.6, 1.4)).collect()
        } else {
            rng.vec(n, 0.1)
        };
        map.insert(name, (shape, values));
    }
    let mut meta = metadata(Arch::FastDepth, "relu", seed);
    meta.insert("upsample".into(), "nearest".into());
    (map, meta)
}

/// The bundled synthetic checkpoint of `arch`.
pub fn for_arch(arch: Arch, seed: u64) -> (TensorMap, HashMap<String, String>) {
    match arch {
        Arch::PyDNet => pydnet(seed),
        Arch::FastDepth => fastdepth(&Channels::reference(), seed),
    }
}

fn metadata(arch: Arch, head: &str, seed: u64) -> HashMap<String, String> {
    HashMap::from([
        ("arch".to_string(), arch.name().to_string()),
        ("head".to_string(), head.to_string()),
        (
            "synthetic".to_string(),
            format!("untrained, seed {seed}; made by `wgdepth synth-weights`"),
        ),
    ])
}
