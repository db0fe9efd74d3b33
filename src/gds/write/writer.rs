//! The streaming GDS writer: appends encoded buffers to an [`AtomicFile`] in order, hashing
//! (SHA-256) and counting the bytes as they pass, so a mask of tens of millions of references
//! is never held in memory and its checksum costs no second read.

use crate::error::Result;
use crate::io::AtomicFile;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// A GDS file being streamed (to `<path>.tmp` until [`GdsStream::finish`] + commit).
pub struct GdsStream {
    file: AtomicFile,
    hasher: Sha256,
    bytes: u64,
}

/// What was written.
#[derive(Debug, Clone)]
pub struct Written {
    pub path: PathBuf,
    pub bytes: u64,
    pub sha256: String,
}

impl GdsStream {
    /// Start the temporary file for `path`.
    pub fn create(path: impl AsRef<Path>) -> Result<Self> {
        Ok(GdsStream {
            file: AtomicFile::create(path)?,
            hasher: Sha256::new(),
            bytes: 0,
        })
    }

    /// Append `buf` and clear it (the caller keeps the allocation).
    pub fn write(&mut self, buf: &mut Vec<u8>) -> Result<()> {
        self.hasher.update(&buf[..]);
        self.bytes += buf.len() as u64;
        self.file.write_all(buf)?;
        buf.clear();
        Ok(())
    }

    /// Bytes written so far.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Finish hashing; the file is committed (renamed into place) by [`Pending::commit`], so
    /// several outputs can be committed together once all of them are complete.
    pub fn finish(self) -> Pending {
        let digest = self.hasher.finalize();
        let sha256 = digest.iter().map(|b| format!("{b:02x}")).collect();
        Pending {
            written: Written {
                path: self.file.path().to_path_buf(),
                bytes: self.bytes,
                sha256,
            },
            file: self.file,
        }
    }
}

/// A complete file waiting to be renamed into place.
pub struct Pending {
    pub written: Written,
    file: AtomicFile,
}

impl Pending {
    /// Flush, sync and rename into place.
    pub fn commit(self) -> Result<Written> {
        self.file.commit()?;
        Ok(self.written)
    }
}
