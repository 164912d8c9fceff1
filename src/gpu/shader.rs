//! WGSL kernels as the engine knows them: their source, the binding slots they declare and
//! the layout of their uniform `Params`. WGSL has no `#include`, so a kernel's source is put
//! together: its shared parts (the storage aliases, the epilogue of bias + activation, a
//! family's common declarations), its `Params` struct written from the Rust declaration
//! ([`ParamsLayout::wgsl`], so there is no hand-kept copy), then its own text, which is either
//! a file under `shaders/` or made at run time by a generator ([`Source`]). Every kernel is
//! parsed and validated by naga and its bindings reflected against the Rust side in the tests
//! below, at both precisions, with no GPU.

/// How a kernel uses one binding slot; slot `i` of the list is `@binding(i)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Binding {
    /// `var<uniform>`.
    Uniform,
    /// `var<storage, read>`.
    Read,
    /// `var<storage, read_write>`.
    ReadWrite,
}

impl Binding {
    /// The slots of a kernel that reads `n` buffers: its uniform, the `n` read-only buffers,
    /// then its output.
    pub const fn reads(n: usize) -> &'static [Binding] {
        use Binding::{Read as R, ReadWrite as W, Uniform as U};
        match n {
            1 => &[U, R, W],
            2 => &[U, R, R, W],
            3 => &[U, R, R, R, W],
            4 => &[U, R, R, R, R, W],
            _ => panic!("no kernel reads more than 4 buffers"),
        }
    }
}

/// The slots of a weighted single-input kernel: params, input, weights, biases, output.
pub const WEIGHTED_BINDINGS: &[Binding] = Binding::reads(3);

/// One member of a uniform `Params` struct, as the Rust side lays it out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Field {
    /// Member name (the same in WGSL).
    pub name: &'static str,
    /// Byte offset.
    pub offset: usize,
    /// WGSL scalar type: `u32`, `i32` or `f32`.
    pub ty: &'static str,
}

/// The layout of a Rust `Params` struct that a shader reads as its uniform.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ParamsLayout {
    /// The Rust type's name, for messages.
    pub name: &'static str,
    /// Size in bytes.
    pub size: usize,
    /// Members in order.
    pub fields: &'static [Field],
}

impl ParamsLayout {
    /// The WGSL `struct Params` of this layout, the one declaration of it that kernels see.
    pub fn wgsl(&self) -> String {
        let mut s = String::from("struct Params {\n");
        for f in self.fields {
            s.push_str(&format!("    {}: {},\n", f.name, f.ty));
        }
        s.push_str("}\n");
        s
    }
}

/// A scalar that may appear in a uniform `Params` struct.
pub trait ParamScalar: bytemuck::Pod {
    /// Its WGSL name.
    const WGSL: &'static str;
}

impl ParamScalar for u32 {
    const WGSL: &'static str = "u32";
}
impl ParamScalar for i32 {
    const WGSL: &'static str = "i32";
}
impl ParamScalar for f32 {
    const WGSL: &'static str = "f32";
}

/// A uniform `Params` struct: its bytes and its layout, for [`crate::gpu::launch::Bind`].
pub trait UniformParams: bytemuck::Pod {
    /// The layout the struct has.
    const LAYOUT: ParamsLayout;
}

