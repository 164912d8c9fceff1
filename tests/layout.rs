//! The tree stays as its guide describes it: the README's source layout names every file under
//! `src/` (and nothing that is not there), no hand-written function (in `src/`, `tests/`,
//! `benches/`) grows past 90 lines, and
//! where the README and the design notes list a choice's values (tiles, kernel families,
//! precisions, ...) they list exactly what the code declares. No GPU needed.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn read(path: &str) -> String {
    std::fs::read_to_string(Path::new(ROOT).join(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// Every file under `dir`, relative to it.
fn files_under(dir: &Path, out: &mut BTreeSet<String>) {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeSet<String>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(root, &path, out);
            } else {
                let rel = path.strip_prefix(root).unwrap();
                out.insert(rel.to_string_lossy().replace('\\', "/"));
            }
        }
    }
    walk(dir, dir, out);
}

/// The files the README's "Source layout" block names: a line whose first word ends in `/`
/// opens that folder (under `src/`), a line whose first word is a file returns to `src/`
/// itself, and every word ending in `.rs`, `.fbs`, `.mjs` or `.proto` is a file of the folder
/// open.
fn files_in_readme_layout() -> BTreeSet<String> {
    let readme = read("README.md");
    let section = readme
        .split("## Source layout")
        .nth(1)
        .expect("README has a Source layout section");
    let block = section
        .split("```")
        .nth(1)
        .expect("the layout is a code block");
    let mut dir = String::new();
    let mut files = BTreeSet::new();
    for line in block.lines().skip_while(|l| l.trim() != "src/").skip(1) {
        let Some(first) = line.split_whitespace().next() else {
            continue;
        };
        if line.starts_with("  ") && !line.starts_with("   ") {
            dir = if first.ends_with('/') {
                first.to_string()
            } else {
                String::new()
            };
        }
        for word in line.split(|c: char| c.is_whitespace() || ",();:".contains(c)) {
            if [".rs", ".fbs", ".mjs", ".proto"]
                .iter()
                .any(|e| word.ends_with(e))
            {
                files.insert(format!("{dir}{word}"));
            }
        }
    }
    files
}

#[test]
fn readme_layout_names_every_source_file() {
    let mut actual = BTreeSet::new();
    files_under(&Path::new(ROOT).join("src"), &mut actual);
    let listed = files_in_readme_layout();
    let missing: Vec<_> = actual.difference(&listed).collect();
    let stale: Vec<_> = listed.difference(&actual).collect();
    assert!(
        missing.is_empty() && stale.is_empty(),
        "README's Source layout: missing {missing:?}, naming files that do not exist {stale:?}"
    );
}

/// `line` without its `//` comment and with its string and char literals emptied, so that
/// braces inside them do not count.
fn code_of(line: &str) -> String {
    let mut out = String::new();
    let mut chars = line.chars().peekable();
    let mut in_str = false;
    while let Some(c) = chars.next() {
        match (in_str, c) {
            (false, '/') if chars.peek() == Some(&'/') => break,
            (false, '"') => in_str = true,
            (true, '\\') => {
                chars.next();
            }
            (true, '"') => in_str = false,
            (false, '\'') => {
                // A char literal ('{', '\n'); a lifetime has no closing quote soon after.
                let rest: String = chars.clone().take(3).collect();
                if let Some(end) = rest.find('\'') {
                    for _ in 0..=end {
                        chars.next();
                    }
                } else {
                    out.push(c);
                }
            }
            (false, _) => out.push(c),
            (true, _) => {}
        }
    }
    out
}

/// Every function in `src` of more than `max` lines: (file:line name, lines).
fn long_functions(src: &str, file: &Path, max: usize) -> Vec<(String, usize)> {
    let lines: Vec<&str> = src.lines().collect();
    let mut long = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let code = code_of(line);
        let Some(at) = code.find("fn ") else { continue };
        let before = code[..at].trim();
        let is_item = before.split_whitespace().all(|w| {
            [
                "pub",
                "pub(crate)",
                "pub(super)",
                "const",
                "async",
                "unsafe",
            ]
            .contains(&w)
        });
        if !is_item || code.trim_end().ends_with(';') {
            continue;
        }
        let (mut depth, mut opened) = (0i32, false);
        for (j, l) in lines[i..].iter().enumerate() {
            for c in code_of(l).chars() {
                match c {
                    '{' => (depth, opened) = (depth + 1, true),
                    '}' => depth -= 1,
                    _ => {}
                }
            }
            if opened && depth == 0 {
                if j + 1 > max {
                    let name: String = code[at + 3..]
                        .chars()
                        .take_while(|c| c.is_alphanumeric() || *c == '_')
                        .collect();
                    long.push((format!("{}:{} {name}", file.display(), i + 1), j + 1));
                }
                break;
            }
            if !opened && code_of(l).trim_end().ends_with(';') {
                break;
            }
        }
    }
    long
}

