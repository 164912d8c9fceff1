//! Elementwise arithmetic of two image tensors (ONNX `Add`, `Sub`, `Mul`, `Div` of two computed
//! values), broadcast as ONNX broadcasts a batch of one: along each of height, width and
//! channels the two sizes are equal or one of them is 1 (a squeeze-and-excitation gate's one
//! pixel of C channels, a spatial attention map's one channel, a row or a column).

use super::Operation;
use super::reference;
use crate::tensor::{Shape, Tensor};

/// Which arithmetic.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinaryKind {
    /// `a + b`.
    Add,
    /// `a - b`.
    Sub,
    /// `a * b`.
    Mul,
    /// `a / b` (IEEE: a zero divisor gives an infinity or NaN, as ONNX's float division does).
    Div,
}

impl BinaryKind {
    /// The value of the kernel's `KIND` override constant.
    pub fn code(self) -> u32 {
        self as u32
    }

    /// The arithmetic on one pair.
    pub fn apply(self, a: f32, b: f32) -> f32 {
        match self {
            BinaryKind::Add => a + b,
            BinaryKind::Sub => a - b,
            BinaryKind::Mul => a * b,
            BinaryKind::Div => a / b,
        }
    }
}

/// `a op b` elementwise, either input broadcast along the axes where it has size 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Binary {
    /// The arithmetic.
    pub kind: BinaryKind,
}

impl Operation for Binary {
    fn label(&self) -> &'static str {
        match self.kind {
            BinaryKind::Add => "add",
            BinaryKind::Sub => "sub",
            BinaryKind::Mul => "mul",
            BinaryKind::Div => "div",
        }
    }

    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String> {
        super::expect_inputs(inputs, 2, self.label())?;
        let (a, b) = (inputs[0], inputs[1]);
        let axis = |x: usize, y: usize| (x == y || x == 1 || y == 1).then_some(x.max(y));
        match (axis(a.h, b.h), axis(a.w, b.w), axis(a.c, b.c)) {
            (Some(h), Some(w), Some(c)) => Ok(Shape { h, w, c }),
            _ => Err(format!(
                "{} of {a} and {b}: along each of height, width and channels the sizes must be \
                 equal or one of them 1",
                self.label()
            )),
        }
    }

    fn run_cpu(&self, inputs: &[&Tensor], out: Shape) -> Tensor {
        reference::binary(inputs[0], inputs[1], self, out)
    }
}

/// Where input `s` is read for the output element at `(y, x, c)`: its HWC strides, 0 along
/// each axis it is broadcast over (size 1).
pub fn broadcast_strides(s: Shape) -> [usize; 3] {
    let keep = |n: usize, stride: usize| if n == 1 { 0 } else { stride };
    [keep(s.h, s.w * s.c), keep(s.w, s.c), keep(s.c, 1)]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand-worked: a 2x2x3 map times its 2x2x1 mask, and a 1x2x1 row minus a 2x1x3 column.
    #[test]
    fn broadcasting_reads_the_size_one_axes_once() {
        let mul = Binary {
            kind: BinaryKind::Mul,
        };
        let x = Tensor::new(2, 2, 3, (1..=12).map(|v| v as f32).collect());
        let m = Tensor::new(2, 2, 1, vec![0.0, 1.0, 2.0, -1.0]);
        let shape = |t: &Tensor| Shape {
            h: t.h,
            w: t.w,
            c: t.c,
        };
        let out = mul.output_shape(&[shape(&x), shape(&m)]).unwrap();
        assert_eq!(out, Shape { h: 2, w: 2, c: 3 });
        let want = [
            0.0, 0.0, 0.0, 4.0, 5.0, 6.0, 14.0, 16.0, 18.0, -10.0, -11.0, -12.0,
        ];
        assert_eq!(mul.run_cpu(&[&x, &m], out).data, want);
        assert_eq!(mul.run_cpu(&[&m, &x], out).data, want);
        let sub = Binary {
            kind: BinaryKind::Sub,
        };
        let row = Tensor::new(1, 2, 1, vec![10.0, 20.0]);
        let col = Tensor::new(2, 1, 3, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let out = sub.output_shape(&[shape(&row), shape(&col)]).unwrap();
        assert_eq!(out, Shape { h: 2, w: 2, c: 3 });
        let want = [
            9.0, 8.0, 7.0, 19.0, 18.0, 17.0, 6.0, 5.0, 4.0, 16.0, 15.0, 14.0,
        ];
        assert_eq!(sub.run_cpu(&[&row, &col], out).data, want);
        let two = Shape { h: 2, w: 2, c: 2 };
        assert!(
            sub.output_shape(&[two, Shape { h: 2, w: 2, c: 3 }])
                .is_err()
        );
        assert_eq!(broadcast_strides(Shape { h: 5, w: 1, c: 4 }), [4, 0, 1]);
    }
}