/// Declares a `#[repr(C)]` uniform `Params` struct of scalar members, with its
/// [`ParamsLayout`] derived from the fields: the kernels' WGSL `Params` is written from it,
/// and the tests check that WGSL lays it out as Rust does.
#[macro_export]
macro_rules! uniform_params {
    ($(#[$meta:meta])* $vis:vis struct $name:ident { $($(#[$fmeta:meta])* $field:ident : $ty:ty),* $(,)? }) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
        $vis struct $name {
            $(
                $(#[$fmeta])*
                #[doc = concat!("`", stringify!($field), "` of the shader's `Params`.")]
                pub $field: $ty
            ),*
        }

        impl $crate::gpu::shader::UniformParams for $name {
            const LAYOUT: $crate::gpu::shader::ParamsLayout = $crate::gpu::shader::ParamsLayout {
                name: stringify!($name),
                size: std::mem::size_of::<$name>(),
                fields: &[$($crate::gpu::shader::Field {
                    name: stringify!($field),
                    offset: std::mem::offset_of!($name, $field),
                    ty: <$ty as $crate::gpu::shader::ParamScalar>::WGSL,
                }),*],
            };
        }
    };
}

/// `(file name, text)` of a file under `shaders/`.
pub type Part = (&'static str, &'static str);

/// Where a kernel's own text comes from.
#[derive(Clone, Copy, Debug)]
pub enum Source {
    /// A hand-written file under `shaders/`.
    File(Part),
    /// A generator, run when the kernel is compiled, dumped or validated: the unrolled
    /// kernels (see [`Family`]), which are code, not files.
    Generated(fn() -> String),
}

/// One WGSL kernel (or kernel variant) of the engine.
#[derive(Debug)]
pub struct Kernel {
    /// Unique name: the pipeline cache key and the label in errors.
    pub name: &'static str,
    /// The shared files under `shaders/` put before its own text, in order.
    pub parts: &'static [Part],
    /// Its own text.
    pub source: Source,
    /// Its binding slots, `@group(0) @binding(i)` for slot `i`.
    pub bindings: &'static [Binding],
    /// The uniform it reads at its `Uniform` slot, if any.
    pub params: Option<ParamsLayout>,
    /// True when the source uses subgroup operations (the device needs `Features::SUBGROUP`).
    pub subgroups: bool,
}

/// Kernels are one per name (the pipeline cache's key; a test checks names are unique).
impl PartialEq for Kernel {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
    }
}

/// A family of generated kernels: its variants, each with its kernel (name, bindings,
/// `Params`) and its source. The conv px tiles, the Winograd blocks and the depthwise px
/// rows are families; the plan chooses among a family's variants, the drivers launch them.
pub trait Family: Sized + Sync + 'static {
    /// The family's name, for dumps and reports.
    const NAME: &'static str;
    /// Every variant, in the order they are declared.
    fn variants() -> &'static [&'static Self];
    /// The variant's kernel.
    fn kernel(&self) -> &'static Kernel;
    /// The WGSL the variant's generator writes (the kernel's own text).
    fn source(&self) -> String;
}

/// Implements [`Family`] for a family's variant type `$variant` (which has a `kernel` field):
/// its name, its list of variants and its generator; and equality by kernel.
macro_rules! family {
    ($variant:ty, $name:literal, $all:expr, $source:path) => {
        /// Variants are one per kernel.
        impl PartialEq for $variant {
            fn eq(&self, other: &Self) -> bool {
                self.kernel == other.kernel
            }
        }

        impl $crate::gpu::shader::Family for $variant {
            const NAME: &'static str = $name;

            fn variants() -> &'static [&'static Self] {
                $all
            }

            fn kernel(&self) -> &'static Kernel {
                self.kernel
            }

            fn source(&self) -> String {
                $source(self)
            }
        }
    };
}
pub(crate) use family;

/// Every kernel of family `F`.
pub fn family_kernels<F: Family>() -> impl Iterator<Item = &'static Kernel> {
    F::variants().iter().map(|v| v.kernel())
}

