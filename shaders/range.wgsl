// The robust range [lo, hi] of a 1-channel map's near-high values (the map where larger =
// nearer, its inverse 1 / max(d, 1e-6) where larger = farther, its negative for SENSE 2), non-finite values ignored: the 1st
// and 99th percentiles, read off a 1024-bin histogram between the minimum and maximum, so a
// few extreme pixels (networks' corners often are) do not decide the normalisation. One
// workgroup strides over the map twice (min/max, then the histogram) and reduces in
// workgroup memory. src/reference/image.rs computes the same, bin by bin.

// `Params` (the uniform p) is declared from the Rust `RangeParams` in src/gpu/kernels/image.rs.

// SENSE: 0 larger = nearer (v), 1 larger = farther (1 / max(v, 1e-6)), 2 negated nearer (-v).
override SENSE: u32 = 0u;

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<f32>;
@group(0) @binding(2) var<storage, read_write> dst: array<f32>;

const BINS: u32 = 1024u;
// The largest finite f32, exactly (a decimal literal rounds to it only after conversion, which
// Chrome's WGSL compiler rejects as out of range).
const F32_MAX: f32 = 0x1.fffffep+127f;

var<workgroup> lo_s: array<f32, 256>;
var<workgroup> hi_s: array<f32, 256>;
var<workgroup> hist: array<atomic<u32>, 1024>;
var<workgroup> count: atomic<u32>;

fn near(i: u32) -> f32 {
    var v = src[i];
    if (SENSE == 1u) {
        v = 1.0 / max(v, 1e-6);
    } else if (SENSE == 2u) {
        v = -v;
    }
    return v;
}

fn finite(v: f32) -> bool {
    return v == v && abs(v) <= F32_MAX;
}

@compute @workgroup_size(256)
fn main(@builtin(local_invocation_index) li: u32) {
    var lo = F32_MAX;
    var hi = -F32_MAX;
    for (var i = li; i < p.n; i += 256u) {
        let v = near(i);
        if (finite(v)) {
            lo = min(lo, v);
            hi = max(hi, v);
        }
    }
    lo_s[li] = lo;
    hi_s[li] = hi;
    for (var b = li; b < BINS; b += 256u) {
        atomicStore(&hist[b], 0u);
    }
    if (li == 0u) {
        atomicStore(&count, 0u);
    }
    workgroupBarrier();
    for (var s = 128u; s > 0u; s = s / 2u) {
        if (li < s) {
            lo_s[li] = min(lo_s[li], lo_s[li + s]);
            hi_s[li] = max(hi_s[li], hi_s[li + s]);
        }
        workgroupBarrier();
    }
    let mn = lo_s[0];
    let span = hi_s[0] - mn;
    for (var i = li; i < p.n; i += 256u) {
        let v = near(i);
        if (finite(v)) {
            var b = 0u;
            if (span > 0.0) {
                b = min(u32((v - mn) / span * f32(BINS)), BINS - 1u);
            }
            atomicAdd(&hist[b], 1u);
            atomicAdd(&count, 1u);
        }
    }
    workgroupBarrier();
    if (li == 0u) {
        let n = atomicLoad(&count);
        // The bins holding the value of rank ceil(n / 100) and ceil(99 n / 100).
        let r_lo = max((n + 99u) / 100u, 1u);
        let r_hi = max((99u * n + 99u) / 100u, 1u);
        var seen = 0u;
        var b_lo = 0u;
        var b_hi = BINS - 1u;
        var found_lo = false;
        for (var b = 0u; b < BINS; b++) {
            seen += atomicLoad(&hist[b]);
            if (!found_lo && seen >= r_lo) {
                b_lo = b;
                found_lo = true;
            }
            if (seen >= r_hi) {
                b_hi = b;
                break;
            }
        }
        dst[0] = mn + f32(b_lo) / f32(BINS) * span;
        dst[1] = mn + f32(b_hi + 1u) / f32(BINS) * span;
        if (n == 0u) {
            dst[0] = 0.0;
            dst[1] = 0.0;
        }
    }
}
