//! The layers of the code point down only (ARCHITECTURE.md). This test
//! reads the sources and fails on an import that points up:
//! - in the core (`crates/gaitd-core`), a module may use only modules of a
//!   lower layer of [`CORE_LAYERS`];
//! - in the shell (`src/`), [`SHELL_LAYERS`]: `job` (what a job is) uses
//!   no other module, `store` none of `jobs`, `api`, `cli`; `jobs` none of
//!   `api`, `cli`; `api` not `cli`.
//!
//! An import is a `crate::module` path outside a comment (doc links are
//! comments: they may point anywhere).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The core's modules from the bottom layer up; a module may import the
/// modules of the layers before its own, not those of its own layer.
const CORE_LAYERS: &[&[&str]] = &[
    &["scalar", "observe", "step"],
    &["integrate"],
    &["model"],
    &["joints"],
    &["orbit"],
    &["gait"],
    &["continuation"],
    &["bifurcation", "seed"],
    &["homotopy"],
    &["atlas"],
    &["locus", "robot"],
    &["sensitivity"],
    &["trajectory"],
    &["front"],
    &["design"],
    &["map"],
    &["sweep"],
];

/// The shell's modules from the bottom layer up.
const SHELL_LAYERS: &[&[&str]] = &[&["job"], &["store"], &["jobs"], &["api"], &["cli"]];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The top-level module a source file belongs to (`src/orbit/stride.rs`
/// is `orbit`), or `None` for the crate root.
fn module_of(src: &Path, file: &Path) -> Option<String> {
    let relative = file.strip_prefix(src).unwrap();
    let first = relative.components().next()?.as_os_str().to_str()?.to_string();
    let name = first.trim_end_matches(".rs").to_string();
    (!matches!(name.as_str(), "lib" | "main")).then_some(name)
}

/// The `crate::x` modules a file uses outside comments.
fn imports(text: &str) -> Vec<String> {
    let mut found = Vec::new();
    for line in text.lines() {
        let code = match line.find("//") {
            Some(i) => &line[..i],
            None => line,
        };
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            let after = &rest[i + "crate::".len()..];
            let name: String = after
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                found.push(name);
            }
            rest = after;
        }
        // `use crate::{a, b::c}` groups.
        if let Some(i) = code.find("crate::{") {
            let group = &code[i + "crate::{".len()..];
            for part in group.split([',', '}']) {
                let name: String = part
                    .trim()
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                if !name.is_empty() {
                    found.push(name);
                }
            }
        }
    }
    found
}

/// Every import that points up or sideways, as "file: a -> b".
fn violations(src: &Path, layers: &[&[&str]]) -> Vec<String> {
    let layer: BTreeMap<&str, usize> = layers
        .iter()
        .enumerate()
        .flat_map(|(i, modules)| modules.iter().map(move |m| (*m, i)))
        .collect();
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let mut bad = Vec::new();
    for file in files {
        let Some(module) = module_of(src, &file) else { continue };
        let own = *layer
            .get(module.as_str())
            .unwrap_or_else(|| panic!("module `{module}` is in no layer: add it to tests/layers.rs"));
        let text = std::fs::read_to_string(&file).unwrap();
        for used in imports(&text) {
            if used == module {
                continue;
            }
            if let Some(&other) = layer.get(used.as_str()) {
                if other >= own {
                    bad.push(format!("{}: {module} -> {used}", file.display()));
                }
            }
        }
    }
    bad
}

#[test]
fn the_core_imports_only_lower_layers() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/gaitd-core/src");
    let bad = violations(&src, CORE_LAYERS);
    assert!(bad.is_empty(), "imports that point up:\n{}", bad.join("\n"));
}

#[test]
fn the_shell_imports_only_lower_layers() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let bad = violations(&src, SHELL_LAYERS);
    assert!(bad.is_empty(), "imports that point up:\n{}", bad.join("\n"));
}

#[test]
fn the_checker_sees_imports_and_skips_comments() {
    let text = "use crate::atlas::Atlas;\nuse crate::{model::Model, gait};\n/// [`crate::cli`]\nlet x = crate::seed::find(); // crate::api\n";
    assert_eq!(imports(text), ["atlas", "model", "gait", "seed"]);
}
