//! The layers of the library point one way (docs/ARCHITECTURE.md): every `crate::X` path in the code
//! (not in comments) of a module under `src/M/` or `src/M.rs` names a module `X` of a lower layer than
//! `M`, or `M` itself.
//!
//! Layers, bottom first: `model`; `equilibrium` (the solvers' contract) and `analysis`, each on `model`
//! alone; `dynamics`; `statics`; `protocol`; `io`; `commands`.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

const LAYERS: [(&str, usize); 8] = [
    ("model", 0),
    ("equilibrium", 1),
    ("analysis", 1),
    ("dynamics", 2),
    ("statics", 3),
    ("protocol", 4),
    ("io", 5),
    ("commands", 6),
];

fn layer(module: &str) -> Option<usize> {
    LAYERS.iter().find(|(m, _)| *m == module).map(|(_, l)| *l)
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let path = entry.path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The top-level module a file of `src/` belongs to (`None` for the crate root and the binary).
fn module_of(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).unwrap();
    let first = rel
        .components()
        .next()?
        .as_os_str()
        .to_string_lossy()
        .to_string();
    let name = first.trim_end_matches(".rs").to_string();
    (name != "lib" && name != "main").then_some(name)
}

/// The modules `crate::X` named in the code of `text`, comments left out.
fn crate_paths(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(at) = rest.find("crate::") {
            let after = &rest[at + "crate::".len()..];
            let name: String = after
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.insert(name);
            }
            rest = after;
        }
    }
    out
}

#[test]
fn every_module_uses_only_the_layers_below_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut wrong = Vec::new();
    for file in &files {
        let Some(module) = module_of(&src, file) else {
            continue;
        };
        let own = layer(&module).unwrap_or_else(|| {
            panic!(
                "{}: top-level module `{module}` has no layer in tests/layers.rs",
                file.display()
            )
        });
        let text = std::fs::read_to_string(file).unwrap();
        for used in crate_paths(&text) {
            let Some(theirs) = layer(&used) else {
                continue;
            };
            if used != module && theirs >= own {
                wrong.push(format!(
                    "{} (layer `{module}`) uses crate::{used}",
                    file.strip_prefix(&src).unwrap().display()
                ));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "imports against the layers:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn the_layer_check_sees_a_path_against_the_layers() {
    let paths = crate_paths(
        "use crate::io::config::Config; // crate::commands in a comment\nlet x = crate::model::A;",
    );
    assert_eq!(
        paths.into_iter().collect::<Vec<_>>(),
        vec!["io".to_string(), "model".to_string()]
    );
}
