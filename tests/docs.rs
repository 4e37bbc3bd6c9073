//! The docs cannot drift from the program: every command shown in README.md and docs/*.md
//! runs and exits as documented, the JSON examples of docs/formats.md have the field names and
//! types of real output, every field the program writes is named there, and the example
//! scenes regenerate bit for bit from the commands in scenes/README.md.
//!
//! What counts as a command: a line of a code block (fenced, or indented by four spaces) that
//! starts with `rearrange ` or `cargo run --release -- `. A line with a placeholder (an
//! upper-case word such as `FILE.ply` or `TEXT`, or `[`, `|`, `...`) is a synopsis, not a
//! command. A trailing `# exit N` says the documented exit status (default 0). Long commands
//! run in a short form: `eval` on 2 scenes; a viewer-spawning command records to a file.

use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn doc_files() -> Vec<PathBuf> {
    let mut files = vec![root().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs")).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|x| x == "md")).collect();
    docs.sort();
    files.extend(docs);
    files
}

/// The lines of a Markdown file's code blocks (fenced or indented), with their line numbers;
/// a line ending in `\` continues on the next.
fn code_lines(text: &str) -> Vec<(usize, String)> {
    let mut out: Vec<(usize, String)> = Vec::new();
    let mut fenced = false;
    let mut continued = false;
    for (k, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        let code = if fenced { Some(line.trim()) } else { line.strip_prefix("    ").map(str::trim) };
        let Some(code) = code else {
            continued = false;
            continue;
        };
        let (code, continues) = match code.strip_suffix('\\') {
            Some(c) => (c.trim_end(), true),
            None => (code, false),
        };
        match out.last_mut() {
            Some((_, last)) if continued => {
                last.push(' ');
                last.push_str(code);
            }
            _ => out.push((k + 1, code.to_string())),
        }
        continued = continues;
    }
    out
}

/// The arguments of a documented command line (after `rearrange` or `cargo run --release --`),
/// its expected exit status, or `None` for a line that is no command or a synopsis.
fn documented_command(line: &str) -> Option<(String, i32)> {
    let line = line.strip_prefix("$ ").unwrap_or(line);
    let args = line.strip_prefix("rearrange ").or_else(|| line.strip_prefix("cargo run --release -- "))?;
    let (args, comment) = match args.find(" #") {
        Some(k) => (&args[..k], args[k + 2..].trim()),
        None => (args, ""),
    };
    let exit = comment.strip_prefix("exit ").and_then(|c| c.split_whitespace().next()?.parse().ok()).unwrap_or(0);
    let placeholder = |w: &str| {
        let w = w.trim_matches(|c| c == '"' || c == '\'');
        let stem = w.split('.').next().unwrap_or("");
        !stem.is_empty() && stem.chars().all(|c| c.is_ascii_uppercase() || c == '_' || c.is_ascii_digit()) && stem.chars().next().is_some_and(|c| c.is_ascii_uppercase())
    };
    if args.contains('[') || args.contains('|') || args.contains("...") || args.contains('<') || args.split_whitespace().any(placeholder) {
        return None;
    }
    Some((args.trim().to_string(), exit))
}

/// The short form a command runs in: `eval` on 2 scenes, viewer spawns written to a file.
fn short_form(args: &str, dir: &Path) -> String {
    let mut words: Vec<String> = args.split(' ').map(str::to_string).collect();
    if words.first().is_some_and(|w| w == "eval") {
        match words.iter().position(|w| w == "--scenes") {
            Some(k) if k + 1 < words.len() => words[k + 1] = "2".into(),
            _ => words.extend(["--scenes".into(), "2".into()]),
        }
        if !words.iter().any(|w| w == "--out") {
            words.extend(["--out".into(), dir.join("eval").display().to_string()]);
        }
    }
    let spawns = words.iter().position(|w| w == "--rerun-spawn");
    if let Some(k) = spawns {
        words[k] = format!("--rerun {}", dir.join("spawn.rrd").display());
    } else if words.first().is_some_and(|w| w == "view") && !words.iter().any(|w| w == "--rerun") {
        words.push(format!("--rerun {}", dir.join("view.rrd").display()));
    }
    words.join(" ")
}

/// A scratch folder that sees the repository's scenes, models and prompts by their relative
/// paths, so documented commands run as written without writing into the repository.
fn scratch() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for name in ["scenes", "models", "prompts"] {
        std::os::unix::fs::symlink(root().join(name), dir.path().join(name)).unwrap();
    }
    dir
}

