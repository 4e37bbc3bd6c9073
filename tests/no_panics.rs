//! Lint: no `unwrap`, `expect`, `panic!`, `unreachable!` or `todo!` in library code outside
//! tests, unless the line (or the one above) documents the internal invariant that makes it
//! unreachable from user input with a `invariant:` comment.

use std::path::Path;

fn scan(dir: &Path, hits: &mut Vec<String>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            scan(&path, hits);
            continue;
        }
        if path.extension().is_none_or(|e| e != "rs") || path.file_name().is_some_and(|n| n == "tests.rs") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let mut prev = "";
        for (i, line) in text.lines().enumerate() {
            if line.trim_start().starts_with("#[cfg(test)]") {
                break; // test modules sit at the end of each file
            }
            let code = line.split("//").next().unwrap_or("");
            let bad = [".unwrap()", ".expect(", "panic!(", "unreachable!(", "todo!(", "unimplemented!("].iter().any(|p| code.contains(p));
            if bad && !line.contains("invariant:") && !prev.contains("invariant:") {
                hits.push(format!("{}:{}: {}", path.display(), i + 1, line.trim()));
            }
            prev = line;
        }
    }
}

#[test]
fn library_code_has_no_unchecked_panics() {
    let mut hits = Vec::new();
    scan(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"), &mut hits);
    assert!(hits.is_empty(), "panicking calls without an `invariant:` comment:\n{}", hits.join("\n"));
}
