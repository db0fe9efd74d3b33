//! Design-rule checks from the GDS as written: the rule families (one file each), the site
//! grid they share, and the report `drc.json`. Errors fail the check; warnings are kept apart.

pub mod aperture;
pub mod findings;
pub mod keepout;
pub mod marks;
pub mod occupancy;
pub mod posts;
pub mod rules;
pub mod spacing;
pub mod vernier;

pub use findings::{Findings, Severity, Violation};

use serde::Serialize;

/// One rule's entry in `drc.json`.
#[derive(Debug, Clone, Serialize)]
pub struct RuleEntry {
    pub rule: &'static str,
    pub severity: Severity,
    pub definition: &'static str,
    /// Exact count of violations.
    pub count: u64,
    /// The first `max_examples` of them (deterministic order); `examples_capped` when there
    /// were more.
    pub examples: Vec<Violation>,
    pub examples_capped: bool,
}

/// Per post cell: drawn polygon against the library's circle.
#[derive(Debug, Clone, Serialize)]
pub struct ShapeEntry {
    pub cell: String,
    pub vertices: usize,
    /// Posts using it (lattice and irregular).
    pub instances: u64,
    /// Area-equivalent diameter (nm).
    pub diameter_nm: f64,
    /// Matched library post, if any.
    pub library_post: Option<usize>,
    /// Library (target) diameter (nm).
    pub library_diameter_nm: Option<f64>,
    /// The mask bias the rules add to that target (nm; absent when zero): the post should be
    /// drawn `library_diameter_nm + bias_nm` wide, and its errors below are measured from that.
    #[serde(skip_serializing_if = "crate::io::is_zero")]
    pub bias_nm: f64,
    /// Drawn area minus the drawn circle's area (target plus bias), relative.
    pub area_error_rel: Option<f64>,
    /// Polygon part: ideal regular n-gon with the drawn mean vertex radius minus the circle.
    pub polygon_area_error_rel: Option<f64>,
    /// Snapping part: drawn area minus that ideal n-gon.
    pub snapping_area_error_rel: Option<f64>,
    /// Diameter error (nm) and its phase consequence through dphase/dd (rad).
    pub diameter_error_nm: Option<f64>,
    pub phase_error_rad: Option<f64>,
    /// Projection-metric width (nm); `None` for polygons of more than
    /// `geometry::MAX_WIDTH_VERTICES` vertices (not measured: no post has that many).
    pub width_nm: Option<f64>,
    /// Why it matches no library post.
    pub no_match: Option<String>,
}

/// `drc.json`.
#[derive(Debug, Clone, Serialize)]
pub struct DrcReport {
    /// The PDK folder and library the masks were checked against.
    pub pdk: crate::pdk::PdkRecord,
    pub posts_checked: u64,
    /// Errors (fail the check).
    pub violations: Vec<RuleEntry>,
    /// Warnings (reported only).
    pub warnings: Vec<RuleEntry>,
    /// Examples kept per rule (counts are exact).
    pub max_examples_per_rule: usize,
    pub pass: bool,
    pub neighbour_search: String,
    /// Post pairs measured exactly by the gap rule (not cleared by the bound).
    pub exact_pair_checks: u64,
    /// Site offsets checked per lattice post.
    pub neighbour_offsets: Vec<(i64, i64)>,
    pub aperture: Option<aperture::ApertureFit>,
    pub marks: marks::MarkReport,
    /// The overlay verniers found on both faces and matched (absent when the rules draw none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verniers: Option<vernier::VernierReport>,
    pub shapes: Vec<ShapeEntry>,
    /// Rules and limits used.
    pub limits: serde_json::Value,
}

/// Split findings into error and warning entries (every catalogue rule listed, zero or not).
pub fn entries(f: &Findings) -> (Vec<RuleEntry>, Vec<RuleEntry>) {
    let (mut e, mut w) = (Vec::new(), Vec::new());
    for r in rules::RULES {
        let t = f.by_rule.get(r.name);
        let count = t.map_or(0, |t| t.count);
        let examples: Vec<Violation> = t.map(|t| t.examples.clone()).unwrap_or_default();
        let entry = RuleEntry {
            rule: r.name,
            severity: r.severity,
            definition: r.definition,
            count,
            examples_capped: count > examples.len() as u64,
            examples,
        };
        match r.severity {
            Severity::Error => e.push(entry),
            Severity::Warning => w.push(entry),
        }
    }
    (e, w)
}
