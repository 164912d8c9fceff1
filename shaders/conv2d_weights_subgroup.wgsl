// Weight loading for conv2d.wgsl on adapters where every storage load costs a loop over the
// SIMD lanes even when all lanes read the same address (Mesa 22 lavapipe): the subgroup loads
// each 4 * COB-float weight row once, lane l taking float l (SG_SIZE floats per load), and
// hands the floats out with subgroupShuffle. That is ceil(4 * COB / SG_SIZE) loads per row
// instead of 4 * COB. conv2d.wgsl keeps control flow uniform, so every lane takes part.

// The adapter's (fixed) subgroup size, and the loads per weight row, ceil(4 * COB / SG_SIZE)
// (at most 4), set by the host: a plain constant trip count, so compilers unroll the loops and
// keep `part` in registers (an array indexed at run time would live in scratch memory).
override SG_SIZE: u32 = 8u;
override NPARTS: u32 = 2u;

var<private> lane: u32;
var<private> part: array<f32, 4>;

fn weights_init() {
    // All invocations are active here, so the exclusive count is the subgroup lane index.
    lane = subgroupExclusiveAdd(1u);
}

// Lane l loads floats l, l + SG_SIZE, ... of row wi (lanes past the row's end re-read its
// last float, so no load leaves the row).
fn load_row(wi: u32) {
    let row = 4u * COB;
    for (var r = 0u; r < NPARTS; r++) {
        let e = wi * 4u + min(r * SG_SIZE + lane, row - 1u);
        part[r] = f32(wts[e / 4u][e % 4u]);
    }
}

// Float k of the row last loaded.
fn take(k: u32) -> f32 {
    return subgroupShuffle(part[k / SG_SIZE], k % SG_SIZE);
}

// acc += v * weight row wi.
fn fma_row(v: f32, wi: u32) {
    load_row(wi);
    for (var j = 0u; j < COB; j++) {
        acc[j] += v * vec4<f32>(take(4u * j), take(4u * j + 1u), take(4u * j + 2u), take(4u * j + 3u));
    }
}

// acc += 4 consecutive input channels v times weight rows wi, wi + groups4, ...
fn fma_rows4(v: vec4<f32>, wi: u32) {
    let s = p.groups4;
    fma_row(v.x, wi);
    fma_row(v.y, wi + s);
    fma_row(v.z, wi + 2u * s);
    fma_row(v.w, wi + 3u * s);
}
