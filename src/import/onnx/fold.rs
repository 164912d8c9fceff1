//! Constant folding: the shape arithmetic exporters emit (PyTorch's TorchScript exporter
//! computes pads and resize sizes with Shape, Gather, Slice, Concat, Cast, Unsqueeze and
//! arithmetic) evaluated at load, once every input size is known, so what reaches the engine
//! is constants. Every op here works on small [`Value`]s with numpy broadcasting.

use super::proto::NodeProto;
use super::{Data, Value, attribute, tensor_value};

/// The ops [`eval`] folds when all their inputs are constants.
pub const FOLDED: &[&str] = &[
    "Add",
    "Cast",
    "Ceil",
    "Clip",
    "Concat",
    "ConstantOfShape",
    "Div",
    "Floor",
    "Gather",
    "Identity",
    "Max",
    "Min",
    "Mul",
    "Neg",
    "Range",
    "Reshape",
    "Slice",
    "Squeeze",
    "Sub",
    "Transpose",
    "Unsqueeze",
];

/// Integer attribute `name` of `node`, or `default`.
pub fn int_attr(node: &NodeProto, name: &str, default: i64) -> i64 {
    attribute(node, name).map_or(default, |a| a.i())
}

/// Integer list attribute `name` of `node` (empty when absent).
pub fn ints_attr(node: &NodeProto, name: &str) -> Vec<i64> {
    attribute(node, name).map_or_else(Vec::new, |a| a.ints.clone())
}

/// The value of a `Constant` node.
pub fn constant(node: &NodeProto) -> Result<Value, String> {
    if let Some(a) = attribute(node, "value") {
        let t = a.t.as_ref().ok_or("attribute 'value' holds no tensor")?;
        // External data was read (and checked) when the model was verified; a Constant's
        // tensor is inline.
        return tensor_value(t, None);
    }
    if let Some(a) = attribute(node, "value_float") {
        return Ok(Value {
            dims: vec![],
            data: Data::F32(vec![a.f()]),
        });
    }
    if let Some(a) = attribute(node, "value_floats") {
        return Ok(Value {
            dims: vec![a.floats.len()],
            data: Data::F32(a.floats.clone()),
        });
    }
    if let Some(a) = attribute(node, "value_int") {
        return Ok(Value {
            dims: vec![],
            data: Data::I64(vec![a.i()]),
        });
    }
    if let Some(a) = attribute(node, "value_ints") {
        return Ok(Value::ints(a.ints.clone()));
    }
    Err("a Constant with none of value, value_float(s), value_int(s)".into())
}

/// Normalises a possibly negative `axis` over `rank` dimensions (`rank + 1` for Unsqueeze).
fn axis(a: i64, rank: usize) -> Result<usize, String> {
    let r = rank as i64;
    let v = if a < 0 { a + r } else { a };
    if (0..r).contains(&v) {
        Ok(v as usize)
    } else {
        Err(format!("axis {a} is out of range for rank {rank}"))
    }
}

/// Row-major strides of `dims`.
fn strides(dims: &[usize]) -> Vec<usize> {
    let mut s = vec![1; dims.len()];
    for i in (0..dims.len().saturating_sub(1)).rev() {
        s[i] = s[i + 1] * dims[i + 1];
    }
    s
}

/// A value of `dims` whose element `i` is element `src(i)` of `v`.
fn gather_elems(
    v: &Value,
    dims: Vec<usize>,
    src: impl Fn(usize) -> usize,
) -> Result<Value, String> {
    let n = checked_count(&dims)?;
    let data = match &v.data {
        Data::F32(x) => Data::F32((0..n).map(|i| x[src(i)]).collect()),
        Data::I64(x) => Data::I64((0..n).map(|i| x[src(i)]).collect()),
    };
    Ok(Value { dims, data })
}

/// Folded values stay small: they are shape arithmetic and weights, never images.
const MAX_FOLDED: usize = 1 << 24;

/// The element count of `dims`, at most [`MAX_FOLDED`].
fn checked_count(dims: &[usize]) -> Result<usize, String> {
    dims.iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .filter(|&n| n <= MAX_FOLDED)
        .ok_or_else(|| {
            format!("a folded value of shape {dims:?} has more than {MAX_FOLDED} elements")
        })
}

