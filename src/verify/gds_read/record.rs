//! GDSII record framing: a 4-byte header (2-byte big-endian length including the header, 1-byte
//! record type, 1-byte data type), the table of known record types with their data types, and a
//! streaming reader that reuses one 64 KiB buffer (a record cannot be longer).

use std::io::Read;

/// GDS data type codes.
pub mod dt {
    pub const NONE: u8 = 0;
    pub const BITS: u8 = 1;
    pub const I16: u8 = 2;
    pub const I32: u8 = 3;
    pub const REAL4: u8 = 4;
    pub const REAL8: u8 = 5;
    pub const STR: u8 = 6;
}

/// Record type codes used by the parser.
pub mod rt {
    pub const HEADER: u8 = 0x00;
    pub const BGNLIB: u8 = 0x01;
    pub const LIBNAME: u8 = 0x02;
    pub const UNITS: u8 = 0x03;
    pub const ENDLIB: u8 = 0x04;
    pub const BGNSTR: u8 = 0x05;
    pub const STRNAME: u8 = 0x06;
    pub const ENDSTR: u8 = 0x07;
    pub const BOUNDARY: u8 = 0x08;
    pub const PATH: u8 = 0x09;
    pub const SREF: u8 = 0x0A;
    pub const AREF: u8 = 0x0B;
    pub const TEXT: u8 = 0x0C;
    pub const LAYER: u8 = 0x0D;
    pub const DATATYPE: u8 = 0x0E;
    pub const WIDTH: u8 = 0x0F;
    pub const XY: u8 = 0x10;
    pub const ENDEL: u8 = 0x11;
    pub const SNAME: u8 = 0x12;
    pub const COLROW: u8 = 0x13;
    pub const NODE: u8 = 0x15;
    pub const TEXTTYPE: u8 = 0x16;
    pub const PRESENTATION: u8 = 0x17;
    pub const STRING: u8 = 0x19;
    pub const STRANS: u8 = 0x1A;
    pub const MAG: u8 = 0x1B;
    pub const ANGLE: u8 = 0x1C;
    pub const PATHTYPE: u8 = 0x21;
    pub const ELFLAGS: u8 = 0x26;
    pub const NODETYPE: u8 = 0x2A;
    pub const PROPATTR: u8 = 0x2B;
    pub const PROPVALUE: u8 = 0x2C;
    pub const BOX: u8 = 0x2D;
    pub const BOXTYPE: u8 = 0x2E;
    pub const PLEX: u8 = 0x2F;
    pub const BGNEXTN: u8 = 0x30;
    pub const ENDEXTN: u8 = 0x31;
}

/// Name and expected data type of a known record type, `None` for unknown or unused types.
pub fn record_info(rtype: u8) -> Option<(&'static str, u8)> {
    use dt::*;
    Some(match rtype {
        0x00 => ("HEADER", I16),
        0x01 => ("BGNLIB", I16),
        0x02 => ("LIBNAME", STR),
        0x03 => ("UNITS", REAL8),
        0x04 => ("ENDLIB", NONE),
        0x05 => ("BGNSTR", I16),
        0x06 => ("STRNAME", STR),
        0x07 => ("ENDSTR", NONE),
        0x08 => ("BOUNDARY", NONE),
        0x09 => ("PATH", NONE),
        0x0A => ("SREF", NONE),
        0x0B => ("AREF", NONE),
        0x0C => ("TEXT", NONE),
        0x0D => ("LAYER", I16),
        0x0E => ("DATATYPE", I16),
        0x0F => ("WIDTH", I32),
        0x10 => ("XY", I32),
        0x11 => ("ENDEL", NONE),
        0x12 => ("SNAME", STR),
        0x13 => ("COLROW", I16),
        0x15 => ("NODE", NONE),
        0x16 => ("TEXTTYPE", I16),
        0x17 => ("PRESENTATION", BITS),
        0x19 => ("STRING", STR),
        0x1A => ("STRANS", BITS),
        0x1B => ("MAG", REAL8),
        0x1C => ("ANGLE", REAL8),
        0x1F => ("REFLIBS", STR),
        0x20 => ("FONTS", STR),
        0x21 => ("PATHTYPE", I16),
        0x22 => ("GENERATIONS", I16),
        0x23 => ("ATTRTABLE", STR),
        0x26 => ("ELFLAGS", BITS),
        0x2A => ("NODETYPE", I16),
        0x2B => ("PROPATTR", I16),
        0x2C => ("PROPVALUE", STR),
        0x2D => ("BOX", NONE),
        0x2E => ("BOXTYPE", I16),
        0x2F => ("PLEX", I32),
        0x30 => ("BGNEXTN", I32),
        0x31 => ("ENDEXTN", I32),
        0x36 => ("FORMAT", I16),
        0x37 => ("MASK", STR),
        0x38 => ("ENDMASKS", NONE),
        0x39 => ("LIBDIRSIZE", I16),
        0x3A => ("SRFNAME", STR),
        0x3B => ("LIBSECUR", I16),
        _ => return None,
    })
}

/// Display name of a record type (`0x2A` style for unknown ones).
pub fn record_name(rtype: u8) -> String {
    record_info(rtype)
        .map(|(n, _)| n.to_string())
        .unwrap_or_else(|| format!("record type 0x{rtype:02X}"))
}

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
            decode_real8(b)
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

/// Decode a GDS excess-64, base-16 8-byte real.
pub fn decode_real8(b: [u8; 8]) -> f64 {
    let neg = b[0] & 0x80 != 0;
    let exp = (b[0] & 0x7f) as i32 - 64;
    let mut mant = 0u64;
    for &x in &b[1..] {
        mant = (mant << 8) | x as u64;
    }
    let v = mant as f64 / 2f64.powi(56) * 16f64.powi(exp);
    if neg {
        -v
    } else {
        v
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn real8_known_values() {
        // 1e-3 and 1e-9 as written by every GDS tool.
        assert_eq!(
            decode_real8([0x3E, 0x41, 0x89, 0x37, 0x4B, 0xC6, 0xA7, 0xF0]),
            0.001
        );
        let v = decode_real8([0x39, 0x44, 0xB8, 0x2F, 0xA0, 0x9B, 0x5A, 0x54]);
        assert!((v - 1e-9).abs() < 1e-22);
        assert_eq!(decode_real8([0x41, 0x10, 0, 0, 0, 0, 0, 0]), 1.0);
        assert_eq!(decode_real8([0xC1, 0x20, 0, 0, 0, 0, 0, 0]), -2.0);
    }
}
