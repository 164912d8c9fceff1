//! WGSL sources, compiled into the binary. Kernels that produce activations get
//! `shaders/epilogue.wgsl` prepended, since WGSL has no `#include`.

/// One WGSL kernel of the engine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Shader {
    /// `shaders/conv2d.wgsl`.
    Conv2d,
    /// `shaders/depthwise_conv.wgsl`.
    Depthwise,
    /// `shaders/pointwise_conv.wgsl`.
    Pointwise,
    /// `shaders/resize.wgsl`.
    Resize,
    /// `shaders/sigmoid.wgsl`.
    Sigmoid,
    /// `shaders/roofline_fma.wgsl` (microbenchmark).
    RooflineFma,
    /// `shaders/roofline_copy.wgsl` (microbenchmark).
    RooflineCopy,
}

const EPILOGUE: &str = include_str!("../../shaders/epilogue.wgsl");

impl Shader {
    /// Every shader, for validation and pipeline warm-up.
    pub const ALL: [Shader; 7] = [
        Shader::Conv2d,
        Shader::Depthwise,
        Shader::Pointwise,
        Shader::Resize,
        Shader::Sigmoid,
        Shader::RooflineFma,
        Shader::RooflineCopy,
    ];

    /// The file name under `shaders/`.
    pub fn file(self) -> &'static str {
        match self {
            Shader::Conv2d => "conv2d.wgsl",
            Shader::Depthwise => "depthwise_conv.wgsl",
            Shader::Pointwise => "pointwise_conv.wgsl",
            Shader::Resize => "resize.wgsl",
            Shader::Sigmoid => "sigmoid.wgsl",
            Shader::RooflineFma => "roofline_fma.wgsl",
            Shader::RooflineCopy => "roofline_copy.wgsl",
        }
    }

    /// The complete WGSL source the GPU compiles.
    pub fn source(self) -> String {
        let (body, epilogue) = match self {
            Shader::Conv2d => (include_str!("../../shaders/conv2d.wgsl"), true),
            Shader::Depthwise => (include_str!("../../shaders/depthwise_conv.wgsl"), true),
            Shader::Pointwise => (include_str!("../../shaders/pointwise_conv.wgsl"), true),
            Shader::Resize => (include_str!("../../shaders/resize.wgsl"), false),
            Shader::Sigmoid => (include_str!("../../shaders/sigmoid.wgsl"), false),
            Shader::RooflineFma => (include_str!("../../shaders/roofline_fma.wgsl"), false),
            Shader::RooflineCopy => (include_str!("../../shaders/roofline_copy.wgsl"), false),
        };
        if epilogue {
            format!("{EPILOGUE}\n{body}")
        } else {
            body.to_string()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Parses and validates every shader with naga: a broken kernel fails here, with no GPU.
    #[test]
    fn every_shader_validates_with_naga() {
        for s in Shader::ALL {
            let src = s.source();
            let module = naga::front::wgsl::parse_str(&src)
                .unwrap_or_else(|e| panic!("{}: {}", s.file(), e.emit_to_string(&src)));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::all(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("{}: {}", s.file(), e.emit_to_string(&src)));
        }
    }

    /// Every file in shaders/ is either a kernel or the shared epilogue, so none goes unvalidated.
    #[test]
    fn every_wgsl_file_is_known() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/shaders");
        for entry in std::fs::read_dir(dir).unwrap() {
            let name = entry.unwrap().file_name().into_string().unwrap();
            assert!(
                name == "epilogue.wgsl" || Shader::ALL.iter().any(|s| s.file() == name),
                "shaders/{name} is not listed in Shader::ALL, so it is never validated"
            );
        }
    }
}
