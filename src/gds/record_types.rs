//! The GDSII record types: one table of every record type's code, name and data type, used by
//! the reader (to check each record's data type) and the writer (to tag each record).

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

/// Record type codes (high byte of a record's tag).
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
pub const fn record_info(rtype: u8) -> Option<(&'static str, u8)> {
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
    match record_info(rtype) {
        Some((n, _)) => n.to_string(),
        None => format!("record type 0x{rtype:02X}"),
    }
}

/// The 16-bit tag (record type, data type) the writer puts after a record's length.
/// Panics at compile time when used in a `const` for a type missing from the table.
pub const fn tag(rtype: u8) -> u16 {
    match record_info(rtype) {
        Some((_, dtype)) => ((rtype as u16) << 8) | dtype as u16,
        None => panic!("record type missing from the table"),
    }
}
