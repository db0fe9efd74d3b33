//! Records to cells: a strict state machine over the record stream (HEADER, BGNLIB, LIBNAME,
//! UNITS, structures, ENDLIB, then only zero padding), building cells of polygons (BOUNDARY)
//! and references (SREF, AREF with STRANS/MAG/ANGLE/COLROW). Every element's records are
//! checked: required ones present, none repeated, none foreign to the element. Counts are
//! bounded by [`ReadLimits`] before anything is allocated from them.

use super::framing::{GdsError, RecordReader};
use super::{Array, Cell, GdsLibrary, Polygon, ReadLimits, Reference, Strans};
use crate::gds::record_types::rt;
use std::collections::HashMap;
use std::io::Read;

/// A reference before its cell name is resolved.
struct RawRef {
    name: String,
    r: Reference,
}

/// Parse a whole GDS stream.
pub fn parse<R: Read>(
    src: R,
    len: Option<u64>,
    limits: &ReadLimits,
) -> Result<GdsLibrary, GdsError> {
    let mut rd = RecordReader::new(src, len);
    // Library header.
    let rec = expect_any(&mut rd, "HEADER")?;
    if rec.0 != rt::HEADER {
        return Err(GdsError::at(
            rec.1,
            "file does not start with a HEADER record (not a GDSII stream)",
        ));
    }
    let mut lib_name = String::new();
    let mut units: Option<(f64, f64)> = None;
    let mut saw_bgnlib = false;
    let mut cells: Vec<Cell> = Vec::new();
    let mut raw_refs: Vec<Vec<RawRef>> = Vec::new();
    let mut by_name: HashMap<String, usize> = HashMap::new();
    let mut total_points: u64 = 0;
    let mut total_refs: u64 = 0;
    loop {
        let off = rd.offset();
        let Some(r) = rd.next_record()? else {
            return Err(GdsError::at(off, "unexpected end of file before ENDLIB"));
        };
        match r.rtype {
            rt::BGNLIB if !saw_bgnlib => saw_bgnlib = true,
            rt::LIBNAME if saw_bgnlib => lib_name = r.string()?,
            rt::UNITS if saw_bgnlib && units.is_none() => {
                let v: Vec<f64> = r.reals().collect();
                if v.len() != 2 || !v.iter().all(|x| x.is_finite() && *x > 0.0) {
                    return Err(GdsError::at(r.offset, "UNITS: needs two positive reals"));
                }
                units = Some((v[0], v[1]));
            }
            0x1F | 0x20 | 0x22 | 0x23 | 0x36 | 0x37 | 0x38 | 0x39 | 0x3A | 0x3B
                if saw_bgnlib && units.is_none() => {}
            rt::BGNSTR if units.is_some() => {
                let off = r.offset;
                if cells.len() >= limits.max_cells {
                    return Err(GdsError::at(off, format!("BGNSTR: more than {} cells (limit)", limits.max_cells)));
                }
                let (cell, refs) = parse_cell(&mut rd, off, limits, &mut total_points, &mut total_refs)?;
                if by_name.insert(cell.name.clone(), cells.len()).is_some() {
                    return Err(GdsError::at(off, format!("BGNSTR: cell {:?} defined twice", cell.name)));
                }
                cells.push(cell);
                raw_refs.push(refs);
            }
            rt::ENDLIB if units.is_some() => {
                if !rd.rest_is_zero()? {
                    return Err(GdsError::at(rd.offset(), "data after ENDLIB (only zero padding is allowed)"));
                }
                break;
            }
            _ => {
                return Err(GdsError::at(
                    r.offset,
                    format!("{}: not allowed here (library header: HEADER BGNLIB LIBNAME UNITS, then structures, then ENDLIB)", r.name()),
                ))
            }
        }
    }
    let (user_per_dbu, metres_per_dbu) = units.expect("checked");
    // Resolve reference names.
    for (ci, refs) in raw_refs.into_iter().enumerate() {
        let mut out = Vec::with_capacity(refs.len());
        for rr in refs {
            let Some(&target) = by_name.get(&rr.name) else {
                return Err(GdsError::at(
                    rr.r.offset,
                    format!(
                        "{}: cell {:?} references missing cell {:?}",
                        if rr.r.array.is_some() { "AREF" } else { "SREF" },
                        cells[ci].name,
                        rr.name
                    ),
                ));
            };
            let mut r = rr.r;
            r.cell = target;
            out.push(r);
        }
        cells[ci].refs = out;
    }
    Ok(GdsLibrary {
        name: lib_name,
        user_per_dbu,
        metres_per_dbu,
        cells,
        by_name,
    })
}

