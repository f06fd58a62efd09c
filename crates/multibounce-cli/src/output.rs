//! Output paths checked before any work, so that no computation is thrown away for a
//! typo in `--out`.

use std::path::{Path, PathBuf};

/// The folder a file `path` goes into (`.` for a bare file name).
fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Checks that a file can be created in `dir` (by creating and removing a probe file).
fn probe(dir: &Path, what: &Path) -> Result<(), String> {
    let probe = dir.join(format!(".multibounce-probe-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| format!("cannot write {}: {}", what.display(), describe(&e)))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// An I/O error for a person: the OS's words without Rust's debug form.
#[must_use]
pub fn describe(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file or folder".into(),
        std::io::ErrorKind::PermissionDenied => "permission denied".into(),
        _ => e.to_string(),
    }
}

/// Checks that every file in `paths` can be written: its folder exists and accepts a new
/// file, and `extensions` (when not empty) lists its extension.
pub fn check_files<'a>(paths: impl IntoIterator<Item = &'a PathBuf>, extensions: &[&str]) -> Result<(), String> {
    for p in paths {
        if !extensions.is_empty() {
            let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
            if !extensions.contains(&ext.as_str()) {
                return Err(format!(
                    "cannot write {}: expected a file ending in .{}",
                    p.display(),
                    extensions.join(", .")
                ));
            }
        }
        let dir = folder_of(p);
        if !dir.is_dir() {
            return Err(format!("cannot write {}: the folder {} does not exist", p.display(), dir.display()));
        }
        probe(&dir, p)?;
    }
    Ok(())
}

/// Creates the output folder `dir` (and its parents) and checks that files can be
/// written there.
pub fn prepare_folder(dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir)
        .map_err(|e| format!("cannot create the folder {}: {}", dir.display(), describe(&e)))?;
    probe(dir, dir)
}
