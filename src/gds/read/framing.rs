//! GDSII record framing: a 4-byte header (2-byte big-endian length including the header, 1-byte
//! record type, 1-byte data type) and a streaming reader that reuses one 64 KiB buffer (a record
//! cannot be longer). The record types themselves are [`crate::gds::record_types`].

use crate::gds::record_types::{dt, record_info, record_name};
use std::io::Read;

/// A framing or content error at a byte offset (converted to the crate error by the caller).
#[derive(Debug, Clone, PartialEq)]
pub struct GdsError {
    /// Byte offset of the record's header.
    pub offset: u64,
    pub message: String,
}

impl GdsError {
    pub fn at(offset: u64, message: impl Into<String>) -> Self {
        GdsError {
            offset,
            message: message.into(),
        }
    }
}

/// One record, borrowed from the reader's buffer.
#[derive(Debug)]
pub struct Record<'a> {
    pub offset: u64,
    pub rtype: u8,
    pub dtype: u8,
    pub data: &'a [u8],
}

impl Record<'_> {
    /// The record's name for messages.
    pub fn name(&self) -> String {
        record_name(self.rtype)
    }

    fn err(&self, msg: impl std::fmt::Display) -> GdsError {
        GdsError::at(self.offset, format!("{}: {msg}", self.name()))
    }

    /// The data as big-endian i16 values.
    pub fn i16s(&self) -> impl Iterator<Item = i16> + '_ {
        self.data
            .chunks_exact(2)
            .map(|c| i16::from_be_bytes([c[0], c[1]]))
    }

    /// Exactly one i16.
    pub fn i16(&self) -> Result<i16, GdsError> {
        if self.data.len() != 2 {
            return Err(self.err(format!("expected 1 value, found {} bytes", self.data.len())));
        }
        Ok(i16::from_be_bytes([self.data[0], self.data[1]]))
    }

    /// The data as big-endian i32 values.
    pub fn i32s(&self) -> impl Iterator<Item = i32> + '_ {
        self.data
            .chunks_exact(4)
            .map(|c| i32::from_be_bytes([c[0], c[1], c[2], c[3]]))
    }

    /// The data as GDS 8-byte reals.
    pub fn reals(&self) -> impl Iterator<Item = f64> + '_ {
        self.data.chunks_exact(8).map(|c| {
            let mut b = [0u8; 8];
            b.copy_from_slice(c);
            crate::gds::real8::decode(b)
        })
    }

    /// Exactly one real.
    pub fn real(&self) -> Result<f64, GdsError> {
        if self.data.len() != 8 {
            return Err(self.err(format!("expected 1 real, found {} bytes", self.data.len())));
        }
        let v = self.reals().next().expect("one");
        if !v.is_finite() {
            return Err(self.err("value is not finite"));
        }
        Ok(v)
    }

    /// The data as a string (trailing NULs removed); non-ASCII bytes are an error.
    pub fn string(&self) -> Result<String, GdsError> {
        let end = self.data.iter().rposition(|&b| b != 0).map_or(0, |p| p + 1);
        let s = &self.data[..end];
        if s.iter().any(|&b| !(0x20..0x7f).contains(&b)) {
            return Err(self.err("string has non-printable or non-ASCII bytes"));
        }
        Ok(String::from_utf8(s.to_vec()).expect("ascii"))
    }
}

/// Streaming record reader over any byte source, validating framing as it goes.
pub struct RecordReader<R: Read> {
    src: R,
    buf: Vec<u8>,
    offset: u64,
    /// Total length of the source when known (for "record runs past the end" messages).
    len: Option<u64>,
}

impl<R: Read> RecordReader<R> {
    pub fn new(src: R, len: Option<u64>) -> Self {
        RecordReader {
            src,
            buf: vec![0u8; 65536],
            offset: 0,
            len,
        }
    }

    /// Byte offset of the next record.
    pub fn offset(&self) -> u64 {
        self.offset
    }

    /// Read up to `n` bytes into the buffer; returns how many were read before end of input.
    fn fill(&mut self, n: usize) -> Result<usize, GdsError> {
        let mut got = 0;
        while got < n {
            match self.src.read(&mut self.buf[got..n]) {
                Ok(0) => break,
                Ok(k) => got += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(GdsError::at(self.offset, format!("read failed: {e}"))),
            }
        }
        Ok(got)
    }

    /// The next record, `None` at a clean end of input. Checks the length (>= 4, even, fits
    /// the input), the record type (known) and the data type (the one the type requires, and a
    /// whole number of values).
    pub fn next_record(&mut self) -> Result<Option<Record<'_>>, GdsError> {
        let off = self.offset;
        let got = self.fill(4)?;
        if got == 0 {
            return Ok(None);
        }
        if got < 4 {
            return Err(GdsError::at(
                off,
                format!("truncated record header ({got} of 4 bytes)"),
            ));
        }
        let len = u16::from_be_bytes([self.buf[0], self.buf[1]]) as usize;
        let (rtype, dtype) = (self.buf[2], self.buf[3]);
        let Some((name, want)) = record_info(rtype) else {
            return Err(GdsError::at(
                off,
                format!("unknown record type 0x{rtype:02X} (data type {dtype}, length {len})"),
            ));
        };
        if len < 4 || len % 2 != 0 {
            return Err(GdsError::at(
                off,
                format!("{name}: invalid record length {len} (must be even and >= 4)"),
            ));
        }
        if dtype != want {
            return Err(GdsError::at(
                off,
                format!("{name}: data type {dtype}, expected {want}"),
            ));
        }
        let body = len - 4;
        let unit = match dtype {
            dt::NONE => 0,
            dt::BITS | dt::I16 | dt::STR => 2,
            dt::I32 | dt::REAL4 => 4,
            _ => 8,
        };
        if (unit == 0 && body != 0) || (unit != 0 && body % unit != 0) {
            return Err(GdsError::at(
                off,
                format!("{name}: record length {len} is not a whole number of values"),
            ));
        }
        let got = self.fill(body)?;
        if got < body {
            let end = self
                .len
                .map(|l| format!(" (file is {l} bytes)"))
                .unwrap_or_default();
            return Err(GdsError::at(
                off,
                format!(
                    "{name}: truncated, record claims {len} bytes but only {} remain{end}",
                    got + 4
                ),
            ));
        }
        self.offset += len as u64;
        Ok(Some(Record {
            offset: off,
            rtype,
            dtype,
            data: &self.buf[..body],
        }))
    }

    /// After ENDLIB: true if the rest of the input is zero bytes only (padding).
    pub fn rest_is_zero(&mut self) -> Result<bool, GdsError> {
        loop {
            let n = self.fill(65536)?;
            if n == 0 {
                return Ok(true);
            }
            if self.buf[..n].iter().any(|&b| b != 0) {
                return Ok(false);
            }
            self.offset += n as u64;
        }
    }
}
