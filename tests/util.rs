//! Helpers shared by the integration tests: a temporary directory per test and a runner for the
//! `metafab` binary.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Path of the repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The default recipe.
pub fn default_recipe() -> PathBuf {
    repo().join("layouts/fisheye140.toml")
}

/// A fresh temporary directory, removed when dropped.
pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("tempdir")
}

/// Run the `metafab` binary with `args` in `cwd`.
pub fn metafab(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_metafab"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run metafab")
}

/// Run the `metafab` binary with `args` in `cwd` with its stdout closed before the first
/// write (the reader of `metafab ... | head -c 0` gone): every write gets EPIPE.
pub fn metafab_stdout_closed(cwd: &Path, args: &[&str]) -> Output {
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_metafab"))
        .args(args)
        .current_dir(cwd)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run metafab");
    drop(child.stdout.take());
    child.wait_with_output().expect("wait for metafab")
}

/// Write `text` to `dir/name` and return the path.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write");
    p
}

/// The default recipe's text with `from` replaced by `to` (panics if `from` is absent).
pub fn recipe_with(from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(default_recipe()).expect("read recipe");
    assert!(text.contains(from), "recipe does not contain {from:?}");
    text.replacen(from, to, 1)
}
