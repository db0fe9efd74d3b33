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
    let mut child = spawn_piped(cwd, args);
    drop(child.stdout.take());
    child.wait_with_output().expect("wait for metafab")
}

/// Start the `metafab` binary with `args` in `cwd`, stdout and stderr piped.
fn spawn_piped(cwd: &Path, args: &[&str]) -> std::process::Child {
    use std::process::Stdio;
    Command::new(env!("CARGO_BIN_EXE_metafab"))
        .args(args)
        .current_dir(cwd)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run metafab")
}

/// Every file under `d`, recursively.
pub fn files_under(d: &Path) -> Vec<PathBuf> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(d).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            v.extend(files_under(&p));
        } else {
            v.push(p);
        }
    }
    v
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

/// The python for KLayout checks: `METAFAB_PYTHON`, default `python3`.
pub fn klayout_python() -> String {
    std::env::var("METAFAB_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// What a bounded run of the binary gave.
pub struct Bounded {
    pub output: Output,
    pub seconds: f64,
    /// Peak resident memory of the process (bytes, from `wait4`'s rusage).
    pub max_rss: u64,
    /// Killed by the watchdog.
    pub killed: bool,
}

/// Run the `metafab` binary with `args` in `cwd`, killed after `limit` seconds; its peak memory
/// measured by the kernel (`wait4`).
pub fn metafab_bounded(cwd: &Path, args: &[&str], limit: f64) -> Bounded {
    use std::io::Read;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let t = std::time::Instant::now();
    let mut child = spawn_piped(cwd, args);
    let pid = child.id() as libc::pid_t;
    let (mut so, mut se) = (child.stdout.take().unwrap(), child.stderr.take().unwrap());
    let out = std::thread::spawn(move || {
        let mut v = Vec::new();
        so.read_to_end(&mut v).ok();
        v
    });
    let err = std::thread::spawn(move || {
        let mut v = Vec::new();
        se.read_to_end(&mut v).ok();
        v
    });
    let done = Arc::new(AtomicBool::new(false));
    let killed = Arc::new(AtomicBool::new(false));
    let (d, k) = (done.clone(), killed.clone());
    std::thread::spawn(move || {
        let end = std::time::Instant::now() + std::time::Duration::from_secs_f64(limit);
        while std::time::Instant::now() < end {
            if d.load(Ordering::SeqCst) {
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        if !d.load(Ordering::SeqCst) {
            k.store(true, Ordering::SeqCst);
            // SAFETY: `pid` is our child, not yet reaped (we reap it below).
            unsafe { libc::kill(pid, libc::SIGKILL) };
        }
    });
    let mut status = 0;
    // SAFETY: a zeroed rusage is a valid value for wait4 to fill.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: waits for our own child; the pointers are to live locals.
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    done.store(true, Ordering::SeqCst);
    assert_eq!(r, pid, "wait4");
    let seconds = t.elapsed().as_secs_f64();
    use std::os::unix::process::ExitStatusExt;
    let output = Output {
        status: std::process::ExitStatus::from_raw(status),
        stdout: out.join().unwrap(),
        stderr: err.join().unwrap(),
    };
    std::mem::forget(child);
    Bounded {
        output,
        seconds,
        max_rss: usage.ru_maxrss as u64 * 1024,
        killed: killed.load(Ordering::SeqCst),
    }
}
