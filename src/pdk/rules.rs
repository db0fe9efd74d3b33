//! The hand-written PDK rules `pdk/rules.toml`: database unit, design rules, polygon vertex
//! count, layer map and mask polarity. Strictly parsed like recipes.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Version of the rules file format.
pub const RULES_SCHEMA_VERSION: u32 = 1;

/// Design rules of the process (um).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignRules {
    /// Smallest post diameter the process resolves.
    pub min_feature_um: f64,
    /// Smallest gap between neighbouring posts.
    pub min_gap_um: f64,
    /// Largest height / diameter ratio the etch holds.
    pub max_aspect_ratio: f64,
}

/// The unit cell's layer stack (um).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StackRules {
    /// SiO2 cover above the posts' tops (the posts are embedded in it; the cover's top is
    /// `post_height + cover_above_posts` above the substrate).
    pub cover_above_posts_um: f64,
    /// Why this value (free text: the source or the chart it was chosen from).
    pub source: String,
}

/// The mask bias (`[bias]`): what the layout draws for a post the library tabulates at a
/// target diameter, `drawn = target + bias(target)`, so that the process (EBL exposure and
/// etch, which widen or narrow a feature by an amount that depends on its size) leaves the
/// target. `bias(d)` is piecewise linear in `target_nm`, constant beyond its ends. Absent: no
/// bias (drawn = target).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BiasRules {
    /// Target (fabricated) diameters (nm), strictly increasing.
    pub target_nm: Vec<f64>,
    /// Drawn minus target diameter at each `target_nm` (nm).
    pub bias_nm: Vec<f64>,
    /// Where the table comes from (a process calibration, or "assumption: ...").
    pub source: String,
}

/// Largest mask bias allowed (nm): beyond this a post is another post, not a corrected one.
pub const MAX_BIAS_NM: f64 = 50.0;

impl BiasRules {
    /// `bias(target_nm)` (nm): linear between the table's points, constant beyond its ends.
    pub fn at(&self, target_nm: f64) -> f64 {
        let (t, b) = (&self.target_nm, &self.bias_nm);
        let n = t.len();
        if target_nm <= t[0] {
            return b[0];
        }
        if target_nm >= t[n - 1] {
            return b[n - 1];
        }
        let i = t.partition_point(|&x| x <= target_nm) - 1;
        let f = (target_nm - t[i]) / (t[i + 1] - t[i]);
        b[i] + f * (b[i + 1] - b[i])
    }

    fn check(&self, path: &Path) -> Result<()> {
        let (t, b) = (&self.target_nm, &self.bias_nm);
        if t.is_empty() || t.len() != b.len() {
            return Err(Error::input(
                path,
                "bias",
                format!(
                    "target_nm has {} entries and bias_nm {} (allowed: the same number, at least 1)",
                    t.len(),
                    b.len()
                ),
            ));
        }
        for (k, w) in t.windows(2).enumerate() {
            // NaNs are caught below; here only the order.
            if w[1] <= w[0] {
                return Err(Error::input(
                    path,
                    format!("bias.target_nm[{}]", k + 1),
                    format!("{} after {} (allowed: strictly increasing)", w[1], w[0]),
                ));
            }
        }
        for (k, &v) in t.iter().enumerate() {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::input(
                    path,
                    format!("bias.target_nm[{k}]"),
                    format!("{v} (allowed: a finite diameter > 0 nm)"),
                ));
            }
        }
        for (k, &v) in b.iter().enumerate() {
            if !(v.is_finite() && v.abs() <= MAX_BIAS_NM) {
                return Err(Error::input(
                    path,
                    format!("bias.bias_nm[{k}]"),
                    format!("{v} (allowed: finite, -{MAX_BIAS_NM} to {MAX_BIAS_NM} nm)"),
                ));
            }
        }
        Ok(())
    }
}

/// The angle weighting of the post selection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SelectionRules {
    /// Incidence angles in the substrate (deg), each one of the library's table angles.
    pub incidence_deg: Vec<f64>,
    /// Weight of each (the fraction of the lens's area that sees it).
    pub weight: Vec<f64>,
    /// Where the weights come from.
    pub source: String,
}

