use crate::ops::{Activation, Sigmoid};
use crate::tensor::Tensor;

/// `scale * sigmoid(x)` for every element.
pub fn sigmoid(input: &Tensor, p: &Sigmoid) -> Tensor {
    let act = Activation::ScaledSigmoid(p.scale);
    let data = input.data.iter().map(|&x| act.apply(x)).collect();
    Tensor::new(input.h, input.w, input.c, data)
}