#[test]
fn every_documented_command_runs_and_exits_as_documented() {
    let bin = env!("CARGO_BIN_EXE_rearrange");
    let dir = scratch();
    let mut ran = 0;
    let mut failures = Vec::new();
    for file in doc_files() {
        let text = std::fs::read_to_string(&file).unwrap();
        for (line_no, line) in code_lines(&text) {
            let Some((args, exit)) = documented_command(&line) else { continue };
            let run = short_form(&args, dir.path());
            let out = Command::new("sh").arg("-c").arg(format!("{bin} {run}")).current_dir(dir.path()).output().unwrap();
            ran += 1;
            if out.status.code() != Some(exit) {
                failures.push(format!("{}:{line_no}: `{args}` exited {:?}, documented {exit}: {}", file.display(), out.status.code(), String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or("")));
            }
        }
    }
    assert!(ran >= 5, "only {ran} documented commands found");
    assert!(failures.is_empty(), "{} of {ran} documented commands failed:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn synopses_are_told_apart_from_commands() {
    assert_eq!(documented_command("rearrange --scene FILE.ply --goal TEXT [flags]"), None);
    assert_eq!(documented_command("rearrange eval --suite default|guidance"), None);
    assert_eq!(documented_command("cargo run --release -- --scene scenes/shelf.ply --goal \"mustard left of can\""), Some(("--scene scenes/shelf.ply --goal \"mustard left of can\"".into(), 0)));
    assert_eq!(documented_command("rearrange --scene scenes/shelf.ply --goal \"soup on the box\" --retries 0   # exit 3"), Some(("--scene scenes/shelf.ply --goal \"soup on the box\" --retries 0".into(), 3)));
    assert_eq!(documented_command("scripts/test.sh"), None);
    let lines = code_lines("text\n\n    rearrange eval --suite prior \\\n      --scenes 3\n    rearrange parse --scene scenes/shelf.ply --goal \"x\"\n");
    assert_eq!(lines[0], (3, "rearrange eval --suite prior --scenes 3".to_string()));
    assert_eq!(lines.len(), 2);
    let dir = Path::new("/x");
    assert_eq!(short_form("eval --suite default --scenes 100", dir), "eval --suite default --scenes 2 --out /x/eval");
    assert_eq!(short_form("view scenes/shelf.ply --truth", dir), "view scenes/shelf.ply --truth --rerun /x/view.rrd");
}

/// JSON type name of a value.
fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "bool",
        Value::Number(_) => "number",
        Value::String(_) => "string",
        Value::Array(_) => "array",
        Value::Object(_) => "object",
    }
}

/// Every key path of `v` (array elements as `[]`) with the JSON types seen there.
fn schema(v: &Value, path: &str, out: &mut BTreeMap<String, BTreeSet<&'static str>>) {
    out.entry(path.to_string()).or_default().insert(kind(v));
    match v {
        Value::Object(m) => m.iter().for_each(|(k, x)| schema(x, &format!("{path}.{k}"), out)),
        Value::Array(a) => a.iter().for_each(|x| schema(x, &format!("{path}[]"), out)),
        _ => {}
    }
}

/// Output of the program as JSON (stdout), run in `dir`.
fn output_json(dir: &Path, args: &[&str]) -> Value {
    let out = Command::new(env!("CARGO_BIN_EXE_rearrange")).current_dir(dir).args(args).output().unwrap();
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{args:?}: {e}: {}", String::from_utf8_lossy(&out.stderr)))
}

/// The outputs the examples of docs/formats.md show, by example name.
fn real_outputs(dir: &Path) -> BTreeMap<&'static str, Vec<Value>> {
    let plan = |goal: &str, extra: &[&str]| {
        let mut args = vec!["--scene", "scenes/shelf.ply", "--goal", goal, "--json"];
        args.extend_from_slice(extra);
        output_json(dir, &args)
    };
    BTreeMap::from([
        ("plan", vec![plan("mustard left of can", &[]), plan("mustard left of can", &["--top", "3"]), plan("the mustard on the bottom shelf and far from the can", &[]), plan("the mustard left of the can and leave the apple alone", &[])]),
        ("plan-infeasible", vec![plan("put the soup can on top of the cracker box", &["--retries", "0"])]),
        ("parse", vec![output_json(dir, &["parse", "--scene", "scenes/kitchen.ply", "--goal", "put the mug on the top shelf and do not move the bowl"])]),
        ("sample", vec![output_json(dir, &["sample", "--scene", "scenes/shelf.ply", "--samples", "2"])]),
    ])
}

