// Transposed conv whose kernel equals its stride (no overlap: every output pixel comes from one
// input pixel and one tap), for adapters with 8-lane subgroups (lavapipe), input channels in
// multiples of 8 and output channels in multiples of 4. The 8 lanes of a subgroup take 8
// input pixels for one tap and group of 4 output channels, so they share that tap's weights:
// per 8 input channels each lane loads one weight vec4 (input channel `lane`) and hands it out
// with subgroupBroadcast(v, constant lane), an extract and a splat, so 8 input channels cost 2
// input and 1 weight load for 4 outputs instead of 2 + 8 (transposed_conv_vec4.wgsl).
// Requires epilogue.wgsl and transposed_conv_common.wgsl.

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<st4>;
@group(0) @binding(2) var<storage, read> wts: array<st4>;
@group(0) @binding(3) var<storage, read> bias: array<st4>;
@group(0) @binding(4) var<storage, read_write> dst: array<st4>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    // All invocations are active here, so the exclusive count is the subgroup lane.
    let lane = subgroupExclusiveAdd(1u);
    let i = gid.x + gid.y * nwg.x * 64u;
    // Invocations run over [output vec4 g][tap][input pixel], the pixels padded to whole
    // subgroups, so a subgroup's lanes share g and the tap; p.total is the padded count.
    let npix = p.in_h * p.in_w;
    let npad = (npix + 7u) / 8u * 8u;
    let co4 = p.cout / 4u;
    let job = min(i, p.total - 1u) / npad;
    let pix_raw = i % npad;
    let pix = min(pix_raw, npix - 1u);
    let tap = job % (KH * KW);
    let g = job / (KH * KW);
    let iy = pix / p.in_w;
    let ix = pix % p.in_w;
    let ci4 = p.cin / 4u;
    var acc = vec4<f32>(bias[g]);
    for (var c = 0u; c < ci4; c += 2u) {
        let w = vec4<f32>(wts[(tap * p.cin + 4u * c + lane) * co4 + g]);
        let x0 = vec4<f32>(src[pix * ci4 + c]);
        let x1 = vec4<f32>(src[pix * ci4 + c + 1u]);
        acc = fma(vec4<f32>(x0.x), subgroupBroadcast(w, 0u), acc);
        acc = fma(vec4<f32>(x0.y), subgroupBroadcast(w, 1u), acc);
        acc = fma(vec4<f32>(x0.z), subgroupBroadcast(w, 2u), acc);
        acc = fma(vec4<f32>(x0.w), subgroupBroadcast(w, 3u), acc);
        acc = fma(vec4<f32>(x1.x), subgroupBroadcast(w, 4u), acc);
        acc = fma(vec4<f32>(x1.y), subgroupBroadcast(w, 5u), acc);
        acc = fma(vec4<f32>(x1.z), subgroupBroadcast(w, 6u), acc);
        acc = fma(vec4<f32>(x1.w), subgroupBroadcast(w, 7u), acc);
    }
    // The output pixel this tap of this input pixel lands on, if it is not cropped.
    let ty = iy * STRIDE_Y + tap / KW;
    let tx = ix * STRIDE_X + tap % KW;
    if (i >= p.total || pix_raw >= npix || ty < p.crop_top || tx < p.crop_left) {
        return;
    }
    let oy = ty - p.crop_top;
    let ox = tx - p.crop_left;
    if (oy < p.out_h && ox < p.out_w) {
        dst[(oy * p.out_w + ox) * co4 + g] = st4(activate4(acc));
    }
}
