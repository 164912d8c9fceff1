//! WGSL sources, compiled into the binary. WGSL has no `#include`, so a kernel's source is
//! its parts concatenated: the shared epilogue (bias + activation) where it produces
//! activations, a variant prelude where it has one, then the kernel file itself.

/// One WGSL kernel (or kernel variant) of the engine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Shader {
    /// `shaders/conv2d.wgsl` with per-invocation weight loads.
    Conv2d,
    /// `shaders/conv2d.wgsl` with subgroup-cooperative weight loads (needs subgroups).
    Conv2dSubgroup,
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

macro_rules! wgsl {
    ($name:literal) => {
        ($name, include_str!(concat!("../../shaders/", $name)))
    };
}

const EPILOGUE: (&str, &str) = wgsl!("epilogue.wgsl");
const CONV2D: (&str, &str) = wgsl!("conv2d.wgsl");
const CONV2D_WEIGHTS: (&str, &str) = wgsl!("conv2d_weights.wgsl");
const CONV2D_WEIGHTS_SUBGROUP: (&str, &str) = wgsl!("conv2d_weights_subgroup.wgsl");

impl Shader {
    /// Every shader, for validation and pipeline warm-up.
    pub const ALL: [Shader; 8] = [
        Shader::Conv2d,
        Shader::Conv2dSubgroup,
        Shader::Depthwise,
        Shader::Pointwise,
        Shader::Resize,
        Shader::Sigmoid,
        Shader::RooflineFma,
        Shader::RooflineCopy,
    ];

    /// The files under `shaders/` that make up its source, in order: (name, text).
    pub fn parts(self) -> Vec<(&'static str, &'static str)> {
        match self {
            Shader::Conv2d => vec![EPILOGUE, CONV2D_WEIGHTS, CONV2D],
            Shader::Conv2dSubgroup => vec![EPILOGUE, CONV2D_WEIGHTS_SUBGROUP, CONV2D],
            Shader::Depthwise => vec![EPILOGUE, wgsl!("depthwise_conv.wgsl")],
            Shader::Pointwise => vec![EPILOGUE, wgsl!("pointwise_conv.wgsl")],
            Shader::Resize => vec![wgsl!("resize.wgsl")],
            Shader::Sigmoid => vec![wgsl!("sigmoid.wgsl")],
            Shader::RooflineFma => vec![wgsl!("roofline_fma.wgsl")],
            Shader::RooflineCopy => vec![wgsl!("roofline_copy.wgsl")],
        }
    }

    /// The kernel's own file (the last part), used as its label.
    pub fn file(self) -> &'static str {
        self.parts().last().expect("a shader has parts").0
    }

    /// True when the source uses subgroup operations (the device needs `Features::SUBGROUP`).
    pub fn needs_subgroups(self) -> bool {
        self == Shader::Conv2dSubgroup
    }

    /// The complete WGSL source the GPU compiles.
    pub fn source(self) -> String {
        self.parts()
            .iter()
            .map(|(_, text)| *text)
            .collect::<Vec<_>>()
            .join("\n")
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
                .unwrap_or_else(|e| panic!("{:?}: {}", s, e.emit_to_string(&src)));
            let mut validator = naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::all(),
            );
            validator
                .subgroup_stages(naga::valid::ShaderStages::COMPUTE)
                .subgroup_operations(naga::valid::SubgroupOperationSet::all());
            validator
                .validate(&module)
                .unwrap_or_else(|e| panic!("{:?}: {}", s, e.emit_to_string(&src)));
        }
    }

    /// Only the subgroup variant may use subgroup operations: the others must validate
    /// without the capability, or adapters without subgroups could not run them.
    #[test]
    fn only_subgroup_variants_need_subgroups() {
        for s in Shader::ALL.into_iter().filter(|s| !s.needs_subgroups()) {
            let src = s.source();
            let module = naga::front::wgsl::parse_str(&src).unwrap();
            let caps = naga::valid::Capabilities::all() - naga::valid::Capabilities::SUBGROUP;
            naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps)
                .validate(&module)
                .unwrap_or_else(|e| {
                    panic!(
                        "{:?} needs a capability it should not: {}",
                        s,
                        e.emit_to_string(&src)
                    )
                });
        }
    }

    /// The check above is not vacuous: the subgroup variant does fail without the capability.
    #[test]
    fn subgroup_variant_is_rejected_without_subgroups() {
        let src = Shader::Conv2dSubgroup.source();
        let module = naga::front::wgsl::parse_str(&src).unwrap();
        let caps = naga::valid::Capabilities::all() - naga::valid::Capabilities::SUBGROUP;
        let r = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps)
            .validate(&module);
        assert!(
            r.is_err(),
            "Conv2dSubgroup validated without the SUBGROUP capability"
        );
    }

    /// Every file in shaders/ is part of some shader, so none goes unvalidated.
    #[test]
    fn every_wgsl_file_is_known() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/shaders");
        for entry in std::fs::read_dir(dir).unwrap() {
            let name = entry.unwrap().file_name().into_string().unwrap();
            assert!(
                Shader::ALL
                    .iter()
                    .any(|s| s.parts().iter().any(|(n, _)| *n == name)),
                "shaders/{name} is part of no Shader, so it is never validated"
            );
        }
    }
}
