//! `wgdepth shaders`: every kernel's complete WGSL written out for reading and diffing (the
//! generated ones exist nowhere else), and a table of the kernels and their families.

use std::path::{Path, PathBuf};

use super::kernels::{conv_px, depthwise_px, winograd};
use super::shader::{Family, Kernel, Precision, Source};
use crate::error::{Error, Result};
use crate::output::write_atomically;

/// Writes every kernel's source as the GPU compiles it into `dir` (made if missing):
/// `<name>.wgsl` with f32 storage, and `<name>.f16.wgsl` for kernels that also store f16.
/// Returns the files written, in kernel order.
pub fn dump(dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::output(dir, e))?;
    let mut written = Vec::new();
    for k in super::all_kernels() {
        let mut sources = vec![(format!("{}.wgsl", k.name), k.source())];
        if k.has_precisions() {
            sources.push((format!("{}.f16.wgsl", k.name), k.source_for(Precision::F16)));
        }
        for (file, text) in sources {
            let path = dir.join(file);
            write_atomically(&path, text.as_bytes())?;
            written.push(path);
        }
    }
    Ok(written)
}

/// One line per kernel (name, where its text comes from, lines, precisions, subgroups), then
/// each generated family's variants: what `wgdepth shaders` prints.
pub fn table() -> String {
    let mut s = String::from(
        "kernel                           source                        lines  storage  subgroups\n",
    );
    for k in super::all_kernels() {
        let from = match k.source {
            Source::File((file, _)) => format!("shaders/{file}"),
            Source::Generated(_) => format!("generated ({})", family_of(k)),
        };
        let storage = if k.has_precisions() { "f32/f16" } else { "f32" };
        s.push_str(&format!(
            "{:<32} {:<29} {:>5}  {:<7}  {}\n",
            k.name,
            from,
            k.source().lines().count(),
            storage,
            if k.subgroups { "yes" } else { "no" }
        ));
    }
    s.push_str(&format!(
        "\n{}: {}\n",
        conv_px::Variant::NAME,
        conv_px::Tile::names()
    ));
    s.push_str(&format!(
        "{}: {}\n",
        winograd::Variant::NAME,
        crate::choice::join_names(
            winograd::VARIANTS
                .iter()
                .map(|v| format!("{} tiles x {} channels", v.tiles, v.block))
        )
    ));
    s.push_str(&format!(
        "{}: {} pixels\n",
        depthwise_px::Variant::NAME,
        crate::choice::join_names(depthwise_px::pixel_counts().iter().map(|p| p.to_string()))
    ));
    s
}

/// The family a generated kernel belongs to.
fn family_of(k: &Kernel) -> &'static str {
    fn holds<F: Family>(k: &Kernel) -> bool {
        F::variants().iter().any(|v| v.kernel() == k)
    }
    if holds::<conv_px::Variant>(k) {
        conv_px::Variant::NAME
    } else if holds::<winograd::Variant>(k) {
        winograd::Variant::NAME
    } else {
        depthwise_px::Variant::NAME
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn dump_writes_every_kernel_at_each_precision_it_has() {
        let dir = tempfile::tempdir().unwrap();
        let files = super::dump(dir.path()).unwrap();
        let kernels = super::super::all_kernels();
        let f16 = kernels.iter().filter(|k| k.has_precisions()).count();
        assert_eq!(files.len(), kernels.len() + f16);
        let t4c32 = std::fs::read_to_string(dir.path().join("conv2d_winograd_t4c32.wgsl")).unwrap();
        assert!(
            t4c32.contains("struct Params {\n    in_h: u32,"),
            "Params is written"
        );
        assert!(t4c32.contains("fn group("), "the generated body is there");
        let half = std::fs::read_to_string(dir.path().join("conv2d_px8c16_k3s1.f16.wgsl")).unwrap();
        assert!(half.contains("enable f16;"), "f16 storage");
    }

    #[test]
    fn table_lists_every_kernel_and_family() {
        let t = super::table();
        for k in super::super::all_kernels() {
            assert!(t.contains(k.name), "{} missing", k.name);
        }
        assert!(t.contains("generated (px conv tiles)"));
        assert!(t.contains("shaders/conv2d.wgsl"));
        assert!(t.contains("16x16, 10x16, 8x32, 5x32, 8x16, 4x16, 8x8 or 32x4"));
        assert!(t.contains("4 tiles x 32 channels or 4 tiles x 8 channels"));
        assert!(t.contains("8 or 16 pixels"));
    }
}
