//! ONNX nodes and attributes written by wgdepth itself: the graphs rewritten from TFLite
//! ([`crate::import::tflite::to_onnx`]) and built from a checkpoint's state dict
//! ([`crate::models::monodepth2`]) are ONNX, so one lowering runs them all.

use std::collections::HashMap;

use super::proto::{AttributeProto, NodeProto, attribute_proto::AttributeType};
use super::{Data, Dim, OnnxModel, Port, Value};

/// An INT attribute.
pub fn int_attr(name: &str, v: i64) -> AttributeProto {
    AttributeProto {
        name: Some(name.into()),
        i: Some(v),
        r#type: Some(AttributeType::Int as i32),
        ..Default::default()
    }
}

/// An INTS attribute.
pub fn ints_attr(name: &str, v: &[i64]) -> AttributeProto {
    AttributeProto {
        name: Some(name.into()),
        ints: v.to_vec(),
        r#type: Some(AttributeType::Ints as i32),
        ..Default::default()
    }
}

/// A FLOAT attribute.
pub fn float_attr(name: &str, v: f32) -> AttributeProto {
    AttributeProto {
        name: Some(name.into()),
        f: Some(v),
        r#type: Some(AttributeType::Float as i32),
        ..Default::default()
    }
}

/// A STRING attribute.
pub fn text_attr(name: &str, v: &str) -> AttributeProto {
    AttributeProto {
        name: Some(name.into()),
        s: Some(v.as_bytes().to_vec()),
        r#type: Some(AttributeType::String as i32),
        ..Default::default()
    }
}

/// A node `name` of `op` from `inputs` to the one value `output`.
pub fn node(
    name: &str,
    op: &str,
    inputs: &[&str],
    output: &str,
    attrs: Vec<AttributeProto>,
) -> NodeProto {
    NodeProto {
        name: Some(name.into()),
        op_type: Some(op.into()),
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.into()],
        attribute: attrs,
        ..Default::default()
    }
}

/// A graph being written from a checkpoint: its nodes, each named by (and writing) one value,
/// and its constants.
#[derive(Default)]
pub struct Writer {
    /// The nodes, in the order they run.
    pub nodes: Vec<NodeProto>,
    /// The constants by name.
    pub inits: HashMap<String, Value>,
}

impl Writer {
    /// Constant `name`, returned for use as an input.
    pub fn constant(&mut self, name: &str, dims: Vec<usize>, data: Data) -> String {
        self.inits.insert(name.to_string(), Value { dims, data });
        name.to_string()
    }

    /// Node `name` of `op`, whose output is named `name` too.
    pub fn op(
        &mut self,
        name: &str,
        op: &str,
        inputs: &[&str],
        attrs: Vec<AttributeProto>,
    ) -> String {
        self.nodes.push(node(name, op, inputs, name, attrs));
        name.to_string()
    }

    /// `x` reflection-padded by one pixel on each side (node `name`).
    pub fn reflect_pad1(&mut self, name: &str, x: &str) -> String {
        let pads = self.constant(
            &format!("{name}.pads"),
            vec![8],
            Data::I64(vec![0, 0, 1, 1, 0, 0, 1, 1]),
        );
        self.op(name, "Pad", &[x, &pads], vec![text_attr("mode", "reflect")])
    }

    /// The graph from `input` (`[1, 3, H, W]`, H and W free) to `output` (`[1, 1, H, W]`).
    pub fn finish(self, file: String, producer: &str, input: &str, output: &str) -> OnnxModel {
        let dims = |c: usize| {
            vec![
                Dim::Fixed(1),
                Dim::Fixed(c),
                Dim::Free("height".into()),
                Dim::Free("width".into()),
            ]
        };
        let port = |name: &str, c| Port {
            name: name.into(),
            elem: "FLOAT".into(),
            dims: dims(c),
        };
        OnnxModel {
            file,
            opset: 17,
            nodes: self.nodes,
            initializers: self.inits,
            inputs: vec![port(input, 3)],
            outputs: vec![port(output, 1)],
            producer: producer.into(),
        }
    }
}
