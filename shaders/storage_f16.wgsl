// Storage types for `--precision f16` (replaces storage.wgsl; needs SHADER_F16): activations,
// weights and biases held in f16, computed in f32.
enable f16;
alias st = f16;
alias st4 = vec4<f16>;
