//! The module layers of `src/lib.rs` hold: outside unit tests, a module imports only
//! modules of lower layers.

use std::path::Path;

/// Layer of each top-level module, bottom up (src/lib.rs, docs/architecture.md). A module
/// may use modules of lower layers only, so modules of one layer are independent.
const LAYERS: [(&str, usize); 24] = [
    ("geometry", 0), ("plotting", 0), ("progress", 0), ("shipped", 0), ("scene", 1),
    ("catalog", 2), ("sim", 3), ("perception", 4), ("physics", 5), ("dataset", 6), ("language", 7),
    ("diffusion", 8), ("model", 9), ("guidance", 9), ("sampler", 10),
    ("relations", 11), ("training", 11), ("textmap", 12),
    ("plan", 13), ("prior", 14), ("eval", 15), ("viz", 15), ("serve", 15), ("cli", 16),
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
            if target != module && layer(&target).is_some_and(|l| l >= own) {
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
fn every_module_imports_only_lower_layers() {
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
    assert!(found.is_empty(), "imports that do not go down the layers:\n{}", found.join("\n"));
}

#[test]
fn every_module_of_lib_rs_has_a_layer() {
    let lib = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs")).unwrap();
    for line in lib.lines().filter_map(|l| l.strip_prefix("pub mod ")) {
        let module = line.trim_end_matches(';');
        assert!(layer(module).is_some(), "module {module} has no layer");
    }
}