impl SelectionRules {
    /// The weights carried onto the table angles (each listed angle's weight split linearly
    /// between the two table angles around it; beyond the table, onto its last angle), or a
    /// message saying what is wrong.
    pub fn weights_on(&self, angles_deg: &[f64]) -> std::result::Result<Vec<f64>, String> {
        if self.incidence_deg.len() != self.weight.len() || self.weight.is_empty() {
            return Err(format!(
                "{} angles but {} weights (allowed: equal lengths, at least one)",
                self.incidence_deg.len(),
                self.weight.len()
            ));
        }
        let mut w = vec![0.0; angles_deg.len()];
        for (&a, &x) in self.incidence_deg.iter().zip(&self.weight) {
            if !(x.is_finite() && x >= 0.0 && a.is_finite() && (0.0..90.0).contains(&a)) {
                return Err(format!(
                    "weight {x} at {a} deg (allowed: weight finite >= 0, angle 0 to below 90 deg)"
                ));
            }
            let last = angles_deg.len() - 1;
            if a >= angles_deg[last] {
                w[last] += x;
                continue;
            }
            let i = angles_deg.partition_point(|&t| t <= a).saturating_sub(1);
            let f = (a - angles_deg[i]) / (angles_deg[i + 1] - angles_deg[i]);
            w[i] += x * (1.0 - f);
            w[i + 1] += x * f;
        }
        if w.iter().sum::<f64>() <= 0.0 {
            return Err("all weights are 0".into());
        }
        Ok(w)
    }
}

/// Alignment-mark design (um), used on both faces (box-in-box: a cross on the metasurface face
/// that sits inside a square frame on the aperture face when the faces are aligned).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MarkRules {
    /// Outer side of the square frame on the aperture face (also the mark's core box).
    pub frame_um: f64,
    /// Width of the frame's bars.
    pub frame_width_um: f64,
    /// Tip-to-tip length of the cross on the metasurface face (fits inside the frame opening).
    pub cross_um: f64,
    /// Width of the cross's arms.
    pub cross_width_um: f64,
    /// Orientation flag: a right triangle of this leg length beside the first mark only, so a
    /// flipped or rotated wafer is recognisable.
    pub flag_um: f64,
    /// Keep-out margin around each mark (drawn on the keep-out layer); also the least
    /// clearance between a keep-out and the metasurface disc.
    pub keepout_um: f64,
    /// Verniers for reading the overlay after exposure, two beside every mark in the dicing
    /// street (one reading x, one y): `vernier_bars` bars (odd) at `vernier_pitch_um` on the
    /// metasurface face and at `vernier_pitch_um + vernier_step_um` on the aperture face. Bar k
    /// of the two faces coincides when the faces are offset by k step, so the step is the
    /// resolution and (bars - 1) / 2 steps either way the range. 0 bars: no verniers.
    pub vernier_bars: usize,
    pub vernier_pitch_um: f64,
    pub vernier_step_um: f64,
    /// Bar width and length (um); the centre bar (k = 0) is 1.5 times as long, on both faces.
    pub vernier_bar_um: [f64; 2],
    /// Gap between a mark's keep-out and its verniers (um).
    pub vernier_gap_um: f64,
}

impl Default for MarkRules {
    fn default() -> Self {
        MarkRules {
            frame_um: 120.0,
            frame_width_um: 10.0,
            cross_um: 80.0,
            cross_width_um: 10.0,
            flag_um: 30.0,
            keepout_um: 50.0,
            vernier_bars: 0,
            vernier_pitch_um: 8.0,
            vernier_step_um: 0.25,
            vernier_bar_um: [2.0, 20.0],
            vernier_gap_um: 30.0,
        }
    }
}

/// A GDS layer and datatype with a human name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerSpec {
    pub layer: i16,
    pub datatype: i16,
    pub name: String,
    /// Whether the EBL tool exposes this layer (labels and outlines are not exposed).
    pub exposed: bool,
}

/// The rules file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rules {
    pub schema_version: u32,
    /// Library used when none is named (`library_<name>.json`).
    pub default_library: String,
    /// Database unit in nm (integer: coordinates are computed in integer dbu directly).
    pub dbu_nm: u32,
    /// Vertices of the polygon that stands for a circular post.
    pub post_vertices: u32,
    pub rules: DesignRules,
    /// The layer stack of the unit cell (`[stack]`); required by `metafab pdk build`, which
    /// records it in the library it writes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stack: Option<StackRules>,
    /// How `metafab pdk build` weighs incidence angles when it chooses the posts
    /// (`[selection]`); absent: normal incidence only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub selection: Option<SelectionRules>,
    /// Layer map by role (`posts`, `aperture`, `marks`, `labels`, `outline`, ...).
    pub layers: BTreeMap<String, LayerSpec>,
    /// Mask polarity and face conventions, by key (free text a fab reads; layout interprets
    /// the keys it knows).
    pub mask: BTreeMap<String, String>,
    /// Alignment-mark design (defaults when the section is absent).
    #[serde(default)]
    pub marks: MarkRules,
    /// The mask bias (`[bias]`; absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bias: Option<BiasRules>,
}