/// Declares a hand-written kernel in one line: `pub static ID = "name": [shared parts] +
/// "file.wgsl", BINDINGS, ParamsType;` (`NoParams` for a kernel without a uniform; `,
/// subgroups` at the end for one that uses subgroup operations).
macro_rules! hand_written {
    (@params NoParams) => { None };
    (@params $params:ident) => { Some(<$params as $crate::gpu::shader::UniformParams>::LAYOUT) };
    (@subgroups subgroups) => { true };
    (@subgroups) => { false };
    ($(#[$doc:meta])* $vis:vis static $id:ident = $name:literal: [$($part:expr),*] + $file:literal, $bindings:expr, $params:ident $(, $sg:ident)?;) => {
        $(#[$doc])*
        $vis static $id: $crate::gpu::shader::Kernel = $crate::gpu::shader::Kernel {
            name: $name,
            parts: &[$($part),*],
            source: $crate::gpu::shader::Source::File($crate::wgsl!($file)),
            bindings: $bindings,
            params: $crate::gpu::shader::hand_written!(@params $params),
            subgroups: $crate::gpu::shader::hand_written!(@subgroups $($sg)?),
        };
    };
}
pub(crate) use hand_written;

/// `(file name, text)` of a file under `shaders/`.
#[macro_export]
macro_rules! wgsl {
    ($name:literal) => {
        (
            $name,
            include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/shaders/", $name)),
        )
    };
}

/// `shaders/epilogue.wgsl`: bias + activation, prepended to kernels that produce activations.
pub const EPILOGUE: (&str, &str) = wgsl!("epilogue.wgsl");

/// `shaders/storage.wgsl`: the f32 storage aliases (`st`, `st4`), the first part of every
/// kernel that reads or writes activations and weights through them.
pub const STORAGE: (&str, &str) = wgsl!("storage.wgsl");

/// `conv_source.wgsl`: where a dense conv's taps read (zero or reflect padding).
pub const CONV_SOURCE: (&str, &str) = wgsl!("conv_source.wgsl");

/// `shaders/storage_f16.wgsl`: what replaces [`STORAGE`] for [`Precision::F16`].
pub const STORAGE_F16: (&str, &str) = wgsl!("storage_f16.wgsl");

crate::named_enum! {
    /// How activations, weights and biases are stored on the GPU. Kernels always compute in f32.
    #[derive(Default, Hash)]
    pub enum Precision {
        /// 32-bit floats: the reference's numbers to float tolerance.
        #[default]
        F32 = "f32",
        /// 16-bit floats in memory (half the activation and weight memory and traffic), f32
        /// arithmetic; needs the adapter's SHADER_F16. Network ops only.
        F16 = "f16",
    }
}

impl Precision {
    /// Bytes per stored float.
    pub fn bytes(self) -> usize {
        match self {
            Precision::F32 => 4,
            Precision::F16 => 2,
        }
    }
}

impl Kernel {
    /// Its label: its own file, or its name where it is generated.
    pub fn file(&self) -> &'static str {
        match self.source {
            Source::File((file, _)) => file,
            Source::Generated(_) => self.name,
        }
    }

    /// The complete WGSL source the GPU compiles (f32 storage).
    pub fn source(&self) -> String {
        self.source_for(Precision::F32)
    }

    /// True when the kernel stores floats through the [`STORAGE`] aliases, so it can run at
    /// any [`Precision`].
    pub fn has_precisions(&self) -> bool {
        self.parts.first() == Some(&STORAGE)
    }

    /// The source with storage at `precision` (kernels without [`STORAGE`] are f32 only):
    /// its shared parts, its `Params`, then its own text.
    pub fn source_for(&self, precision: Precision) -> String {
        let mut pieces: Vec<String> = self
            .parts
            .iter()
            .map(|part| match precision {
                Precision::F16 if *part == STORAGE => STORAGE_F16.1.to_string(),
                _ => part.1.to_string(),
            })
            .collect();
        if let Some(params) = self.params {
            pieces.push(format!(
                "// Params: written from the Rust `{}`.\n{}",
                params.name,
                params.wgsl()
            ));
        }
        pieces.push(self.own_text());
        pieces.join("\n")
    }

    /// Its own text: its file, or what its generator writes.
    pub fn own_text(&self) -> String {
        match self.source {
            Source::File((_, text)) => text.to_string(),
            Source::Generated(generate) => generate(),
        }
    }

    /// True when a generator writes its text.
    pub fn is_generated(&self) -> bool {
        matches!(self.source, Source::Generated(_))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gpu::all_kernels as all;

    fn parse(k: &Kernel, src: &str) -> naga::Module {
        naga::front::wgsl::parse_str(src)
            .unwrap_or_else(|e| panic!("{}: {}", k.name, e.emit_to_string(src)))
    }

    /// Parses and validates every shader with naga, and those with f16 storage at that
    /// precision too: a broken kernel fails here, with no GPU.
    #[test]
    fn every_shader_validates_with_naga() {
        let with_f16 = all().into_iter().filter(|k| k.has_precisions());
        let sources = all()
            .into_iter()
            .map(|k| (k, k.source()))
            .chain(with_f16.map(|k| (k, k.source_for(Precision::F16))));
        for (k, src) in sources {
            let module = parse(k, &src);
            let mut validator = naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::all(),
            );
            validator
                .subgroup_stages(naga::valid::ShaderStages::COMPUTE)
                .subgroup_operations(naga::valid::SubgroupOperationSet::all());
            validator
                .validate(&module)
                .unwrap_or_else(|e| panic!("{}: {}", k.name, e.emit_to_string(&src)));
        }
    }

    /// Only the subgroup variant may use subgroup operations: the others must validate
    /// without the capability, or adapters without subgroups could not run them.
    #[test]
    fn only_subgroup_variants_need_subgroups() {
        for k in all() {
            let src = k.source();
            let module = parse(k, &src);
            let caps = naga::valid::Capabilities::all() - naga::valid::Capabilities::SUBGROUP;
            let r = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps)
                .validate(&module);
            if k.subgroups {
                // The check is not vacuous: the subgroup variant does fail without it.
                assert!(r.is_err(), "{} validated without SUBGROUP", k.name);
            } else if let Err(e) = r {
                panic!(
                    "{} needs a capability it should not: {}",
                    k.name,
                    e.emit_to_string(&src)
                );
            }
        }
    }

    /// Every file in shaders/ is part of some kernel, so none goes unvalidated.
    #[test]
    fn every_wgsl_file_is_known() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/shaders");
        for entry in std::fs::read_dir(dir).unwrap() {
            let name = entry.unwrap().file_name().into_string().unwrap();
            // storage_f16.wgsl is validated in place of storage.wgsl (below).
            assert!(
                name == STORAGE_F16.0
                    || all().iter().any(|k| {
                        k.parts.iter().any(|(n, _)| *n == name)
                            || matches!(k.source, Source::File((n, _)) if n == name)
                    }),
                "shaders/{name} is part of no Kernel, so it is never validated"
            );
        }
    }

    #[test]
    fn kernel_names_are_unique() {
        let mut names: Vec<_> = all().iter().map(|k| k.name).collect();
        names.sort_unstable();
        let n = names.len();
        names.dedup();
        assert_eq!(
            names.len(),
            n,
            "two kernels share a name (the pipeline cache key)"
        );
    }

    /// Where the Rust side of `k` (its binding list and `Params` layout) disagrees with the
    /// WGSL `src`, one line per disagreement.
    fn mirror_errors(k: &Kernel, src: &str) -> Vec<String> {
        use naga::{AddressSpace, StorageAccess, TypeInner};
        let module = parse(k, src);
        let mut errors = Vec::new();
        let mut bound: Vec<_> = module
            .global_variables
            .iter()
            .filter_map(|(_, g)| g.binding.map(|b| (b, g)))
            .collect();
        bound.sort_by_key(|(b, _)| (b.group, b.binding));
        let slots: Vec<(u32, u32)> = bound.iter().map(|(b, _)| (b.group, b.binding)).collect();
        let want: Vec<(u32, u32)> = (0..k.bindings.len() as u32).map(|i| (0, i)).collect();
        if slots != want {
            errors.push(format!(
                "shader binds (group, binding) {slots:?}, the Rust side {want:?}"
            ));
        }
        for ((b, g), &rust) in bound.iter().zip(k.bindings) {
            let wgsl = match g.space {
                AddressSpace::Uniform => Binding::Uniform,
                AddressSpace::Storage { access } if access.contains(StorageAccess::STORE) => {
                    Binding::ReadWrite
                }
                AddressSpace::Storage { .. } => Binding::Read,
                other => {
                    errors.push(format!("binding {} is in {other:?}", b.binding));
                    continue;
                }
            };
            if wgsl != rust {
                errors.push(format!(
                    "binding {} is {wgsl:?} in the shader, {rust:?} on the Rust side",
                    b.binding
                ));
            }
            if wgsl != Binding::Uniform {
                continue;
            }
            let Some(layout) = k.params else {
                errors.push(format!(
                    "binding {} is a uniform the Rust side has no Params for",
                    b.binding
                ));
                continue;
            };
            let TypeInner::Struct { members, span } = &module.types[g.ty].inner else {
                errors.push(format!("binding {} is not a struct uniform", b.binding));
                continue;
            };
            errors.extend(params_errors(&module, layout, members, *span));
        }
        if k.params.is_some() && !k.bindings.contains(&Binding::Uniform) {
            errors.push("the Rust side declares Params but no uniform binding".into());
        }
        errors
    }

    /// Where the WGSL uniform struct (`members`, `span` bytes) and the Rust `layout` differ.
    fn params_errors(
        module: &naga::Module,
        layout: ParamsLayout,
        members: &[naga::StructMember],
        span: u32,
    ) -> Vec<String> {
        use naga::{ScalarKind, TypeInner};
        let mut errors = Vec::new();
        for m in members {
            let name = m.name.as_deref().unwrap_or("?");
            let ty = match module.types[m.ty].inner {
                TypeInner::Scalar(s) if s.width == 4 => match s.kind {
                    ScalarKind::Uint => "u32",
                    ScalarKind::Sint => "i32",
                    ScalarKind::Float => "f32",
                    _ => "other",
                },
                _ => "non-scalar",
            };
            match layout.fields.iter().find(|f| f.name == name) {
                None => errors.push(format!(
                    "shader Params has member '{name}' that {} lacks",
                    layout.name
                )),
                Some(f) if f.offset != m.offset as usize || f.ty != ty => errors.push(format!(
                    "member '{name}': shader {ty} at offset {}, {} {} at offset {}",
                    m.offset, layout.name, f.ty, f.offset
                )),
                Some(_) => {}
            }
        }
        for f in layout.fields {
            if !members.iter().any(|m| m.name.as_deref() == Some(f.name)) {
                errors.push(format!(
                    "{} has member '{}' that the shader's Params lacks",
                    layout.name, f.name
                ));
            }
        }
        if span as usize != layout.size {
            errors.push(format!(
                "shader Params is {span} bytes, {} {} bytes",
                layout.name, layout.size
            ));
        }
        errors
    }

    /// The Rust `Params` structs and binding lists mirror their shaders exactly.
    #[test]
    fn rust_params_and_bindings_mirror_every_shader() {
        let mut all_errors = Vec::new();
        for k in all() {
            for e in mirror_errors(k, &k.source()) {
                all_errors.push(format!("{}: {e}", k.name));
            }
        }
        assert!(all_errors.is_empty(), "{}", all_errors.join("\n"));
    }

    /// The mirror check catches drift: a shader whose `Params` gains a member, or whose
    /// binding changes kind, is reported.
    #[test]
    fn mirror_check_catches_a_member_the_rust_side_lacks() {
        let k = &crate::gpu::kernels::resize::SCALAR;
        let src = k
            .source()
            .replacen("scale_x: f32,", "scale_x: f32,\n    extra: u32,", 1);
        let errors = mirror_errors(k, &src);
        assert!(
            errors
                .iter()
                .any(|e| e.contains("member 'extra' that ResizeParams lacks")),
            "{errors:?}"
        );
        let src = k.source().replacen(
            "var<storage, read> skip",
            "var<storage, read_write> skip",
            1,
        );
        let errors = mirror_errors(k, &src);
        assert!(
            errors
                .iter()
                .any(|e| e.contains("binding 2 is ReadWrite in the shader, Read")),
            "{errors:?}"
        );
    }
}
