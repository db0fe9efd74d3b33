//! `layout.json`: what the layout stage wrote and how accurate it is (post counts per cell,
//! polygon diameter errors, hierarchy, mark positions per face, aperture polygon accuracy,
//! files with sizes and SHA-256, wall time).

use super::aperture::Film;
use super::metasurface::MetasurfaceStats;
use serde::Serialize;

/// One written file.
#[derive(Debug, Clone, Serialize)]
pub struct FileEntry {
    pub path: String,
    pub bytes: u64,
    pub sha256: String,
}

/// One post cell.
#[derive(Debug, Clone, Serialize)]
pub struct PostCellReport {
    pub cell: String,
    /// The library's (target) diameter.
    pub diameter_um: f64,
    /// Mask bias (nm): the cell draws `diameter_um` + this (absent when zero).
    #[serde(skip_serializing_if = "crate::io::is_zero")]
    pub bias_nm: f64,
    pub vertices: usize,
    pub equivalent_diameter_nm: f64,
    /// Equivalent minus drawn diameter (nm).
    pub diameter_error_nm: f64,
    pub area_rel_error: f64,
    pub posts: u64,
}

/// Lookup summary.
#[derive(Debug, Clone, Serialize)]
pub struct LookupReport {
    pub rule: String,
    pub definition: String,
    pub target_amplitude: f64,
    pub table_bins: usize,
    pub ambiguous_bins: usize,
    /// `normal` or `local_incidence.mean_deg` (with its step).
    pub angle_source: String,
    pub wavelength_um: f64,
}

/// Lattice summary.
#[derive(Debug, Clone, Serialize)]
pub struct LatticeReport {
    pub pitch_dbu: i64,
    pub radius_dbu: i64,
    pub inclusion_rule: String,
    pub phase_centre_um: [f64; 2],
}

/// Marks per face, in each file's own coordinates (dbu).
#[derive(Debug, Clone, Serialize)]
pub struct MarksReport {
    pub design: String,
    pub metasurface_face_dbu: Vec<(i64, i64)>,
    pub aperture_face_dbu: Vec<(i64, i64)>,
    pub flag_mark_index: usize,
    pub half_frame_dbu: i64,
    pub half_cross_dbu: i64,
    pub half_keepout_dbu: i64,
}

/// Aperture summary.
#[derive(Debug, Clone, Serialize)]
pub struct ApertureReport {
    pub representation: String,
    pub mirror: String,
    pub diameter_um: f64,
    #[serde(flatten)]
    pub film: Film,
}

/// The whole `layout.json`.
#[derive(Debug, Clone, Serialize)]
pub struct LayoutReport {
    pub name: String,
    pub version: String,
    /// The PDK folder and library the masks were made with.
    pub pdk: crate::pdk::PdkRecord,
    pub timestamp: String,
    pub dbu_nm: u32,
    pub die_dbu: [i64; 2],
    pub hierarchy: String,
    pub posts: u64,
    pub posts_by_cell: Vec<u64>,
    pub srefs: u64,
    pub arefs: u64,
    pub post_cells: Vec<PostCellReport>,
    pub diameter_error_bound_nm: f64,
    pub lookup: LookupReport,
    pub lattice: LatticeReport,
    pub marks: MarksReport,
    pub aperture: ApertureReport,
    pub top_cells: [String; 2],
    /// GDS layer and datatype by role.
    pub layers: std::collections::BTreeMap<String, (i16, i16)>,
    pub files: Vec<FileEntry>,
    pub seconds: f64,
    #[serde(skip)]
    pub stats: Option<MetasurfaceStats>,
}
