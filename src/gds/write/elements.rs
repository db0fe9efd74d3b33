//! GDSII record encoding into caller-owned byte buffers: each function appends one element
//! (or one library/structure record) in big-endian stream format. No I/O, no allocation beyond
//! the buffer's growth, so rows of references can be encoded in parallel and written in order.

use crate::error::{Error, Result};
use crate::gds::real8 as real;
use crate::gds::time::GdsTime;

/// The tags (record type, data type) this encoder writes, from the one record table.
mod rt {
    use crate::gds::record_types::{rt, tag};
    pub const HEADER: u16 = tag(rt::HEADER);
    pub const BGNLIB: u16 = tag(rt::BGNLIB);
    pub const LIBNAME: u16 = tag(rt::LIBNAME);
    pub const UNITS: u16 = tag(rt::UNITS);
    pub const ENDLIB: u16 = tag(rt::ENDLIB);
    pub const BGNSTR: u16 = tag(rt::BGNSTR);
    pub const STRNAME: u16 = tag(rt::STRNAME);
    pub const ENDSTR: u16 = tag(rt::ENDSTR);
    pub const BOUNDARY: u16 = tag(rt::BOUNDARY);
    pub const SREF: u16 = tag(rt::SREF);
    pub const AREF: u16 = tag(rt::AREF);
    pub const LAYER: u16 = tag(rt::LAYER);
    pub const DATATYPE: u16 = tag(rt::DATATYPE);
    pub const XY: u16 = tag(rt::XY);
    pub const ENDEL: u16 = tag(rt::ENDEL);
    pub const SNAME: u16 = tag(rt::SNAME);
    pub const COLROW: u16 = tag(rt::COLROW);
    pub const STRANS: u16 = tag(rt::STRANS);
    pub const ANGLE: u16 = tag(rt::ANGLE);
}

/// Largest number of points in one XY record (65535-byte record limit, 8 bytes a point);
/// a boundary's closing point counts.
pub const MAX_XY_POINTS: usize = 8191;

/// Placement transform of a reference: reflection about the x axis, then a counter-clockwise
/// rotation by a multiple of 90 degrees (GDSII STRANS + ANGLE order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Orient {
    pub reflect_x: bool,
    /// Rotation in quarter turns, 0..4.
    pub quarter_turns: u8,
}

impl Orient {
    /// Identity.
    pub const IDENTITY: Orient = Orient {
        reflect_x: false,
        quarter_turns: 0,
    };

    /// Apply to a point (integer exact).
    pub fn apply(&self, x: i64, y: i64) -> (i64, i64) {
        let (x, y) = if self.reflect_x { (x, -y) } else { (x, y) };
        match self.quarter_turns % 4 {
            0 => (x, y),
            1 => (-y, x),
            2 => (-x, -y),
            _ => (y, -x),
        }
    }
}

fn head(buf: &mut Vec<u8>, rtype: u16, data_len: usize) {
    let len = (data_len + 4) as u16;
    buf.extend_from_slice(&len.to_be_bytes());
    buf.extend_from_slice(&rtype.to_be_bytes());
}

fn rec_empty(buf: &mut Vec<u8>, rtype: u16) {
    head(buf, rtype, 0);
}

fn rec_i16s(buf: &mut Vec<u8>, rtype: u16, vals: &[i16]) {
    head(buf, rtype, 2 * vals.len());
    for v in vals {
        buf.extend_from_slice(&v.to_be_bytes());
    }
}

/// ASCII string record, padded with a NUL to even length.
fn rec_str(buf: &mut Vec<u8>, rtype: u16, s: &str) {
    let n = s.len() + (s.len() & 1);
    head(buf, rtype, n);
    buf.extend_from_slice(s.as_bytes());
    if s.len() & 1 == 1 {
        buf.push(0);
    }
}

fn rec_xy(buf: &mut Vec<u8>, pts: &[(i32, i32)]) {
    head(buf, rt::XY, 8 * pts.len());
    for &(x, y) in pts {
        buf.extend_from_slice(&x.to_be_bytes());
        buf.extend_from_slice(&y.to_be_bytes());
    }
}

/// Check a structure or library name: 1..=32 characters of `A-Z a-z 0-9 _ ? $ .` (GDSII's set).
pub fn check_name(name: &str) -> Result<()> {
    if name.is_empty()
        || name.len() > 32
        || !name
            .bytes()
            .all(|c| c.is_ascii_alphanumeric() || b"_?$.".contains(&c))
    {
        return Err(Error::numerical(
            "layout",
            format!("GDS name `{name}` must be 1-32 characters of A-Z a-z 0-9 _ ? $ ."),
        ));
    }
    Ok(())
}

/// HEADER (version 600), BGNLIB, LIBNAME and UNITS (user unit 1 um, database unit `dbu_nm`).
pub fn library_head(buf: &mut Vec<u8>, name: &str, dbu_nm: u32, time: GdsTime) -> Result<()> {
    check_name(name)?;
    rec_i16s(buf, rt::HEADER, &[600]);
    let t = time.fields();
    let mut both = [0i16; 12];
    both[..6].copy_from_slice(&t);
    both[6..].copy_from_slice(&t);
    rec_i16s(buf, rt::BGNLIB, &both);
    rec_str(buf, rt::LIBNAME, name);
    head(buf, rt::UNITS, 16);
    // Database unit in user units (um) and in metres.
    buf.extend_from_slice(&real::encode(dbu_nm as f64 * 1e-3)?);
    buf.extend_from_slice(&real::encode(dbu_nm as f64 * 1e-9)?);
    Ok(())
}