/// Multi-index of flat `i` over `dims`.
fn unflatten(mut i: usize, dims: &[usize]) -> Vec<usize> {
    let mut idx = vec![0; dims.len()];
    for d in (0..dims.len()).rev() {
        if dims[d] > 0 {
            idx[d] = i % dims[d];
            i /= dims[d];
        }
    }
    idx
}

/// numpy broadcasting of two elementwise operands.
fn binary(
    a: &Value,
    b: &Value,
    f: impl Fn(f64, f64) -> f64,
    int: impl Fn(i64, i64) -> Option<i64>,
) -> Result<Value, String> {
    let rank = a.dims.len().max(b.dims.len());
    let pad = |d: &[usize]| {
        let mut v = vec![1; rank - d.len()];
        v.extend_from_slice(d);
        v
    };
    let (da, db) = (pad(&a.dims), pad(&b.dims));
    let mut dims = Vec::with_capacity(rank);
    for (&x, &y) in da.iter().zip(&db) {
        dims.push(match (x, y) {
            (x, y) if x == y => x,
            (1, y) => y,
            (x, 1) => x,
            _ => {
                return Err(format!(
                    "shapes {:?} and {:?} do not broadcast",
                    a.dims, b.dims
                ));
            }
        });
    }
    let (sa, sb) = (strides(&da), strides(&db));
    let at = |idx: &[usize], d: &[usize], s: &[usize]| -> usize {
        idx.iter()
            .zip(d)
            .zip(s)
            .map(|((&i, &n), &st)| if n == 1 { 0 } else { i * st })
            .sum()
    };
    let n = checked_count(&dims)?;
    let data = match (&a.data, &b.data) {
        (Data::I64(x), Data::I64(y)) => {
            let mut out = Vec::with_capacity(n);
            for i in 0..n {
                let idx = unflatten(i, &dims);
                let r = int(x[at(&idx, &da, &sa)], y[at(&idx, &db, &sb)])
                    .ok_or("integer overflow or division by zero")?;
                out.push(r);
            }
            Data::I64(out)
        }
        _ => {
            let (x, y) = (a.floats(), b.floats());
            Data::F32(
                (0..n)
                    .map(|i| {
                        let idx = unflatten(i, &dims);
                        f(x[at(&idx, &da, &sa)] as f64, y[at(&idx, &db, &sb)] as f64) as f32
                    })
                    .collect(),
            )
        }
    };
    Ok(Value { dims, data })
}

/// Evaluates `node` on constant `inputs` (`None` where an optional input is absent).
pub fn eval(node: &NodeProto, inputs: &[Option<&Value>]) -> Result<Value, String> {
    let input = |i: usize| arg(inputs, i);
    let x = input(0);
    match node.op_type() {
        "Identity" => x.cloned(),
        "Add" => binary(x?, input(1)?, |a, b| a + b, i64::checked_add),
        "Sub" => binary(x?, input(1)?, |a, b| a - b, i64::checked_sub),
        "Mul" => binary(x?, input(1)?, |a, b| a * b, i64::checked_mul),
        "Div" => binary(
            x?,
            input(1)?,
            |a, b| a / b,
            |a, b| {
                // ONNX integer Div truncates toward zero, as C does.
                a.checked_div(b)
            },
        ),
        "Max" => binary(x?, input(1)?, f64::max, |a, b| Some(a.max(b))),
        "Min" => binary(x?, input(1)?, f64::min, |a, b| Some(a.min(b))),
        "Clip" => fold_clip(node, inputs),
        "Neg" | "Floor" | "Ceil" => fold_unary(node, inputs),
        "Cast" => fold_cast(node, inputs),
        "Unsqueeze" | "Squeeze" => fold_squeeze(node, inputs),
        "Reshape" => fold_reshape(node, inputs),
        "Concat" => fold_concat(node, inputs),
        "Gather" => fold_gather(node, inputs),
        "Slice" => fold_slice(node, inputs),
        "Transpose" => fold_transpose(node, inputs),
        "ConstantOfShape" => fold_constant_of_shape(node, inputs),
        "Range" => fold_range(node, inputs),
        other => Err(format!("{other} is not folded")),
    }
}