#[test]
fn no_hand_written_function_is_over_90_lines() {
    let mut long = Vec::new();
    for dir in ["src", "tests", "benches"] {
        let mut files = BTreeSet::new();
        files_under(&Path::new(ROOT).join(dir), &mut files);
        // flatc's output is generated, not hand-written.
        for f in files
            .iter()
            .filter(|f| f.ends_with(".rs") && !f.ends_with("schema_generated.rs"))
        {
            let path = PathBuf::from(dir).join(f);
            long.extend(long_functions(&read(&path.to_string_lossy()), &path, 90));
        }
    }
    assert!(long.is_empty(), "functions over 90 lines: {long:?}");
}

#[test]
fn the_function_length_check_counts_what_it_should() {
    let body = |n: usize| (0..n).map(|_| "    x();\n").collect::<String>();
    let src = format!(
        "pub fn short() {{\n{}}}\nfn long() {{\n    let s = \"}}\";\n    let c = '{{';\n{}}}\n",
        body(3),
        body(95)
    );
    let long = long_functions(&src, Path::new("x.rs"), 90);
    assert_eq!(long, vec![("x.rs:6 long".to_string(), 99)]);
}

/// `--flag a|b|c` with `values` as the code declares them is in `text` (what `name` is).
fn assert_lists(text: &str, name: &str, flag: &str, values: &[String]) {
    let want = format!("{flag} {}", values.join("|"));
    assert!(
        text.contains(&want),
        "{name} should list `{want}` (the values the code declares)"
    );
}

/// The names of `all`, as the command line spells them.
fn names<T: std::fmt::Display>(all: &[T]) -> Vec<String> {
    all.iter().map(T::to_string).collect()
}

#[test]
fn readme_lists_each_choice_as_the_code_declares_it() {
    use wgdepth::gpu::kernels::{conv_px::Tile, depthwise_px};
    use wgdepth::gpu::{ConvKernel, ConvWeightLoads, PointwiseVariant, Precision};
    let readme = read("README.md");
    let lists = [
        ("--conv-tile", names(Tile::ALL)),
        ("--conv-kernel", names(ConvKernel::ALL)),
        ("--conv-weights", names(ConvWeightLoads::ALL)),
        ("--pointwise", names(PointwiseVariant::ALL)),
        ("--precision", names(Precision::ALL)),
        ("--depthwise-pixels", names(&depthwise_px::pixel_counts())),
        ("--upsample", names(wgdepth::models::Upsample::ALL)),
        ("--crop", names(wgdepth::eval::Crop::ALL)),
        ("--align", names(wgdepth::eval::Align::ALL)),
        ("--fit", names(wgdepth::scale::FitKind::ALL)),
        ("--model", names(&wgdepth::models::Arch::named())),
    ];
    for (flag, values) in &lists {
        assert_lists(&readme, "README.md", flag, values);
    }
}

#[test]
fn design_notes_have_a_row_for_each_tile_and_no_other() {
    use wgdepth::gpu::kernels::conv_px::Tile;
    let design = read("docs/design.md");
    let section = design
        .split("## px conv tiles")
        .nth(1)
        .expect("design.md has the px conv tiles section");
    let rows: Vec<&str> = section
        .lines()
        .filter_map(|l| l.strip_prefix("| "))
        .filter_map(|l| l.split(' ').next())
        .filter(|t| t.contains('x') && t.chars().next().is_some_and(|c| c.is_ascii_digit()))
        .collect();
    assert_eq!(
        rows,
        names(Tile::ALL),
        "docs/design.md's tile table against Tile::ALL"
    );
}
