//! Where the shipped files are found, so the binary plans from any working directory.
//!
//! The default paths name files of the repository's `models/` folder
//! (`models/pose-ddpm-prior/model.bpk`, `models/minilm`, ...). A path that exists as given
//! (relative to the working directory, or absolute) is used as it is, so `--model FILE` and the
//! other path flags keep their meaning. Otherwise a path under `models/` is looked up, in order:
//!
//! 1. beside the executable: `<bin>/models/...`, then `<bin>/../share/rearrange/models/...`;
//! 2. under `$REARRANGE_MODELS` (the folder that plays `models/`);
//! 3. in the user cache, `$XDG_CACHE_HOME/rearrange` else `~/.cache/rearrange` (where
//!    `scripts/fetch-models.sh` puts the sentence encoder, `minilm/`);
//! 4. in the source tree the binary was built from (what `cargo install --path .` leaves).

use std::path::{Path, PathBuf};

/// Environment variable naming a folder that plays the role of `models/`.
pub const MODELS_ENV: &str = "REARRANGE_MODELS";

/// The project's user cache folder: `$XDG_CACHE_HOME/rearrange`, else `$HOME/.cache/rearrange`.
pub fn user_cache() -> Option<PathBuf> {
    let xdg = std::env::var_os("XDG_CACHE_HOME").filter(|v| !v.is_empty()).map(PathBuf::from);
    let base = xdg.or_else(|| std::env::var_os("HOME").filter(|v| !v.is_empty()).map(|h| PathBuf::from(h).join(".cache")))?;
    Some(base.join("rearrange"))
}

/// Every place `path` is looked for, in order (module docs); only the path itself when it is
/// absolute or not under `models/`.
pub fn candidates(path: &Path) -> Vec<PathBuf> {
    let mut out = vec![path.to_path_buf()];
    let Ok(rest) = path.strip_prefix("models") else { return out };
    if let Some(bin) = std::env::current_exe().ok().and_then(|e| e.parent().map(Path::to_path_buf)) {
        out.push(bin.join(path));
        out.push(bin.join("../share/rearrange").join(path));
    }
    if let Some(root) = std::env::var_os(MODELS_ENV).filter(|v| !v.is_empty()) {
        out.push(PathBuf::from(root).join(rest));
    }
    if let Some(cache) = user_cache() {
        out.push(cache.join(rest));
    }
    out.push(Path::new(env!("CARGO_MANIFEST_DIR")).join(path));
    out
}

/// The first of [`candidates`] that exists, else `path` unchanged (its loader then reports it
/// missing, with [`looked_in`]).
pub fn locate(path: &Path) -> PathBuf {
    candidates(path).into_iter().find(|p| p.exists()).unwrap_or_else(|| path.to_path_buf())
}

/// "looked in A, B, C" for an error about `path` (the path alone when it is not a shipped one).
pub fn looked_in(path: &Path) -> String {
    let places = candidates(path);
    if places.len() == 1 {
        return format!("looked in {}", path.display());
    }
    let unset = if std::env::var_os(MODELS_ENV).is_some_and(|v| !v.is_empty()) { String::new() } else { format!("; ${MODELS_ENV} is not set") };
    format!("looked in {}{unset}", places.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shipped_path_is_found_in_the_source_tree_from_any_directory_and_a_given_path_is_kept() {
        let shipped = Path::new("models/pose-ddpm-prior/model.json");
        let found = locate(shipped);
        assert!(found.is_file(), "{}", found.display());
        let order = candidates(shipped);
        assert_eq!(order[0], shipped, "the path as given comes first");
        assert_eq!(order.last().unwrap(), &Path::new(env!("CARGO_MANIFEST_DIR")).join(shipped));
        // Not under models/: only the path itself.
        assert_eq!(candidates(Path::new("runs/x/model.bpk")), [PathBuf::from("runs/x/model.bpk")]);
        let missing = Path::new("models/no-such-model/model.bpk");
        assert_eq!(locate(missing), missing);
        let said = looked_in(missing);
        assert!(said.contains(env!("CARGO_MANIFEST_DIR")) && said.contains("share/rearrange"), "{said}");
    }
}