/// Input `i`, which must be given.
fn arg<'a>(inputs: &[Option<&'a Value>], i: usize) -> Result<&'a Value, String> {
    inputs
        .get(i)
        .copied()
        .flatten()
        .ok_or_else(|| format!("input {i} is missing"))
}

/// `Clip` folded: the bounds from inputs 1 and 2 (opset 11) or the `min` and `max`
/// attributes (opset 6), each optional. timm's exportable SAME pads clamp a computed pad at 0
/// this way.
fn fold_clip(node: &NodeProto, inputs: &[Option<&Value>]) -> Result<Value, String> {
    let mut v = arg(inputs, 0)?.clone();
    let scalar = |name: &str| {
        attribute(node, name).map(|a| Value {
            dims: vec![],
            data: Data::F32(vec![a.f()]),
        })
    };
    let (lo, hi) = (scalar("min"), scalar("max"));
    let lo = inputs.get(1).copied().flatten().or(lo.as_ref());
    let hi = inputs.get(2).copied().flatten().or(hi.as_ref());
    for (bound, upper) in [(lo, false), (hi, true)] {
        let Some(b) = bound else { continue };
        if b.dims.iter().product::<usize>() != 1 {
            return Err(format!("Clip bound of shape {:?} is not a scalar", b.dims));
        }
        // A scalar bound keeps the input's shape and, cast to it, its type.
        let b = match (&v.data, &b.data) {
            (Data::I64(_), Data::F32(_)) => Value {
                dims: vec![],
                data: Data::I64(b.to_ints()),
            },
            _ => Value {
                dims: vec![],
                data: b.data.clone(),
            },
        };
        v = if upper {
            binary(&v, &b, f64::min, |a, b| Some(a.min(b)))?
        } else {
            binary(&v, &b, f64::max, |a, b| Some(a.max(b)))?
        };
    }
    Ok(v)
}

/// `Neg`, `Floor` and `Ceil` folded.
fn fold_unary(node: &NodeProto, inputs: &[Option<&Value>]) -> Result<Value, String> {
    let x = arg(inputs, 0);
    let v = x?;
    let f = match node.op_type() {
        "Neg" => |a: f32| -a,
        "Floor" => f32::floor,
        _ => f32::ceil,
    };
    Ok(match &v.data {
        Data::F32(d) => Value {
            dims: v.dims.clone(),
            data: Data::F32(d.iter().map(|&a| f(a)).collect()),
        },
        Data::I64(d) if node.op_type() == "Neg" => Value {
            dims: v.dims.clone(),
            data: Data::I64(d.iter().map(|&a| -a).collect()),
        },
        Data::I64(_) => v.clone(),
    })
}

/// `Cast` folded.
fn fold_cast(node: &NodeProto, inputs: &[Option<&Value>]) -> Result<Value, String> {
    let x = arg(inputs, 0);
    let v = x?;
    let to = int_attr(node, "to", 1);
    // FLOAT, FLOAT16, DOUBLE, BFLOAT16 are floats; the rest are integers or BOOL.
    let data = if matches!(to, 1 | 10 | 11 | 16) {
        Data::F32(v.floats())
    } else if to == 9 {
        Data::I64(v.floats().iter().map(|&a| (a != 0.0) as i64).collect())
    } else {
        Data::I64(v.to_ints())
    };
    Ok(Value {
        dims: v.dims.clone(),
        data,
    })
}

