// Shared epilogue, prepended to every kernel that produces activations (see
// src/gpu/shader.rs). ACT and ACT_PARAM are pipeline override constants, so each
// pipeline compiles to exactly one branch.
//   0 none, 1 ReLU, 2 ReLU6, 3 LeakyReLU(ACT_PARAM), 4 sigmoid, 5 ACT_PARAM * sigmoid,
//   6 ELU(ACT_PARAM), 7 tanh, 8 hard swish, 9 hard sigmoid(ACT_PARAM, 0.5), 10 softplus,
//   11 reciprocal
override ACT: u32 = 0u;
override ACT_PARAM: f32 = 0.0;

fn activate4(v: vec4<f32>) -> vec4<f32> {
    if (ACT == 1u) {
        return max(v, vec4<f32>(0.0));
    } else if (ACT == 2u) {
        return clamp(v, vec4<f32>(0.0), vec4<f32>(6.0));
    } else if (ACT == 3u) {
        return select(v * ACT_PARAM, v, v > vec4<f32>(0.0));
    } else if (ACT == 4u) {
        return 1.0 / (1.0 + exp(-v));
    } else if (ACT == 5u) {
        return ACT_PARAM / (1.0 + exp(-v));
    } else if (ACT == 6u) {
        return select(ACT_PARAM * (exp(v) - 1.0), v, v > vec4<f32>(0.0));
    } else if (ACT == 7u) {
        // exp of a non-positive argument cannot overflow (tanh itself may, as inf / inf).
        let t = exp(-2.0 * abs(v));
        let m = (1.0 - t) / (1.0 + t);
        return select(m, -m, v < vec4<f32>(0.0));
    } else if (ACT == 8u) {
        return v * clamp(v / 6.0 + 0.5, vec4<f32>(0.0), vec4<f32>(1.0));
    } else if (ACT == 9u) {
        return clamp(ACT_PARAM * v + 0.5, vec4<f32>(0.0), vec4<f32>(1.0));
    } else if (ACT == 10u) {
        return select(log(1.0 + exp(v)), v, v > vec4<f32>(20.0));
    } else if (ACT == 11u) {
        return 1.0 / v;
    }
    return v;
}

fn activate(v: f32) -> f32 {
    return activate4(vec4<f32>(v)).x;
}