/// ENDLIB.
pub fn library_end(buf: &mut Vec<u8>) {
    rec_empty(buf, rt::ENDLIB);
}

/// BGNSTR and STRNAME.
pub fn struct_begin(buf: &mut Vec<u8>, name: &str, time: GdsTime) -> Result<()> {
    check_name(name)?;
    let t = time.fields();
    let mut both = [0i16; 12];
    both[..6].copy_from_slice(&t);
    both[6..].copy_from_slice(&t);
    rec_i16s(buf, rt::BGNSTR, &both);
    rec_str(buf, rt::STRNAME, name);
    Ok(())
}

/// ENDSTR.
pub fn struct_end(buf: &mut Vec<u8>) {
    rec_empty(buf, rt::ENDSTR);
}

/// A BOUNDARY on `layer`/`datatype` with the polygon `pts` (not closed: the closing point is
/// added here). At most [`MAX_XY_POINTS`] - 1 distinct points.
pub fn boundary(buf: &mut Vec<u8>, layer: i16, datatype: i16, pts: &[(i32, i32)]) -> Result<()> {
    if pts.len() < 3 || pts.len() + 1 > MAX_XY_POINTS {
        return Err(Error::numerical(
            "layout",
            format!(
                "a boundary needs 3 to {} points, got {}",
                MAX_XY_POINTS - 1,
                pts.len()
            ),
        ));
    }
    rec_empty(buf, rt::BOUNDARY);
    rec_i16s(buf, rt::LAYER, &[layer]);
    rec_i16s(buf, rt::DATATYPE, &[datatype]);
    head(buf, rt::XY, 8 * (pts.len() + 1));
    for &(x, y) in pts.iter().chain(std::iter::once(&pts[0])) {
        buf.extend_from_slice(&x.to_be_bytes());
        buf.extend_from_slice(&y.to_be_bytes());
    }
    rec_empty(buf, rt::ENDEL);
    Ok(())
}

fn strans(buf: &mut Vec<u8>, o: Orient) {
    if o == Orient::IDENTITY {
        return;
    }
    let flags: i16 = if o.reflect_x { i16::MIN } else { 0 }; // bit 0 (MSB): reflection
    head(buf, rt::STRANS, 2);
    buf.extend_from_slice(&flags.to_be_bytes());
    if o.quarter_turns % 4 != 0 {
        head(buf, rt::ANGLE, 8);
        let deg = 90.0 * (o.quarter_turns % 4) as f64;
        buf.extend_from_slice(&real::encode(deg).expect("finite angle"));
    }
}

/// An SREF of `name` at (x, y) with orientation `o`. `name` must have passed [`check_name`].
pub fn sref(buf: &mut Vec<u8>, name: &str, x: i32, y: i32, o: Orient) {
    rec_empty(buf, rt::SREF);
    rec_str(buf, rt::SNAME, name);
    strans(buf, o);
    rec_xy(buf, &[(x, y)]);
    rec_empty(buf, rt::ENDEL);
}

/// An AREF of `name`: `cols` x `rows` instances at `origin + c * col_step + r * row_step`.
/// `cols`, `rows` in 1..=32767.
pub fn aref(
    buf: &mut Vec<u8>,
    name: &str,
    origin: (i32, i32),
    cols: i16,
    col_step: (i32, i32),
    rows: i16,
    row_step: (i32, i32),
) {
    debug_assert!(cols >= 1 && rows >= 1);
    rec_empty(buf, rt::AREF);
    rec_str(buf, rt::SNAME, name);
    rec_i16s(buf, rt::COLROW, &[cols, rows]);
    let c = cols as i32;
    let r = rows as i32;
    rec_xy(
        buf,
        &[
            origin,
            (origin.0 + c * col_step.0, origin.1 + c * col_step.1),
            (origin.0 + r * row_step.0, origin.1 + r * row_step.1),
        ],
    );
    rec_empty(buf, rt::ENDEL);
}

/// Convert an i64 coordinate to the i32 of GDSII, or a numerical error.
pub fn to_i32(v: i64) -> Result<i32> {
    i32::try_from(v).map_err(|_| {
        Error::numerical(
            "layout",
            format!("coordinate {v} dbu does not fit GDSII's 32-bit integers"),
        )
    })
}

/// Convert a polygon to i32 points.
pub fn pts_i32(pts: &[(i64, i64)]) -> Result<Vec<(i32, i32)>> {
    pts.iter()
        .map(|&(x, y)| Ok((to_i32(x)?, to_i32(y)?)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orient_group() {
        // The eight orientations map (3, 1) to the eight distinct images.
        let mut seen = std::collections::BTreeSet::new();
        for reflect_x in [false, true] {
            for q in 0..4 {
                let o = Orient {
                    reflect_x,
                    quarter_turns: q,
                };
                seen.insert(o.apply(3, 1));
            }
        }
        assert_eq!(seen.len(), 8);
    }

    #[test]
    fn sref_bytes() {
        let mut b = Vec::new();
        sref(&mut b, "P0", 5, -1, Orient::IDENTITY);
        assert_eq!(b.len(), 4 + 6 + 12 + 4);
        assert_eq!(&b[4..10], &[0, 6, 0x12, 0x06, b'P', b'0']);
        let mut b = Vec::new();
        sref(
            &mut b,
            "ODD",
            0,
            0,
            Orient {
                reflect_x: true,
                quarter_turns: 1,
            },
        );
        // SREF 4, SNAME 4+4, STRANS 6, ANGLE 12, XY 12, ENDEL 4.
        assert_eq!(b.len(), 4 + 8 + 6 + 12 + 12 + 4);
    }
}