/// `Unsqueeze` and `Squeeze` folded (axes from the input, opset 13, or the attribute).
fn fold_squeeze(node: &NodeProto, inputs: &[Option<&Value>]) -> Result<Value, String> {
    let x = arg(inputs, 0);
    let v = x?;
    let axes = match inputs.get(1).copied().flatten() {
        Some(a) => a.to_ints(),
        None => ints_attr(node, "axes"),
    };
    let mut dims = v.dims.clone();
    if node.op_type() == "Unsqueeze" {
        let rank = dims.len() + axes.len();
        let mut ax: Vec<usize> = axes
            .iter()
            .map(|&a| axis(a, rank))
            .collect::<Result<_, _>>()?;
        ax.sort_unstable();
        if ax.windows(2).any(|w| w[0] == w[1]) {
            return Err(format!("Unsqueeze axes {axes:?} repeat an axis"));
        }
        // Distinct and sorted, each axis is at most the rank reached so far.
        for a in ax {
            dims.insert(a, 1);
        }
    } else if axes.is_empty() {
        dims.retain(|&d| d != 1);
    } else {
        let mut ax: Vec<usize> = axes
            .iter()
            .map(|&a| axis(a, dims.len()))
            .collect::<Result<_, _>>()?;
        ax.sort_unstable();
        ax.dedup();
        for a in ax.into_iter().rev() {
            if dims[a] != 1 {
                return Err(format!("cannot squeeze axis {a} of size {}", dims[a]));
            }
            dims.remove(a);
        }
    }
    Ok(Value {
        dims,
        data: v.data.clone(),
    })
}

/// `Reshape` folded.
fn fold_reshape(node: &NodeProto, inputs: &[Option<&Value>]) -> Result<Value, String> {
    let x = arg(inputs, 0);
    let input = |i: usize| arg(inputs, i);
    let v = x?;
    let spec = input(1)?.to_ints();
    let allowzero = int_attr(node, "allowzero", 0) != 0;
    let mut dims = Vec::with_capacity(spec.len());
    let mut infer = None;
    for (i, &s) in spec.iter().enumerate() {
        match s {
            -1 if infer.is_none() => {
                infer = Some(i);
                dims.push(1);
            }
            0 if !allowzero => dims.push(
                *v.dims
                    .get(i)
                    .ok_or("a 0 in the shape past the input's rank")?,
            ),
            s if s >= 0 => dims.push(s as usize),
            _ => return Err(format!("invalid target shape {spec:?}")),
        }
    }
    let known = checked_count(&dims)?;
    if let Some(i) = infer {
        if known == 0 || v.len() % known != 0 {
            return Err(format!("cannot reshape {:?} to {spec:?}", v.dims));
        }
        dims[i] = v.len() / known;
    }
    if checked_count(&dims)? != v.len() {
        return Err(format!("cannot reshape {:?} to {spec:?}", v.dims));
    }
    Ok(Value {
        dims,
        data: v.data.clone(),
    })
}

/// `Concat` folded.
fn fold_concat(node: &NodeProto, inputs: &[Option<&Value>]) -> Result<Value, String> {
    let vs: Vec<&Value> = (0..inputs.len())
        .map(|i| arg(inputs, i))
        .collect::<Result<_, _>>()?;
    let first = vs.first().ok_or("no inputs")?;
    let rank = first.dims.len().max(1);
    let ax = axis(int_attr(node, "axis", 0), rank)?;
    let norm = |v: &Value| {
        if v.dims.is_empty() {
            vec![1]
        } else {
            v.dims.clone()
        }
    };
    let mut dims = norm(first);
    dims[ax] = 0;
    for v in &vs {
        let d = norm(v);
        if d.len() != dims.len() || d.iter().enumerate().any(|(i, &n)| i != ax && n != dims[i]) {
            return Err(format!("Concat of shapes that differ off axis {ax}"));
        }
        dims[ax] += d[ax];
    }
    let outer: usize = dims[..ax].iter().product();
    let mut f32s = Vec::new();
    let mut i64s = Vec::new();
    let floats = vs.iter().any(|v| matches!(v.data, Data::F32(_)));
    for o in 0..outer {
        for v in &vs {
            let d = norm(v);
            let chunk: usize = d[ax..].iter().product();
            let range = o * chunk..(o + 1) * chunk;
            if floats {
                f32s.extend_from_slice(&v.floats()[range]);
            } else {
                i64s.extend_from_slice(&v.to_ints()[range]);
            }
        }
    }
    let data = if floats {
        Data::F32(f32s)
    } else {
        Data::I64(i64s)
    };
    Ok(Value { dims, data })
}

