//! Deterministic synthetic weights: what `wgdepth synth-weights` writes to `weights/`. They
//! are untrained. Each network says how to draw each of its tensors (He variance for the
//! layer's activation, so signals neither vanish nor explode through the network; biases
//! small; batch-norm statistics that vary per channel so that folding is exercised); this
//! module holds what they share; `Arch::synthetic_weights` draws a network's checkpoint.

/// The seed of the bundled files.
pub const DEFAULT_SEED: u64 = 2026;

/// Uniform bound for a given variance: U(-a, a) has variance a^2 / 3.
pub fn uniform_bound(var: f32) -> f32 {
    (3.0 * var).sqrt()
}
