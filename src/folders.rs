//! Folders of frames: the files a folder holds, in name order, the name each frame goes by
//! (its file stem), and where a frame's outputs go (`run --input DIR --output-dir ...
//! --raw-dir ...`).

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The extensions (any case) of the images a folder run reads.
pub const IMAGE_EXTENSIONS: &[&str] = &["png", "jpg", "jpeg"];

/// The entries of `dir` whose extension is one of `extensions` (any case), sorted by name;
/// an error when there are none, saying the folder `holds no {what}`.
pub fn files_in(dir: &Path, extensions: &[&str], what: &str) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::input(dir, format!("cannot be listed: {e}")))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| has_extension(p, extensions))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(Error::input(dir, format!("holds no {what}")));
    }
    Ok(files)
}

/// The PNG and JPEG images in `dir`, sorted by name.
pub fn images_in(dir: &Path) -> Result<Vec<PathBuf>> {
    files_in(dir, IMAGE_EXTENSIONS, "PNG or JPEG images")
}

/// `path` itself, or the images in it when it is a folder.
pub fn images_at(path: &Path) -> Result<Vec<PathBuf>> {
    if path.is_dir() {
        images_in(path)
    } else {
        Ok(vec![path.to_path_buf()])
    }
}

fn has_extension(path: &Path, extensions: &[&str]) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| extensions.iter().any(|x| x.eq_ignore_ascii_case(e)))
}

/// The name a frame goes by in messages and output files: its file stem ("" without one).
pub fn frame_name(path: &Path) -> String {
    path.file_stem()
        .map_or(String::new(), |s| s.to_string_lossy().into_owned())
}

/// Where a folder run writes each frame's outputs: a colour map `<name>.png` and/or a raw
/// `<name>.npy`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct OutputDirs {
    /// The colour maps' folder.
    pub color: Option<PathBuf>,
    /// The raw outputs' folder.
    pub raw: Option<PathBuf>,
}

impl OutputDirs {
    /// True when neither folder is set, so a run would write nothing.
    pub fn is_empty(&self) -> bool {
        self.color.is_none() && self.raw.is_none()
    }

    /// Creates the folders that are set (and their parents).
    pub fn create(&self) -> Result<()> {
        for d in [&self.color, &self.raw].into_iter().flatten() {
            std::fs::create_dir_all(d).map_err(|e| Error::output(d, e))?;
        }
        Ok(())
    }

    /// The colour map of frame `name`, where colour maps are written.
    pub fn color_path(&self, name: &str) -> Option<PathBuf> {
        self.color.as_ref().map(|d| d.join(format!("{name}.png")))
    }

    /// The raw output of frame `name`, where raw outputs are written.
    pub fn raw_path(&self, name: &str) -> Option<PathBuf> {
        self.raw.as_ref().map(|d| d.join(format!("{name}.npy")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folder(files: &[&str]) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        for f in files {
            std::fs::write(dir.path().join(f), b"").unwrap();
        }
        dir
    }

    fn names(paths: &[PathBuf]) -> Vec<String> {
        paths
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect()
    }

    #[test]
    fn a_mixed_folder_lists_its_images_in_name_order() {
        let dir = folder(&[
            "b.JPG",
            "a.png",
            "notes.txt",
            "c.jpeg",
            "depth.npy",
            "README",
            "a2.Png",
        ]);
        let images = images_in(dir.path()).unwrap();
        assert_eq!(names(&images), ["a.png", "a2.Png", "b.JPG", "c.jpeg"]);
        assert!(images.iter().all(|p| p.parent() == Some(dir.path())));
    }

    #[test]
    fn other_extensions_are_listed_the_same_way() {
        let dir = folder(&["b.npy", "a.NPY", "a.png"]);
        let found = files_in(dir.path(), &["npy"], ".npy predictions").unwrap();
        assert_eq!(names(&found), ["a.NPY", "b.npy"]);
    }

    #[test]
    fn a_folder_without_images_or_an_unreadable_one_is_an_error_naming_it() {
        let dir = folder(&["notes.txt"]);
        let e = images_in(dir.path()).unwrap_err().to_string();
        assert_eq!(
            e,
            format!(
                "input '{}' holds no PNG or JPEG images",
                dir.path().display()
            )
        );
        let gone = dir.path().join("missing");
        let e = images_in(&gone).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("input '{}' cannot be listed: ", gone.display())),
            "{e}"
        );
    }

    #[test]
    fn a_file_is_its_own_list_and_a_folder_lists_its_images() {
        let dir = folder(&["x.png", "y.txt"]);
        let file = dir.path().join("y.txt");
        assert_eq!(images_at(&file).unwrap(), vec![file]);
        assert_eq!(names(&images_at(dir.path()).unwrap()), ["x.png"]);
    }

    #[test]
    fn frames_are_named_by_stem_and_their_outputs_follow_the_name() {
        let input = Path::new("in/frame07.final.png");
        let name = frame_name(input);
        assert_eq!(name, "frame07.final");
        assert_eq!(frame_name(Path::new("")), "");
        let dirs = OutputDirs {
            color: Some(PathBuf::from("maps")),
            raw: None,
        };
        assert!(!dirs.is_empty() && OutputDirs::default().is_empty());
        assert_eq!(
            dirs.color_path(&name),
            Some(PathBuf::from("maps/frame07.final.png"))
        );
        assert_eq!(dirs.raw_path(&name), None);
    }

    #[test]
    fn output_folders_are_created_with_their_parents() {
        let root = tempfile::tempdir().unwrap();
        let dirs = OutputDirs {
            color: Some(root.path().join("a/maps")),
            raw: Some(root.path().join("raw")),
        };
        dirs.create().unwrap();
        assert!(root.path().join("a/maps").is_dir() && root.path().join("raw").is_dir());
    }
}