/// `Gather` folded.
fn fold_gather(node: &NodeProto, inputs: &[Option<&Value>]) -> Result<Value, String> {
    let x = arg(inputs, 0);
    let input = |i: usize| arg(inputs, i);
    let (v, idx) = (x?, input(1)?);
    let ax = axis(int_attr(node, "axis", 0), v.dims.len())?;
    let n = v.dims[ax] as i64;
    let ids: Vec<usize> = idx
        .to_ints()
        .iter()
        .map(|&i| {
            let j = if i < 0 { i + n } else { i };
            if (0..n).contains(&j) {
                Ok(j as usize)
            } else {
                Err(format!("index {i} out of range for size {n}"))
            }
        })
        .collect::<Result<_, _>>()?;
    let mut dims = v.dims[..ax].to_vec();
    dims.extend_from_slice(&idx.dims);
    dims.extend_from_slice(&v.dims[ax + 1..]);
    let inner: usize = v.dims[ax + 1..].iter().product();
    let per = ids.len() * inner;
    gather_elems(v, dims, |i| {
        let (o, r) = (i / per.max(1), i % per.max(1));
        (o * v.dims[ax] + ids[r / inner.max(1)]) * inner + r % inner.max(1)
    })
}

/// `Slice` folded.
fn fold_slice(_node: &NodeProto, inputs: &[Option<&Value>]) -> Result<Value, String> {
    let x = arg(inputs, 0);
    let input = |i: usize| arg(inputs, i);
    let v = x?;
    let starts = input(1)?.to_ints();
    let ends = input(2)?.to_ints();
    let axes = match inputs.get(3).copied().flatten() {
        Some(a) => a.to_ints(),
        None => (0..starts.len() as i64).collect(),
    };
    let steps = match inputs.get(4).copied().flatten() {
        Some(s) => s.to_ints(),
        None => vec![1; starts.len()],
    };
    let rank = v.dims.len();
    let mut begin = vec![0i64; rank];
    let mut step = vec![1i64; rank];
    let mut dims = v.dims.clone();
    for (k, &start) in starts.iter().enumerate() {
        let a = axis(*axes.get(k).ok_or("Slice axes shorter than starts")?, rank)?;
        let n = v.dims[a] as i64;
        let s = *steps.get(k).ok_or("Slice steps shorter than starts")?;
        let e = *ends.get(k).ok_or("Slice ends shorter than starts")?;
        if s == 0 {
            return Err("Slice step 0".into());
        }
        let clampi = |x: i64, lo: i64, hi: i64| x.max(lo).min(hi);
        let norm = |x: i64| if x < 0 { x + n } else { x };
        let (b, e) = if s > 0 {
            (clampi(norm(start), 0, n), clampi(norm(e), 0, n))
        } else {
            (clampi(norm(start), -1, n - 1), clampi(norm(e), -1, n - 1))
        };
        let len = if s > 0 {
            (e - b + s - 1).div_euclid(s)
        } else {
            (b - e - s - 1).div_euclid(-s)
        };
        begin[a] = b;
        step[a] = s;
        dims[a] = len.max(0) as usize;
    }
    let st = strides(&v.dims);
    gather_elems(v, dims.clone(), |i| {
        unflatten(i, &dims)
            .iter()
            .enumerate()
            .map(|(d, &j)| (begin[d] + j as i64 * step[d]) as usize * st[d])
            .sum()
    })
}

/// `Transpose` folded.
fn fold_transpose(node: &NodeProto, inputs: &[Option<&Value>]) -> Result<Value, String> {
    let x = arg(inputs, 0);
    let v = x?;
    let rank = v.dims.len();
    let mut perm: Vec<usize> = ints_attr(node, "perm")
        .iter()
        .map(|&p| p as usize)
        .collect();
    if perm.is_empty() {
        perm = (0..rank).rev().collect();
    }
    let mut seen = perm.clone();
    seen.sort_unstable();
    if seen != (0..rank).collect::<Vec<_>>() {
        return Err(format!("perm {perm:?} is not a permutation of rank {rank}"));
    }
    let dims: Vec<usize> = perm.iter().map(|&p| v.dims[p]).collect();
    let st = strides(&v.dims);
    gather_elems(v, dims.clone(), |i| {
        unflatten(i, &dims)
            .iter()
            .zip(&perm)
            .map(|(&j, &p)| j * st[p])
            .sum()
    })
}

