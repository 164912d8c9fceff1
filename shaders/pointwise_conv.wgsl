// 1x1 convolution as the matrix product it is: dst[M, N] = src[M, K] x wts[K, N] + bias,
// M = pixels, K = cin, N = cout, all row-major. Classic shared-memory tiling: a 16x16
// workgroup computes a 64x64 tile, each invocation a 4x4 block, stepping K by 16.
// Edges (M, N, K not multiples of the tile) are zero-filled on load and masked on store.
// Requires epilogue.wgsl.

// `Params` (the uniform p) is declared from the Rust `PointwiseParams` in src/gpu/kernels/pointwise.rs.

const TM: u32 = 64u;
const TN: u32 = 64u;
const TK: u32 = 16u;

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<st>;
@group(0) @binding(2) var<storage, read> wts: array<st>;
@group(0) @binding(3) var<storage, read> bias: array<st>;
@group(0) @binding(4) var<storage, read_write> dst: array<st>;

var<workgroup> tile_a: array<f32, 1024>; // [TK][TM]
var<workgroup> tile_b: array<f32, 1024>; // [TK][TN]

@compute @workgroup_size(16, 16)
fn main(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let m0 = wid.x * TM;
    let n0 = wid.y * TN;
    let tid = lid.y * 16u + lid.x;
    var acc: array<vec4<f32>, 4>;
    for (var i = 0u; i < 4u; i++) {
        acc[i] = vec4<f32>(0.0);
    }
    for (var k0 = 0u; k0 < p.k; k0 += TK) {
        for (var r = 0u; r < 4u; r++) {
            let e = tid + r * 256u;
            // A: consecutive invocations read consecutive k of one pixel row.
            let am = e / TK;
            let ak = e % TK;
            var a = 0.0;
            if (m0 + am < p.m && k0 + ak < p.k) {
                a = f32(src[(m0 + am) * p.k + k0 + ak]);
            }
            tile_a[ak * TM + am] = a;
            // B: consecutive invocations read consecutive n of one k row.
            let bk = e / TN;
            let bn = e % TN;
            var b = 0.0;
            if (k0 + bk < p.k && n0 + bn < p.n) {
                b = f32(wts[(k0 + bk) * p.n + n0 + bn]);
            }
            tile_b[bk * TN + bn] = b;
        }
        workgroupBarrier();
        for (var kk = 0u; kk < TK; kk++) {
            let ab = kk * TM + lid.y * 4u;
            let bb = kk * TN + lid.x * 4u;
            let bv = vec4<f32>(tile_b[bb], tile_b[bb + 1u], tile_b[bb + 2u], tile_b[bb + 3u]);
            acc[0] += tile_a[ab] * bv;
            acc[1] += tile_a[ab + 1u] * bv;
            acc[2] += tile_a[ab + 2u] * bv;
            acc[3] += tile_a[ab + 3u] * bv;
        }
        workgroupBarrier();
    }
    let nb = n0 + lid.x * 4u;
    var bvec = vec4<f32>(0.0);
    for (var j = 0u; j < 4u; j++) {
        if (nb + j < p.n) {
            bvec[j] = f32(bias[nb + j]);
        }
    }
    for (var i = 0u; i < 4u; i++) {
        let m = m0 + lid.y * 4u + i;
        if (m >= p.m) {
            break;
        }
        let r = activate4(acc[i] + bvec);
        for (var j = 0u; j < 4u; j++) {
            if (nb + j < p.n) {
                dst[m * p.n + nb + j] = st(r[j]);
            }
        }
    }
}
