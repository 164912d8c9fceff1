//! An [`OnnxModel`] written back as an ONNX file, so that other engines (onnxruntime, the
//! ONNX checker) run the graphs wgdepth builds from checkpoints and TFLite files: the same
//! nodes, the constants as little-endian `raw_data`, the ports with their declared shapes.

use prost::Message;

use super::proto::tensor_proto::DataType;
use super::proto::tensor_shape_proto::{Dimension, dimension};
use super::proto::type_proto;
use super::proto::{
    GraphProto, ModelProto, OperatorSetIdProto, TensorProto, TensorShapeProto, TypeProto,
    ValueInfoProto,
};
use super::{Data, Dim, OnnxModel, Port, Value};
use crate::error::{Error, Result};

/// The IR version written: that of the ONNX release that introduced the opset (opset 17, the
/// graphs wgdepth builds: IR 8, ONNX 1.12), so every runtime that reads the opset reads the file.
fn ir_version(opset: i64) -> i64 {
    match opset {
        ..=14 => 7,
        15..=18 => 8,
        19..=20 => 9,
        21..=22 => 10,
        _ => 11,
    }
}

/// `model` as the bytes of an ONNX file (`ModelProto`), or an error naming the port whose
/// element type ONNX has no name for.
pub fn encode(model: &OnnxModel) -> Result<Vec<u8>> {
    let ports = |ports: &[Port]| -> Result<Vec<ValueInfoProto>> {
        ports.iter().map(|p| port(p, &model.file)).collect()
    };
    // Sorted by name, so that one model always writes the same bytes.
    let mut names: Vec<&String> = model.initializers.keys().collect();
    names.sort();
    let graph = GraphProto {
        name: Some("wgdepth".into()),
        node: model.nodes.clone(),
        initializer: names
            .into_iter()
            .map(|name| tensor(name, &model.initializers[name]))
            .collect(),
        input: ports(&model.inputs)?,
        output: ports(&model.outputs)?,
        ..Default::default()
    };
    let proto = ModelProto {
        ir_version: Some(ir_version(model.opset)),
        opset_import: vec![OperatorSetIdProto {
            domain: Some(String::new()),
            version: Some(model.opset),
        }],
        producer_name: Some("wgdepth".into()),
        producer_version: Some(env!("CARGO_PKG_VERSION").into()),
        doc_string: (!model.producer.is_empty())
            .then(|| format!("written by wgdepth from {}", model.producer)),
        graph: Some(graph),
        ..Default::default()
    };
    Ok(proto.encode_to_vec())
}

/// Constant `name`: f32 as FLOAT, integers as INT64 (every integer the lowering reads is a
/// shape, an axis or an index, which ONNX types INT64).
fn tensor(name: &str, v: &Value) -> TensorProto {
    let (data_type, raw_data): (DataType, Vec<u8>) = match &v.data {
        Data::F32(x) => (
            DataType::Float,
            x.iter().flat_map(|f| f.to_le_bytes()).collect(),
        ),
        Data::I64(x) => (
            DataType::Int64,
            x.iter().flat_map(|i| i.to_le_bytes()).collect(),
        ),
    };
    TensorProto {
        name: Some(name.into()),
        dims: v.dims.iter().map(|&d| d as i64).collect(),
        data_type: Some(data_type as i32),
        raw_data: Some(raw_data),
        ..Default::default()
    }
}

/// A graph input or output with its element type and shape; a resizable dimension is written
/// at its current size.
fn port(p: &Port, file: &str) -> Result<ValueInfoProto> {
    let elem = DataType::from_str_name(&p.elem).ok_or_else(|| {
        Error::checkpoint(
            file,
            format!(
                "port '{}' has element type '{}', which ONNX does not name",
                p.name, p.elem
            ),
        )
    })?;
    let dim = p
        .dims
        .iter()
        .map(|d| Dimension {
            value: match d {
                Dim::Fixed(n) | Dim::Resizable(n) => Some(dimension::Value::DimValue(*n as i64)),
                Dim::Free(name) if name.is_empty() => None,
                Dim::Free(name) => Some(dimension::Value::DimParam(name.clone())),
            },
            ..Default::default()
        })
        .collect();
    Ok(ValueInfoProto {
        name: Some(p.name.clone()),
        r#type: Some(TypeProto {
            value: Some(type_proto::Value::TensorType(type_proto::Tensor {
                elem_type: Some(elem as i32),
                shape: (!p.dims.is_empty()).then_some(TensorShapeProto { dim }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::import::onnx::build::{Writer, int_attr};

    /// A graph with an f32 and an i64 constant, a scalar, a free and a resizable dimension
    /// reads back as the same model.
    #[test]
    fn a_written_model_reads_back_as_itself() {
        let mut w = Writer::default();
        let k = w.constant(
            "k",
            vec![2, 3, 1, 1],
            Data::F32(vec![1.5, -2.0, 0.25, 3.0, 0.0, -1e-7]),
        );
        let axes = w.constant("axes", vec![1], Data::I64(vec![1]));
        w.constant("s", vec![], Data::F32(vec![0.5]));
        let conv = w.op("conv", "Conv", &["image", &k], vec![int_attr("group", 1)]);
        w.op(
            "out",
            "ReduceMean",
            &[&conv, &axes],
            vec![int_attr("keepdims", 1)],
        );
        let mut model = w.finish("mine.onnx".into(), "a test", "image", "out");
        model.inputs[0].dims[3] = Dim::Resizable(7);
        let bytes = encode(&model).unwrap();
        let back = OnnxModel::parse(&bytes, "mine.onnx", None).unwrap();
        assert_eq!(back.nodes, model.nodes);
        assert_eq!(back.initializers, model.initializers);
        assert_eq!(back.opset, model.opset);
        assert_eq!(back.outputs, model.outputs);
        // ONNX has no resizable dimension: it reads back as the size it was written at.
        assert_eq!(back.inputs[0].dims[3], Dim::Fixed(7));
        assert_eq!(back.inputs[0].dims[..3], model.inputs[0].dims[..3]);
        assert_eq!(bytes, encode(&model).unwrap(), "two writes differ");
    }

    #[test]
    fn an_element_type_onnx_does_not_name_is_refused_by_port() {
        let mut model = Writer::default().finish("m.onnx".into(), "", "x", "y");
        model.outputs[0].elem = "FLOAT128".into();
        let e = encode(&model).unwrap_err().to_string();
        assert!(
            e.contains("m.onnx") && e.contains("'y'") && e.contains("FLOAT128"),
            "{e}"
        );
    }
}