/// `ConstantOfShape` folded.
fn fold_constant_of_shape(node: &NodeProto, inputs: &[Option<&Value>]) -> Result<Value, String> {
    let x = arg(inputs, 0);
    let dims: Vec<usize> = x?
        .to_ints()
        .iter()
        .map(|&d| usize::try_from(d).map_err(|_| format!("negative dimension {d}")))
        .collect::<Result<_, _>>()?;
    let n = checked_count(&dims)?;
    let fill = match attribute(node, "value").and_then(|a| a.t.as_ref()) {
        Some(t) => tensor_value(t, None)?,
        None => Value {
            dims: vec![1],
            data: Data::F32(vec![0.0]),
        },
    };
    let data = match fill.data {
        Data::F32(v) => Data::F32(vec![*v.first().ok_or("empty fill value")?; n]),
        Data::I64(v) => Data::I64(vec![*v.first().ok_or("empty fill value")?; n]),
    };
    Ok(Value { dims, data })
}

/// `Range` folded.
fn fold_range(_node: &NodeProto, inputs: &[Option<&Value>]) -> Result<Value, String> {
    let x = arg(inputs, 0);
    let input = |i: usize| arg(inputs, i);
    let (s, l, d) = (x?, input(1)?, input(2)?);
    match (&s.data, &l.data, &d.data) {
        (Data::I64(s), Data::I64(l), Data::I64(d)) => {
            let scalar = |v: &Vec<i64>| v.first().copied().ok_or("Range of an empty operand");
            let (s, l, d) = (scalar(s)?, scalar(l)?, scalar(d)?);
            if d == 0 {
                return Err("Range delta 0".into());
            }
            let n = ((l - s) as f64 / d as f64).ceil().max(0.0) as usize;
            if n > 1 << 24 {
                return Err(format!("Range of {n} elements"));
            }
            Ok(Value::ints((0..n as i64).map(|i| s + i * d).collect()))
        }
        _ => {
            let scalar = |v: &Value| {
                v.floats()
                    .first()
                    .copied()
                    .ok_or("Range of an empty operand")
            };
            let (s, l, d) = (scalar(s)?, scalar(l)?, scalar(d)?);
            let n = ((l - s) / d).ceil().max(0.0) as usize;
            if d == 0.0 || n > 1 << 24 {
                return Err("Range of no or too many elements".into());
            }
            Ok(Value {
                dims: vec![n],
                data: Data::F32((0..n).map(|i| s + i as f32 * d).collect()),
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(op: &str) -> NodeProto {
        NodeProto {
            op_type: Some(op.into()),
            ..Default::default()
        }
    }

    fn ints(v: &[i64]) -> Value {
        Value::ints(v.to_vec())
    }

    /// PyTorch's pad arithmetic for a 3x3 'same' pad on a 7-wide input, hand-worked: shape
    /// [1,3,5,7] -> Gather(3) = 7 -> (7 - 1) / 2 = 3.
    #[test]
    fn shape_arithmetic_folds() {
        let shape = ints(&[1, 3, 5, 7]);
        let w = eval(
            &node("Gather"),
            &[
                Some(&shape),
                Some(&Value {
                    dims: vec![],
                    data: Data::I64(vec![3]),
                }),
            ],
        )
        .unwrap();
        assert_eq!(
            w,
            Value {
                dims: vec![],
                data: Data::I64(vec![7])
            }
        );
        let half = eval(
            &node("Div"),
            &[
                Some(&eval(&node("Sub"), &[Some(&w), Some(&ints(&[1]))]).unwrap()),
                Some(&ints(&[2])),
            ],
        )
        .unwrap();
        assert_eq!(half.to_ints(), vec![3]);
        // Integer division truncates toward zero: -7 / 2 = -3.
        assert_eq!(
            eval(&node("Div"), &[Some(&ints(&[-7])), Some(&ints(&[2]))])
                .unwrap()
                .to_ints(),
            vec![-3]
        );
    }

    /// timm's exportable SAME pad, hand-worked: a 3x3 stride-2 conv on 7 pixels needs
    /// (ceil(7 / 2) - 1) * 2 + 3 - 7 = 0, on 8 pixels 1, and on 5 with stride 1 and a 1x1
    /// kernel -4, clamped to 0; the bounds as opset 11 inputs (min only, then both) or
    /// opset 6 attributes; an integer input keeps its type.
    #[test]
    fn clip_of_a_computed_pad_folds() {
        let pads = ints(&[0, 1, -4]);
        let zero = ints(&[0]);
        let c = eval(&node("Clip"), &[Some(&pads), Some(&zero)]).unwrap();
        assert_eq!(c, ints(&[0, 1, 0]));
        let c = eval(&node("Clip"), &[Some(&pads), None, Some(&zero)]).unwrap();
        assert_eq!(c, ints(&[0, 0, -4]));
        let mut old = node("Clip");
        old.attribute = vec![
            super::super::proto::AttributeProto {
                name: Some("min".into()),
                f: Some(-1.0),
                ..Default::default()
            },
            super::super::proto::AttributeProto {
                name: Some("max".into()),
                f: Some(0.5),
                ..Default::default()
            },
        ];
        let f = Value {
            dims: vec![3],
            data: Data::F32(vec![-2.0, 0.25, 3.0]),
        };
        assert_eq!(
            eval(&old, &[Some(&f)]).unwrap().floats(),
            vec![-1.0, 0.25, 0.5]
        );
        let e = eval(&node("Clip"), &[Some(&pads), Some(&ints(&[0, 1]))]).unwrap_err();
        assert!(e.contains("not a scalar"), "{e}");
    }

    /// Slice with negative starts and steps, Concat, Unsqueeze and broadcasting, hand-worked.
    #[test]
    fn slices_concats_and_broadcasts() {
        let v = ints(&[10, 11, 12, 13, 14]);
        let s = eval(
            &node("Slice"),
            &[
                Some(&v),
                Some(&ints(&[-2])),
                Some(&ints(&[0])),
                None,
                Some(&ints(&[-1])),
            ],
        )
        .unwrap();
        assert_eq!(s.to_ints(), vec![13, 12, 11]);
        let s = eval(
            &node("Slice"),
            &[
                Some(&v),
                Some(&ints(&[1])),
                Some(&ints(&[i64::MAX])),
                None,
                Some(&ints(&[2])),
            ],
        )
        .unwrap();
        assert_eq!(s.to_ints(), vec![11, 13]);
        let c = eval(&node("Concat"), &[Some(&ints(&[1, 2])), Some(&ints(&[3]))]).unwrap();
        assert_eq!(c, ints(&[1, 2, 3]));
        let m = Value {
            dims: vec![2, 1],
            data: Data::I64(vec![1, 2]),
        };
        let b = eval(&node("Mul"), &[Some(&m), Some(&ints(&[1, 10, 100]))]).unwrap();
        assert_eq!(b.dims, vec![2, 3]);
        assert_eq!(b.to_ints(), vec![1, 10, 100, 2, 20, 200]);
        let mut un = node("Unsqueeze");
        un.attribute.push(super::super::proto::AttributeProto {
            name: Some("axes".into()),
            ints: vec![0],
            ..Default::default()
        });
        assert_eq!(
            eval(
                &un,
                &[Some(&Value {
                    dims: vec![],
                    data: Data::I64(vec![4])
                })]
            )
            .unwrap(),
            ints(&[4])
        );
    }

    #[test]
    fn transpose_and_reshape() {
        let v = Value {
            dims: vec![2, 3],
            data: Data::I64(vec![0, 1, 2, 3, 4, 5]),
        };
        let t = eval(&node("Transpose"), &[Some(&v)]).unwrap();
        assert_eq!(t.dims, vec![3, 2]);
        assert_eq!(t.to_ints(), vec![0, 3, 1, 4, 2, 5]);
        let r = eval(&node("Reshape"), &[Some(&v), Some(&ints(&[-1, 0]))]).unwrap();
        assert_eq!(r.dims, vec![2, 3]);
        assert!(eval(&node("Reshape"), &[Some(&v), Some(&ints(&[4, -1]))]).is_err());
    }
}
