//! The rule catalogue: name, severity and the definition printed in the report.

use super::findings::Severity;

/// A rule of the catalogue.
pub struct RuleDef {
    pub name: &'static str,
    pub severity: Severity,
    pub definition: &'static str,
}

/// Every rule the verifier checks.
pub const RULES: &[RuleDef] = &[
    RuleDef { name: "min_feature", severity: Severity::Error, definition: "post diameter from polygon area, d = 2 sqrt(A / pi), below rules.min_feature_um" },
    RuleDef { name: "min_width", severity: Severity::Error, definition: "polygon width (projection metric: facing edges, distance where their projections overlap) below rules.min_feature_um" },
    RuleDef { name: "max_aspect_ratio", severity: Severity::Error, definition: "post height / area-equivalent diameter above rules.max_aspect_ratio" },
    RuleDef { name: "min_gap", severity: Severity::Error, definition: "Euclidean boundary-to-boundary distance between two posts in [0, rules.min_gap_um)" },
    RuleDef { name: "overlap", severity: Severity::Error, definition: "two post polygons intersect or one contains the other" },
    RuleDef { name: "off_grid", severity: Severity::Error, definition: "a vertex after all transforms is not an integer database unit (largest offset reported)" },
    RuleDef { name: "outside_disc", severity: Severity::Error, definition: "post centroid farther from the lens axis than the metasurface radius" },
    RuleDef { name: "in_keepout", severity: Severity::Error, definition: "post polygon touches or enters a mark keep-out polygon (layer keepout)" },
    RuleDef { name: "no_library_match", severity: Severity::Error, definition: "shape matches no library post: not a convex post_vertices-gon, or area-equivalent diameter farther than library_match_tol_nm from every library diameter" },
    RuleDef { name: "missing_post", severity: Severity::Error, definition: "lattice site inside the metasurface disc ((i p)^2 + (j p)^2 <= R^2) holds no post" },
    RuleDef { name: "extra_post", severity: Severity::Error, definition: "a lattice site holds more than one post" },
    RuleDef { name: "off_lattice", severity: Severity::Error, definition: "post centroid farther than lattice_tol_nm from the nearest lattice site (shift reported)" },
    RuleDef { name: "aperture_diameter", severity: Severity::Error, definition: "clear-disc diameter (least-squares circle through the film edge seen from the axis) differs from aperture.diameter_um by more than the tolerance" },
    RuleDef { name: "aperture_centre", severity: Severity::Error, definition: "clear-disc centre, mirrored back to the metasurface frame, off the lens axis by more than the tolerance" },
    RuleDef { name: "aperture_shape", severity: Severity::Error, definition: "clear-disc edge deviates from its fitted circle by more than the diameter tolerance, or no clear region at the axis" },
    RuleDef { name: "mark_unmatched", severity: Severity::Error, definition: "an alignment mark on one face has no mark on the other face within mark_tol_um after mirroring (x -> -x)" },
    RuleDef { name: "vernier_unmatched", severity: Severity::Error, definition: "a vernier (a row of marks-layer bars of the rules' vernier width and length around one 1.5 x longer centre bar) on one face has no vernier of the same orientation on the other face's same line after mirroring" },
    RuleDef { name: "vernier_pitch", severity: Severity::Error, definition: "a vernier pair's bar count differs from marks.vernier_bars, its metasurface pitch from marks.vernier_pitch_um, its pitch difference (the resolution) from marks.vernier_step_um, or a bar sits off its pitch, by more than min(mark_tol_um, step / 4)" },
    RuleDef { name: "vernier_offset", severity: Severity::Error, definition: "the centre bars of a vernier pair are more than mark_tol_um apart along its axis (the overlay the masks read as drawn)" },
    RuleDef { name: "unknown_layer", severity: Severity::Warning, definition: "polygon on a layer/datatype not in the PDK layer map" },
    RuleDef { name: "unsupported_element", severity: Severity::Warning, definition: "TEXT, PATH, BOX or NODE element (read but not checked)" },
    RuleDef { name: "gap_not_checked", severity: Severity::Warning, definition: "an off-lattice posts-layer polygon left out of the gap rule: one reaching farther than 64 lattice pitches from its centroid (no post; it is also a no_library_match error), or any past max_irregular_pairs exact distances among off-lattice posts (their min_gap and overlap counts are then lower bounds)" },
    RuleDef { name: "others_overflow", severity: Severity::Error, definition: "more non-post polygons (marks, keep-outs, other layers) than max_other_polygons / max_other_vertices: the excess was counted, not checked, so the mask cannot pass" },
    RuleDef { name: "irregular_overflow", severity: Severity::Warning, definition: "more off-lattice posts than max_irregular: the excess was counted, not checked for gaps" },
];

/// Look a rule up by name.
pub fn rule(name: &str) -> &'static RuleDef {
    RULES
        .iter()
        .find(|r| r.name == name)
        .expect("rule in catalogue")
}