impl Rules {
    /// Read and check `rules.toml`.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        Self::parse(&crate::io::read_text(path)?, path)
    }

    /// Parse and check the text of a `rules.toml` (`path` names it in errors).
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let rules: Rules =
            toml::from_str(text).map_err(|e| crate::input::toml_error(text, path, &e))?;
        if rules.schema_version != RULES_SCHEMA_VERSION {
            return Err(Error::input(
                path,
                "schema_version",
                format!(
                    "{} is not supported (allowed: {RULES_SCHEMA_VERSION})",
                    rules.schema_version
                ),
            ));
        }
        if !(1..=1000).contains(&rules.dbu_nm) {
            return Err(Error::input(
                path,
                "dbu_nm",
                format!("{} is out of range (allowed: 1 to 1000)", rules.dbu_nm),
            ));
        }
        if !(8..=1024).contains(&rules.post_vertices) || rules.post_vertices % 8 != 0 {
            return Err(Error::input(
                path,
                "post_vertices",
                format!("{} is not allowed (allowed: a multiple of 8 from 8 to 1024, so posts keep the lattice's 8-fold symmetry)", rules.post_vertices),
            ));
        }
        for (k, v) in [
            ("rules.min_feature_um", rules.rules.min_feature_um),
            ("rules.min_gap_um", rules.rules.min_gap_um),
            ("rules.max_aspect_ratio", rules.rules.max_aspect_ratio),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::input(path, k, format!("{v} must be > 0")));
            }
        }
        let m = &rules.marks;
        for (k, v) in [
            ("marks.frame_um", m.frame_um),
            ("marks.frame_width_um", m.frame_width_um),
            ("marks.cross_um", m.cross_um),
            ("marks.cross_width_um", m.cross_width_um),
            ("marks.flag_um", m.flag_um),
            ("marks.keepout_um", m.keepout_um),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::input(path, k, format!("{v} must be > 0")));
            }
        }
        if m.cross_um >= m.frame_um - 2.0 * m.frame_width_um
            || 2.0 * m.frame_width_um >= m.frame_um
            || m.cross_width_um >= m.cross_um
        {
            return Err(Error::input(
                path,
                "marks",
                "the cross must fit inside the frame opening (cross_um < frame_um - 2 frame_width_um) and be wider than its arms",
            ));
        }
        if m.vernier_bars > 0 {
            let [w, l] = m.vernier_bar_um;
            let ok = m.vernier_bars % 2 == 1
                && (3..=201).contains(&m.vernier_bars)
                && [
                    m.vernier_pitch_um,
                    m.vernier_step_um,
                    w,
                    l,
                    m.vernier_gap_um,
                ]
                .iter()
                .all(|v| v.is_finite() && *v > 0.0)
                && m.vernier_step_um < m.vernier_pitch_um
                && w < m.vernier_pitch_um - m.vernier_step_um
                && l > 2.0 * w;
            if !ok {
                return Err(Error::input(
                    path,
                    "marks.vernier_bars",
                    "verniers need an odd bar count from 3 to 201, a step below the pitch, bars narrower than the pitch less the step and longer than twice their width (all > 0)",
                ));
            }
        }
        if let Some(b) = &rules.bias {
            b.check(path)?;
        }
        Ok(rules)
    }

    /// Drawn minus target diameter of a post whose target is `target_nm` (nm; 0 without a
    /// `[bias]` table).
    pub fn bias_nm(&self, target_nm: f64) -> f64 {
        self.bias.as_ref().map_or(0.0, |b| b.at(target_nm))
    }

    /// The layer for `role`, or an input error naming the rules file.
    pub fn layer(&self, role: &str) -> Result<&LayerSpec> {
        self.layers.get(role).ok_or_else(|| {
            Error::input(
                "pdk/rules.toml",
                format!("layers.{role}"),
                format!(
                    "missing (present: {})",
                    self.layers.keys().cloned().collect::<Vec<_>>().join(", ")
                ),
            )
        })
    }
}
