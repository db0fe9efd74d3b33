//! Our own streaming GDSII reader: record framing ([`record`]), strict parsing into cells
//! ([`parse`]), GDS transforms ([`transform`]) and a bounded, parallel walk of the hierarchy
//! that visits every placed polygon through a callback without flattening ([`walk`]).
//! Malformed input is a one-line error naming the record and byte offset, never a panic;
//! nothing is allocated from an untrusted count beyond [`ReadLimits`].

pub mod framing;
pub mod parse;
pub mod transform;
pub mod walk;

pub use framing::GdsError;
pub use transform::Transform;
pub use walk::{Hierarchy, Placement, WalkLimits};

use crate::error::{Error, Result};
use std::collections::HashMap;
use std::path::Path;

/// Bounds on what a file may ask the reader to allocate.
#[derive(Debug, Clone)]
pub struct ReadLimits {
    /// Most cells in a file.
    pub max_cells: usize,
    /// Most vertices of one polygon (GDSII allows 8191 in one XY record).
    pub max_polygon_points: usize,
    /// Most vertices in the whole file.
    pub max_total_points: u64,
    /// Most SREF/AREF elements in the whole file.
    pub max_total_refs: u64,
    /// Most instances of one AREF (columns x rows).
    pub max_array_instances: u64,
}

impl Default for ReadLimits {
    fn default() -> Self {
        ReadLimits {
            max_cells: 1 << 20,
            max_polygon_points: 8191,
            max_total_points: 1 << 30,
            max_total_refs: 200_000_000,
            max_array_instances: 100_000_000,
        }
    }
}

/// STRANS with MAG and ANGLE of a reference (relative magnification and angle only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Strans {
    /// Reflect about the x axis before magnification and rotation.
    pub reflect_x: bool,
    pub mag: f64,
    /// Counter-clockwise rotation (degrees).
    pub angle_deg: f64,
}

impl Default for Strans {
    fn default() -> Self {
        Strans {
            reflect_x: false,
            mag: 1.0,
            angle_deg: 0.0,
        }
    }
}

/// The lattice of an AREF: `cols x rows` instances; the column displacement is
/// `(col_end - origin) / cols`, the row displacement `(row_end - origin) / rows`, both in the
/// parent's coordinates (GDS semantics).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Array {
    pub cols: u16,
    pub rows: u16,
    pub col_end: (i32, i32),
    pub row_end: (i32, i32),
}

/// A placement of another cell.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// Index of the referenced cell.
    pub cell: usize,
    pub strans: Strans,
    pub origin: (i32, i32),
    pub array: Option<Array>,
    /// Byte offset of the SREF/AREF record (for messages).
    pub offset: u64,
}

impl Reference {
    /// Number of instances (1 for an SREF).
    pub fn instances(&self) -> u64 {
        self.array.map_or(1, |a| a.cols as u64 * a.rows as u64)
    }
}

/// A BOUNDARY: a simple polygon, closing vertex removed.
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    pub layer: i16,
    pub datatype: i16,
    pub points: Vec<(i32, i32)>,
    /// Byte offset of the BOUNDARY record.
    pub offset: u64,
}

/// A structure.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    pub name: String,
    pub polygons: Vec<Polygon>,
    pub refs: Vec<Reference>,
    /// Elements read but not modelled (TEXT, PATH, BOX, NODE).
    pub skipped: u64,
    /// Byte offset of BGNSTR.
    pub offset: u64,
}

/// A parsed GDS file.
#[derive(Debug, Clone)]
pub struct GdsLibrary {
    pub name: String,
    /// User units per database unit (UNITS, first value).
    pub user_per_dbu: f64,
    /// Metres per database unit (UNITS, second value).
    pub metres_per_dbu: f64,
    pub cells: Vec<Cell>,
    pub by_name: HashMap<String, usize>,
}

impl GdsLibrary {
    /// Parse from bytes in memory.
    pub fn from_bytes(bytes: &[u8], limits: &ReadLimits) -> std::result::Result<Self, GdsError> {
        parse::parse(bytes, Some(bytes.len() as u64), limits)
    }

    /// Read and parse a file (streamed through a 1 MiB buffer). Errors name the file, the
    /// byte offset and the record.
    pub fn read(path: impl AsRef<Path>, limits: &ReadLimits) -> Result<Self> {
        let path = path.as_ref();
        let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let len = f.metadata().ok().map(|m| m.len());
        parse::parse(std::io::BufReader::with_capacity(1 << 20, f), len, limits)
            .map_err(|e| gds_error(path, e))
    }

    /// The database unit in nm.
    pub fn dbu_nm(&self) -> f64 {
        self.metres_per_dbu * 1e9
    }

    /// Cell by name.
    pub fn cell(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).copied()
    }
}

/// Turn a reader error into the crate's input error (file, byte offset, message).
pub fn gds_error(path: &Path, e: GdsError) -> Error {
    Error::input(path, format!("byte {}", e.offset), e.message)
}
