//! The module layers of `src/lib.rs` hold: outside unit tests, no module imports one in a
//! higher layer.

use std::path::Path;

/// Layer of each top-level module, bottom up (src/lib.rs, docs/architecture.md).
const LAYERS: [(&str, usize); 20] = [
    ("geometry", 0), ("scene", 0), ("plotting", 0), ("progress", 0),
    ("catalog", 1), ("sim", 2), ("perception", 3), ("physics", 4), ("dataset", 5),
    ("language", 6), ("model", 7), ("diffusion", 7), ("guidance", 7), ("relations", 8), ("textmap", 8),
    ("plan", 9), ("prior", 9), ("eval", 10), ("viz", 10), ("cli", 11),
];

fn layer(module: &str) -> Option<usize> {
    LAYERS.iter().find(|(m, _)| *m == module).map(|(_, l)| *l)
}

/// Upward `crate::` paths in the non-test code of `file`, as `file:line: from -> to`.
fn upward(file: &Path, module: &str, out: &mut Vec<String>) {
    let text = std::fs::read_to_string(file).unwrap();
    let own = layer(module).unwrap_or_else(|| panic!("{} is in no layer: add it to LAYERS and src/lib.rs's docs", module));
    if file.file_name().is_some_and(|n| n == "tests.rs") {
        return;
    }
    for (i, line) in text.lines().enumerate() {
        if line.starts_with("#[cfg(test)]") {
            break;
        }
        let code = line.split("//").next().unwrap_or("");
        for (k, _) in code.match_indices("crate::") {
            let target: String = code[k + 7..].chars().take_while(|c| c.is_ascii_lowercase() || *c == '_').collect();
            if layer(&target).is_some_and(|l| l > own) {
                out.push(format!("{}:{}: {module} -> {target}", file.display(), i + 1));
            }
        }
    }
}

fn walk(dir: &Path, module: &str, out: &mut Vec<String>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            walk(&path, module, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            upward(&path, module, out);
        }
    }
}

#[test]
fn no_module_imports_a_higher_layer() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut found = Vec::new();
    for entry in std::fs::read_dir(&src).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        if ["lib", "main"].contains(&name.as_str()) {
            continue;
        }
        if path.is_dir() {
            walk(&path, &name, &mut found);
        } else {
            upward(&path, &name, &mut found);
        }
    }
    assert!(found.is_empty(), "imports that cross the layers upward:\n{}", found.join("\n"));
}

#[test]
fn every_module_of_lib_rs_has_a_layer() {
    let lib = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs")).unwrap();
    for line in lib.lines().filter_map(|l| l.strip_prefix("pub mod ")) {
        let module = line.trim_end_matches(';');
        assert!(layer(module).is_some(), "module {module} has no layer");
    }
}