/// The JSON blocks of `text` that follow an `<!-- example: NAME -->` line, by name.
fn examples(text: &str) -> Vec<(String, usize, Value)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (k, line) in lines.iter().enumerate() {
        let Some(name) = line.trim().strip_prefix("<!-- example:").and_then(|r| r.strip_suffix("-->")) else { continue };
        assert!(lines.get(k + 1).is_some_and(|l| l.trim() == "```json"), "line {}: an example marker must precede a ```json block", k + 1);
        let end = lines[k + 2..].iter().position(|l| l.trim() == "```").expect("unclosed example") + k + 2;
        let body = lines[k + 2..end].join("\n");
        let value = serde_json::from_str(&body).unwrap_or_else(|e| panic!("docs/formats.md:{}: example {name} is not valid JSON: {e}", k + 1));
        out.push((name.trim().to_string(), k + 1, value));
    }
    out
}

#[test]
fn documented_json_has_the_fields_and_types_of_real_output_and_every_field_is_named() {
    let dir = scratch();
    let doc = std::fs::read_to_string(root().join("docs/formats.md")).unwrap();
    let real = real_outputs(dir.path());
    let found = examples(&doc);
    let names: BTreeSet<&str> = found.iter().map(|(n, _, _)| n.as_str()).collect();
    assert_eq!(names, real.keys().copied().collect(), "docs/formats.md has an example of each output");
    let mut problems = Vec::new();
    for (name, line, example) in &found {
        let mut truth = BTreeMap::new();
        real[name.as_str()].iter().for_each(|v| schema(v, "", &mut truth));
        let mut shown = BTreeMap::new();
        schema(example, "", &mut shown);
        for (path, kinds) in &shown {
            match truth.get(path) {
                None => problems.push(format!("line {line}: example {name} shows `{path}`, which the program does not write")),
                Some(t) if !kinds.iter().all(|k| *k == "null" || t.contains(k)) => problems.push(format!("line {line}: example {name}: `{path}` is {kinds:?} in the doc, {t:?} in real output")),
                _ => {}
            }
        }
    }
    // Every field name the program writes is named in backticks somewhere in the doc.
    let mut fields = BTreeSet::new();
    for v in real.values().flatten() {
        let mut s = BTreeMap::new();
        schema(v, "", &mut s);
        fields.extend(s.keys().filter_map(|p| p.rsplit('.').next().map(|k| k.trim_end_matches("[]").to_string())).filter(|k| !k.is_empty()));
    }
    for f in fields {
        if !doc.contains(&format!("`{f}`")) && !doc.contains(&format!("\"{f}\"")) {
            problems.push(format!("field `{f}` is written by the program but not documented in docs/formats.md"));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_example_scenes_regenerate_bit_for_bit_from_their_documented_commands() {
    let text = std::fs::read_to_string(root().join("scenes/README.md")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut checked = 0;
    for cmd in text.split('`').filter(|c| c.starts_with("rearrange gen-scene ")) {
        let words: Vec<&str> = cmd.split_whitespace().skip(1).collect();
        let k = words.iter().position(|w| *w == "--out").expect("gen-scene command without --out");
        let shipped = root().join(words[k + 1]);
        let fresh = dir.path().join(shipped.file_name().unwrap());
        let mut args: Vec<String> = words.iter().map(|w| w.to_string()).collect();
        args[k + 1] = fresh.display().to_string();
        let out = Command::new(env!("CARGO_BIN_EXE_rearrange")).current_dir(root()).args(&args).output().unwrap();
        assert!(out.status.success(), "{cmd}: {}", String::from_utf8_lossy(&out.stderr));
        assert!(std::fs::read(&fresh).unwrap() == std::fs::read(&shipped).unwrap(), "{cmd}: {} differs from the regenerated file", shipped.display());
        let truth = |p: &Path| std::fs::read(p.with_extension("truth.json")).unwrap();
        assert!(truth(&fresh) == truth(&shipped), "{cmd}: the truth sidecar differs");
        checked += 1;
    }
    assert!(checked >= 4, "only {checked} scene commands in scenes/README.md");
}
