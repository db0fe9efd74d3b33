//! NumPy `.npy` (format version 1.0) for little-endian f64 arrays in C order: magic, version,
//! header length, a Python-dict header padded with spaces to a multiple of 64 bytes, data.
//! A shared room: backsim writes its PSFs and landing maps with it, render reads them back.

use crate::error::{Error, Result};
use std::path::Path;

/// The bytes of an `.npy` file holding `data` with C-order `shape`.
pub fn npy_bytes(shape: &[usize], data: &[f64]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_txt = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape_txt}, }}");
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - total % 64) % 64));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + 8 * data.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Write an `.npy` file atomically.
pub fn write_npy(path: impl AsRef<Path>, shape: &[usize], data: &[f64]) -> Result<()> {
    crate::io::write_atomic(path, &npy_bytes(shape, data))
}

/// Read an `.npy` file of little-endian f64 in C order (as [`write_npy`] writes it): its shape
/// and data. Any other dtype, Fortran order, a shape whose product is not the data length, or a
/// file over `max_bytes` is a one-line error naming the file.
pub fn read_npy(path: impl AsRef<Path>, max_bytes: u64) -> Result<(Vec<usize>, Vec<f64>)> {
    let path = path.as_ref();
    let bad = |m: String| Error::input(path, "npy", m);
    let len = std::fs::metadata(path)
        .map_err(|e| Error::io(path, e))?
        .len();
    if len > max_bytes {
        return Err(bad(format!("{len} bytes is over the limit of {max_bytes}")));
    }
    let b = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if b.len() < 10 || &b[..6] != b"\x93NUMPY" || b[6] != 1 {
        return Err(bad("not an .npy file of format version 1.0".into()));
    }
    let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
    let header = b
        .get(10..10 + hl)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or_else(|| bad("header runs past the end of the file or is not text".into()))?;
    if !header.contains("'descr': '<f8'") || !header.contains("'fortran_order': False") {
        return Err(bad(format!(
            "header {:?}: allowed: descr '<f8', fortran_order False",
            header.trim()
        )));
    }
    let shape_txt = header
        .split("'shape': (")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| bad("header has no shape".into()))?;
    let shape: Vec<usize> = shape_txt
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| bad(format!("shape ({shape_txt}) is not a list of sizes")))?;
    let data = &b[10 + hl..];
    let n = shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
    if n.and_then(|n| n.checked_mul(8)) != Some(data.len()) {
        return Err(bad(format!(
            "shape ({shape_txt}) needs {} data bytes, the file has {}",
            n.map_or("too many".to_string(), |n| (8 * n).to_string()),
            data.len()
        )));
    }
    let v = data
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect();
    Ok((shape, v))
}
