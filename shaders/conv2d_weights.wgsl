// Weight loading for conv2d.wgsl: every invocation loads the weights it uses. The addresses
// are the same across the workgroup, which GPUs serve as broadcasts from cache.

fn weights_init() {}

// acc += v * weight row wi (the COB vec4s of one input channel).
fn fma_row(v: f32, wi: u32) {
    for (var j = 0u; j < COB; j++) {
        acc[j] += v * vec4<f32>(wts[wi + j]);
    }
}

// acc += 4 consecutive input channels v times weight rows wi, wi + groups4, ...
fn fma_rows4(v: vec4<f32>, wi: u32) {
    let s = p.groups4;
    for (var j = 0u; j < COB; j++) {
        acc[j] += v.x * vec4<f32>(wts[wi + j]) + v.y * vec4<f32>(wts[wi + s + j]) + v.z * vec4<f32>(wts[wi + 2u * s + j]) + v.w * vec4<f32>(wts[wi + 3u * s + j]);
    }
}