fn expect_any<R: Read>(rd: &mut RecordReader<R>, what: &str) -> Result<(u8, u64), GdsError> {
    let off = rd.offset();
    match rd.next_record()? {
        Some(r) => Ok((r.rtype, r.offset)),
        None => Err(GdsError::at(off, format!("empty file, expected {what}"))),
    }
}

/// Parse one structure after its BGNSTR.
fn parse_cell<R: Read>(
    rd: &mut RecordReader<R>,
    bgn_off: u64,
    limits: &ReadLimits,
    total_points: &mut u64,
    total_refs: &mut u64,
) -> Result<(Cell, Vec<RawRef>), GdsError> {
    let mut cell = Cell {
        name: String::new(),
        polygons: Vec::new(),
        refs: Vec::new(),
        skipped: 0,
        offset: bgn_off,
    };
    let mut refs = Vec::new();
    let mut named = false;
    loop {
        let off = rd.offset();
        let Some(r) = rd.next_record()? else {
            return Err(GdsError::at(
                off,
                format!(
                    "unexpected end of file inside cell {:?} (missing ENDSTR)",
                    cell.name
                ),
            ));
        };
        match r.rtype {
            rt::STRNAME if !named => {
                cell.name = r.string()?;
                if cell.name.is_empty() {
                    return Err(GdsError::at(r.offset, "STRNAME: empty cell name"));
                }
                named = true;
            }
            0x34 if !named => {} // STRCLASS
            rt::ENDSTR if named => return Ok((cell, refs)),
            rt::BOUNDARY | rt::SREF | rt::AREF | rt::TEXT | rt::PATH | rt::BOX | rt::NODE
                if named =>
            {
                let kind = r.rtype;
                let el_off = r.offset;
                let el = parse_element(rd, kind, el_off, limits)?;
                match el {
                    Element::Polygon(p) => {
                        *total_points += p.points.len() as u64;
                        if *total_points > limits.max_total_points {
                            return Err(GdsError::at(
                                el_off,
                                format!(
                                    "BOUNDARY: more than {} vertices in the file (limit)",
                                    limits.max_total_points
                                ),
                            ));
                        }
                        cell.polygons.push(p);
                    }
                    Element::Ref(name, reference) => {
                        *total_refs += 1;
                        if *total_refs > limits.max_total_refs {
                            return Err(GdsError::at(
                                el_off,
                                format!(
                                    "more than {} references in the file (limit)",
                                    limits.max_total_refs
                                ),
                            ));
                        }
                        refs.push(RawRef { name, r: reference });
                    }
                    Element::Skipped => cell.skipped += 1,
                }
            }
            _ => {
                return Err(GdsError::at(
                    r.offset,
                    format!(
                        "{}: not allowed in cell {:?} (expected STRNAME, an element or ENDSTR)",
                        r.name(),
                        cell.name
                    ),
                ))
            }
        }
    }
}

enum Element {
    Polygon(Polygon),
    Ref(String, Reference),
    Skipped,
}

