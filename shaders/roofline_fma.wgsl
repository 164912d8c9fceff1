// Roofline microbenchmark: attainable FMA throughput. 32 independent vec4 FMA chains per
// invocation hide FMA latency and the loop's own instructions; the result is stored so
// nothing is optimised away. FLOPs = invocations * ITERS * 32 chains * 4 lanes * 2.

override ITERS: u32 = 256u;

@group(0) @binding(0) var<storage, read_write> dst: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    let s = f32(i) * 1e-7;
    var a0 = vec4<f32>(s, s + 0.1, s + 0.2, s + 0.3);
    var a1 = a0 + 1.0;
    var a2 = a0 + 2.0;
    var a3 = a0 + 3.0;
    var a4 = a0 + 4.0;
    var a5 = a0 + 5.0;
    var a6 = a0 + 6.0;
    var a7 = a0 + 7.0;
    var a8 = a0 + 8.0;
    var a9 = a0 + 9.0;
    var a10 = a0 + 10.0;
    var a11 = a0 + 11.0;
    var a12 = a0 + 12.0;
    var a13 = a0 + 13.0;
    var a14 = a0 + 14.0;
    var a15 = a0 + 15.0;
    var a16 = a0 + 16.0;
    var a17 = a0 + 17.0;
    var a18 = a0 + 18.0;
    var a19 = a0 + 19.0;
    var a20 = a0 + 20.0;
    var a21 = a0 + 21.0;
    var a22 = a0 + 22.0;
    var a23 = a0 + 23.0;
    var a24 = a0 + 24.0;
    var a25 = a0 + 25.0;
    var a26 = a0 + 26.0;
    var a27 = a0 + 27.0;
    var a28 = a0 + 28.0;
    var a29 = a0 + 29.0;
    var a30 = a0 + 30.0;
    var a31 = a0 + 31.0;
    let m = vec4<f32>(0.9999);
    let c = vec4<f32>(1e-4);
    for (var k = 0u; k < ITERS; k++) {
        a0 = fma(a0, m, c);
        a1 = fma(a1, m, c);
        a2 = fma(a2, m, c);
        a3 = fma(a3, m, c);
        a4 = fma(a4, m, c);
        a5 = fma(a5, m, c);
        a6 = fma(a6, m, c);
        a7 = fma(a7, m, c);
        a8 = fma(a8, m, c);
        a9 = fma(a9, m, c);
        a10 = fma(a10, m, c);
        a11 = fma(a11, m, c);
        a12 = fma(a12, m, c);
        a13 = fma(a13, m, c);
        a14 = fma(a14, m, c);
        a15 = fma(a15, m, c);
        a16 = fma(a16, m, c);
        a17 = fma(a17, m, c);
        a18 = fma(a18, m, c);
        a19 = fma(a19, m, c);
        a20 = fma(a20, m, c);
        a21 = fma(a21, m, c);
        a22 = fma(a22, m, c);
        a23 = fma(a23, m, c);
        a24 = fma(a24, m, c);
        a25 = fma(a25, m, c);
        a26 = fma(a26, m, c);
        a27 = fma(a27, m, c);
        a28 = fma(a28, m, c);
        a29 = fma(a29, m, c);
        a30 = fma(a30, m, c);
        a31 = fma(a31, m, c);
    }
    dst[i] = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7 + a8 + a9 + a10 + a11 + a12 + a13 + a14 + a15 + a16 + a17 + a18 + a19 + a20 + a21 + a22 + a23 + a24 + a25 + a26 + a27 + a28 + a29 + a30 + a31;
}
