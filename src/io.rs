//! Atomic file output: every file the tool writes goes to a temporary sibling first and is
//! renamed into place only when complete, so a failed run never leaves a half-written file.

use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A file being written atomically. Data go to `<path>.tmp`; [`AtomicFile::commit`] flushes,
/// syncs and renames. Dropping without commit removes the temporary file.
pub struct AtomicFile {
    path: PathBuf,
    tmp: PathBuf,
    writer: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Create the temporary file (and the parent directory) for `path`.
    pub fn create(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        let mut tmp = path.clone().into_os_string();
        tmp.push(".tmp");
        let tmp = PathBuf::from(tmp);
        let file = File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        Ok(AtomicFile {
            path,
            tmp,
            writer: Some(BufWriter::with_capacity(1 << 20, file)),
        })
    }

    /// The final path of the file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The writer for the file's contents.
    pub fn writer(&mut self) -> &mut BufWriter<File> {
        self.writer.as_mut().expect("writer present until commit")
    }

    /// Write all of `bytes`, mapping errors to this file.
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<()> {
        let tmp = self.tmp.clone();
        self.writer()
            .write_all(bytes)
            .map_err(|e| Error::io(tmp, e))
    }

    /// Flush, sync and rename into place.
    pub fn commit(mut self) -> Result<()> {
        let writer = self.writer.take().expect("writer present until commit");
        let file = writer
            .into_inner()
            .map_err(|e| Error::io(&self.tmp, e.into_error()))?;
        file.sync_all().map_err(|e| Error::io(&self.tmp, e))?;
        drop(file);
        std::fs::rename(&self.tmp, &self.path).map_err(|e| Error::io(&self.path, e))
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.writer.is_some() {
            self.writer = None;
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Write `bytes` to `path` atomically.
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)?;
    f.commit()
}

/// `value` as pretty JSON with a trailing newline (`path` names the file in errors).
pub fn json_bytes<T: serde::Serialize>(path: impl AsRef<Path>, value: &T) -> Result<Vec<u8>> {
    let mut text = serde_json::to_string_pretty(value)
        .map_err(|e| Error::io(path.as_ref(), std::io::Error::other(e)))?;
    text.push('\n');
    Ok(text.into_bytes())
}

/// Serialise `value` as pretty JSON (with a trailing newline) and write it atomically.
pub fn write_json<T: serde::Serialize>(path: impl AsRef<Path>, value: &T) -> Result<()> {
    let bytes = json_bytes(path.as_ref(), value)?;
    write_atomic(path, &bytes)
}

/// Read a whole file as text, mapping the error to the path. A missing file, a folder and
/// bytes that are not UTF-8 are bad input (exit 2) with a one-line reason; other failures
/// (permissions, the disk) are I/O errors.
pub fn read_text(path: impl AsRef<Path>) -> Result<String> {
    let path = path.as_ref();
    if path.is_dir() {
        return Err(Error::input(path, "file", "is a folder, not a file"));
    }
    std::fs::read_to_string(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => Error::input(path, "file", "not found"),
        std::io::ErrorKind::InvalidData => {
            Error::input(path, "file", "is not UTF-8 text (a binary file?)")
        }
        _ => Error::io(path, e),
    })
}

/// For `#[serde(skip_serializing_if = "crate::io::is_zero")]`: a field that is absent at its
/// default of zero, so reports written before it existed keep their bytes.
pub fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Lower-case hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// An exclusive lock on an output folder: an OS file lock (`flock`) on the folder itself, so
/// nothing is written for it and it is released when the process ends, however it ends. Every
/// command that writes into the folder holds it, so two runs never interleave their files.
/// Taking it also removes the `*.tmp` files a killed run left behind (no live writer can own
/// them while the lock is held). A folder created for the lock is removed again on drop if the
/// command left it empty (a failed command leaves nothing behind).
pub struct DirLock {
    _dir: File,
    path: PathBuf,
    created: bool,
    /// Stale temporary files removed when the lock was taken.
    pub removed_tmp: Vec<PathBuf>,
}

impl DirLock {
    /// Create `dir` if needed and take its lock, or fail at once with a one-line error when
    /// another process holds it.
    pub fn acquire(dir: &Path) -> Result<Self> {
        let created = !dir.exists();
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let handle = File::open(dir).map_err(|e| Error::io(dir, e))?;
        use std::os::fd::AsRawFd;
        // SAFETY: flock on a descriptor this function owns; no memory is passed.
        if unsafe { libc::flock(handle.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::WouldBlock {
                return Err(Error::input(
                    dir,
                    "--out",
                    "the folder is in use by another metafab process (it holds the folder's lock); wait for it to finish or choose another --out",
                ));
            }
            return Err(Error::io(dir, e));
        }
        let mut removed_tmp = Vec::new();
        remove_tmp(dir, 2, &mut removed_tmp);
        Ok(DirLock {
            _dir: handle,
            path: dir.to_path_buf(),
            created,
            removed_tmp,
        })
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        if self.created {
            // Fails (and is meant to) unless the folder is empty.
            let _ = std::fs::remove_dir(&self.path);
        }
    }
}

/// Remove `*.tmp` files in `dir` and its subfolders down to `depth` (best effort).
fn remove_tmp(dir: &Path, depth: usize, removed: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let Ok(t) = e.file_type() else { continue };
        if t.is_dir() && depth > 0 {
            remove_tmp(&p, depth - 1, removed);
        } else if t.is_file()
            && p.extension().is_some_and(|x| x == "tmp")
            && std::fs::remove_file(&p).is_ok()
        {
            removed.push(p);
        }
    }
}

/// sha256 of a file's contents (`None` when it cannot be read).
pub fn sha256_file(path: &Path) -> Option<String> {
    use sha2::{Digest, Sha256};
    use std::io::Read;
    let mut f = File::open(path).ok()?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf).ok()?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Some(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// The file names of a run's output folder, shared by every stage that writes or reads them.
pub mod names {
    pub const DESIGN_JSON: &str = "design.json";
    pub const METASURFACE_GDS: &str = "metasurface.gds";
    pub const APERTURE_GDS: &str = "aperture.gds";
    pub const LYP: &str = "masks.lyp";
    pub const LAYOUT_JSON: &str = "layout.json";
    pub const DRC_JSON: &str = "drc.json";
    pub const PHASE_JSON: &str = "phase_error.json";
    pub const VERIFY_MD: &str = "verify.md";
    pub const STRAY_JSON: &str = "stray_light.json";
    pub const RUN_JSON: &str = "run.json";
}

/// sha256 over a folder's files (recursively, in sorted relative-path order, each path and its
/// contents' sha256): any file added, removed, renamed or changed changes it. `None` when the
/// folder or a file in it cannot be read.
pub fn tree_sha256(dir: &Path) -> Option<String> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<(String, String)>) -> Option<()> {
        for e in std::fs::read_dir(dir).ok()? {
            let p = e.ok()?.path();
            if p.is_dir() {
                walk(root, &p, out)?;
            } else {
                let rel = p.strip_prefix(root).ok()?.to_string_lossy().into_owned();
                out.push((rel, sha256_file(&p)?));
            }
        }
        Some(())
    }
    let mut files = Vec::new();
    walk(dir, dir, &mut files)?;
    files.sort();
    let mut text = String::new();
    for (p, s) in files {
        text.push_str(&p);
        text.push('\0');
        text.push_str(&s);
        text.push('\n');
    }
    Some(sha256_hex(text.as_bytes()))
}
