// Storage types of activations, weights and biases: f32 here; `--precision f16` swaps in
// storage_f16.wgsl. Kernels compute in f32 and convert where they load and store (a no-op in
// f32). This is the first part of every kernel that uses them.
alias st = f32;
alias st4 = vec4<f32>;