/// Parse the records of one element up to its ENDEL.
fn parse_element<R: Read>(
    rd: &mut RecordReader<R>,
    kind: u8,
    el_off: u64,
    limits: &ReadLimits,
) -> Result<Element, GdsError> {
    let kname = crate::gds::record_types::record_name(kind);
    let allowed: &[u8] = match kind {
        rt::BOUNDARY => &[rt::ELFLAGS, rt::PLEX, rt::LAYER, rt::DATATYPE, rt::XY],
        rt::SREF => &[
            rt::ELFLAGS,
            rt::PLEX,
            rt::SNAME,
            rt::STRANS,
            rt::MAG,
            rt::ANGLE,
            rt::XY,
        ],
        rt::AREF => &[
            rt::ELFLAGS,
            rt::PLEX,
            rt::SNAME,
            rt::STRANS,
            rt::MAG,
            rt::ANGLE,
            rt::COLROW,
            rt::XY,
        ],
        rt::TEXT => &[
            rt::ELFLAGS,
            rt::PLEX,
            rt::LAYER,
            rt::TEXTTYPE,
            rt::PRESENTATION,
            rt::PATHTYPE,
            rt::WIDTH,
            rt::STRANS,
            rt::MAG,
            rt::ANGLE,
            rt::XY,
            rt::STRING,
        ],
        rt::PATH => &[
            rt::ELFLAGS,
            rt::PLEX,
            rt::LAYER,
            rt::DATATYPE,
            rt::PATHTYPE,
            rt::WIDTH,
            rt::BGNEXTN,
            rt::ENDEXTN,
            rt::XY,
        ],
        rt::BOX => &[rt::ELFLAGS, rt::PLEX, rt::LAYER, rt::BOXTYPE, rt::XY],
        _ => &[rt::ELFLAGS, rt::PLEX, rt::LAYER, rt::NODETYPE, rt::XY],
    };
    let mut seen: u64 = 0;
    let mut layer: Option<i16> = None;
    let mut datatype: Option<i16> = None;
    let mut points: Vec<(i32, i32)> = Vec::new();
    let mut sname: Option<String> = None;
    let mut strans = Strans::default();
    let mut colrow: Option<(i16, i16)> = None;
    let mut has_xy = false;
    loop {
        let off = rd.offset();
        let Some(r) = rd.next_record()? else {
            return Err(GdsError::at(
                off,
                format!("unexpected end of file inside {kname} at offset {el_off} (missing ENDEL)"),
            ));
        };
        if r.rtype == rt::ENDEL {
            break;
        }
        if r.rtype == rt::PROPATTR || r.rtype == rt::PROPVALUE {
            continue;
        }
        if !allowed.contains(&r.rtype) {
            return Err(GdsError::at(
                r.offset,
                format!(
                    "{}: not allowed in {kname} (element at offset {el_off})",
                    r.name()
                ),
            ));
        }
        let bit = 1u64 << (r.rtype & 63);
        if seen & bit != 0 {
            return Err(GdsError::at(
                r.offset,
                format!(
                    "{}: repeated in {kname} (element at offset {el_off})",
                    r.name()
                ),
            ));
        }
        seen |= bit;
        match r.rtype {
            rt::LAYER => layer = Some(r.i16()?),
            rt::DATATYPE => datatype = Some(r.i16()?),
            rt::SNAME => sname = Some(r.string()?),
            rt::STRANS => {
                let v = r.i16()? as u16;
                if v & 0x0006 != 0 {
                    return Err(GdsError::at(
                        r.offset,
                        "STRANS: absolute magnification or angle is not supported",
                    ));
                }
                strans.reflect_x = v & 0x8000 != 0;
            }
            rt::MAG => {
                let m = r.real()?;
                if !(m > 0.0 && m <= 1e6) {
                    return Err(GdsError::at(
                        r.offset,
                        format!("MAG: {m} is out of range (allowed: > 0 and <= 1e6)"),
                    ));
                }
                strans.mag = m;
            }
            rt::ANGLE => {
                let a = r.real()?;
                if a.abs() > 1e6 {
                    return Err(GdsError::at(
                        r.offset,
                        format!("ANGLE: {a} is out of range"),
                    ));
                }
                strans.angle_deg = a;
            }
            rt::COLROW => {
                let v: Vec<i16> = r.i16s().collect();
                if v.len() != 2 {
                    return Err(GdsError::at(r.offset, "COLROW: needs 2 values"));
                }
                let (c, rw) = (v[0], v[1]);
                if c < 1 || rw < 1 {
                    return Err(GdsError::at(
                        r.offset,
                        format!("COLROW: {c} x {rw} (columns and rows must be >= 1)"),
                    ));
                }
                if c as u64 * rw as u64 > limits.max_array_instances {
                    return Err(GdsError::at(
                        r.offset,
                        format!(
                            "COLROW: {c} x {rw} = {} instances exceeds the limit {} per array",
                            c as u64 * rw as u64,
                            limits.max_array_instances
                        ),
                    ));
                }
                colrow = Some((c, rw));
            }
            rt::XY => {
                has_xy = true;
                if kind == rt::BOUNDARY {
                    let n = r.data.len() / 8;
                    if n > limits.max_polygon_points + 1 {
                        return Err(GdsError::at(
                            r.offset,
                            format!(
                                "XY: {n} points exceeds the limit {}",
                                limits.max_polygon_points
                            ),
                        ));
                    }
                    points.reserve_exact(n);
                    let mut it = r.i32s();
                    while let (Some(x), Some(y)) = (it.next(), it.next()) {
                        points.push((x, y));
                    }
                } else if kind == rt::SREF || kind == rt::AREF {
                    let mut it = r.i32s();
                    while let (Some(x), Some(y)) = (it.next(), it.next()) {
                        if points.len() >= 3 {
                            return Err(GdsError::at(
                                r.offset,
                                format!("XY: too many points for {kname}"),
                            ));
                        }
                        points.push((x, y));
                    }
                }
            }
            _ => {}
        }
    }
    let need = |ok: bool, what: &str| -> Result<(), GdsError> {
        if ok {
            Ok(())
        } else {
            Err(GdsError::at(el_off, format!("{kname}: missing {what}")))
        }
    };
    match kind {
        rt::BOUNDARY => {
            need(layer.is_some(), "LAYER")?;
            need(datatype.is_some(), "DATATYPE")?;
            need(has_xy, "XY")?;
            if points.len() < 4 {
                return Err(GdsError::at(
                    el_off,
                    format!(
                        "BOUNDARY: {} points (a closed polygon needs at least 4, first = last)",
                        points.len()
                    ),
                ));
            }
            if points.first() != points.last() {
                return Err(GdsError::at(
                    el_off,
                    "BOUNDARY: not closed (last point differs from the first)",
                ));
            }
            points.pop();
            Ok(Element::Polygon(Polygon {
                layer: layer.expect("checked"),
                datatype: datatype.expect("checked"),
                points,
                offset: el_off,
            }))
        }
        rt::SREF | rt::AREF => {
            need(sname.is_some(), "SNAME")?;
            need(has_xy, "XY")?;
            let array = if kind == rt::AREF {
                need(colrow.is_some(), "COLROW")?;
                if points.len() != 3 {
                    return Err(GdsError::at(
                        el_off,
                        format!("AREF: XY has {} points, needs 3", points.len()),
                    ));
                }
                let (cols, rows) = colrow.expect("checked");
                Some(Array {
                    cols: cols as u16,
                    rows: rows as u16,
                    col_end: points[1],
                    row_end: points[2],
                })
            } else {
                if points.len() != 1 {
                    return Err(GdsError::at(
                        el_off,
                        format!("SREF: XY has {} points, needs 1", points.len()),
                    ));
                }
                None
            };
            Ok(Element::Ref(
                sname.expect("checked"),
                Reference {
                    cell: usize::MAX,
                    strans,
                    origin: points[0],
                    array,
                    offset: el_off,
                },
            ))
        }
        _ => {
            need(has_xy, "XY")?;
            Ok(Element::Skipped)
        }
    }
}
