//! Generates the ONNX message types from the official `onnx.proto` (vendored beside the
//! reader, `src/import/onnx/onnx.proto`) with protox, a protobuf compiler in Rust, so the
//! build needs no `protoc`; prost writes them into `OUT_DIR`.

fn main() {
    let proto = "src/import/onnx/onnx.proto";
    println!("cargo:rerun-if-changed={proto}");
    let descriptors = protox::compile([proto], ["src/import/onnx"])
        .unwrap_or_else(|e| panic!("cannot compile {proto}: {e}"));
    prost_build::Config::new()
        .compile_fds(descriptors)
        .unwrap_or_else(|e| panic!("cannot generate the ONNX types from {proto}: {e}"));
}
