//! `[layout]` options of a recipe: die, PDK location, lookup rule, hierarchy, marks and the
//! default timestamp. Every field has a default; unknown keys are errors.

use crate::error::{Error, Result};
use crate::system::System;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// How a lattice site's target phase picks a post.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LookupRule {
    /// Minimise the complex error |t_post - A exp(i phi)| (amplitude matters).
    Complex,
    /// Nearest post phase only (amplitude ignored).
    Phase,
}

/// Which hierarchy the metasurface GDS uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Symmetry {
    /// Octant symmetry when the phase is centred on the lattice, flat otherwise.
    Auto,
    /// Force the 8-fold hierarchy (an error if the phase centre is off the lattice origin).
    Octant,
    /// One reference per post.
    Flat,
}

/// Where the alignment marks go, and so whether the aperture film has windows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MarkDesign {
    /// Marks outside the die, in the dicing street: the film covers the whole die but the
    /// stop, and the marks (and the clear glass around them) go with the street when the wafer
    /// is diced at the die outline. No path for light to the sensor besides the stop.
    Kerf,
    /// Marks inside the die, each in a clear window of the film (the keep-out square) so the
    /// cross on the metasurface face can be seen through the substrate. The windows let
    /// unfocused light onto the sensor: verify's stray-light table says how much.
    Window,
}

/// Options of the layout stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LayoutOptions {
    /// Die size [x, y] (um), centred on the lens axis; drawn on the outline layer.
    pub die_um: [f64; 2],
    /// PDK folder; a relative path is relative to the recipe file's folder. Empty: the
    /// repository's `pdk/`.
    pub pdk_dir: String,
    /// Library name (`library_<name>.json`); empty: the PDK's default.
    pub library: String,
    /// Lookup rule.
    pub lookup: LookupRule,
    /// Target amplitude A of the complex lookup; 0 means the mean library amplitude at the
    /// design wavelength and normal incidence.
    pub target_amplitude: f64,
    /// Evaluate the library at the local incidence angle from `design.json`
    /// (`local_incidence[].mean_deg`, substrate) instead of normal incidence.
    pub use_local_angle: bool,
    /// Quantisation step of the local angle (deg) for the lookup tables.
    pub angle_step_deg: f64,
    /// Bins of the wrapped-phase lookup table (a power of two).
    pub lookup_bins: usize,
    /// Most posts a layout may write (estimated from the metasurface area before anything is
    /// written): a mistyped diameter would otherwise stream a file of hundreds of gigabytes. The
    /// reference lens has 38.5 million.
    pub max_posts: u64,
    /// Hierarchy.
    pub symmetry: Symmetry,
    /// Arrays (AREF) for runs of identical posts along the tangential direction.
    pub arrays: bool,
    /// In the octant's upper half (2 j > i, near the diagonal) follow the tangential direction
    /// along the anti-diagonal: AREFs with the non-orthogonal lattice vector (-p, p). Valid
    /// GDSII and read by KLayout; set false for tools that accept only orthogonal arrays.
    pub diagonal_arrays: bool,
    /// Centre of the phase profile relative to the lattice origin (um); non-zero breaks the
    /// lattice symmetry and forces a flat layout.
    pub phase_centre_um: [f64; 2],
    /// Alignment marks at (+-x, +-y) (um), metasurface-face coordinates.
    pub mark_offset_um: [f64; 2],
    /// Marks in the dicing street (`kerf`, keep-outs wholly outside the die) or in windows of
    /// the film inside the die (`window`).
    pub mark_design: MarkDesign,
    /// Timestamp written into the GDS files unless `--timestamp` is given.
    pub timestamp: String,
}

impl LayoutOptions {
    /// The number of posts a metasurface of `sys` holds at `pitch_um` (its disc's area in
    /// lattice cells), refused past [`LayoutOptions::max_posts`] before anything is written.
    pub fn check_size(
        &self,
        sys: &crate::system::System,
        pitch_um: f64,
        file: &std::path::Path,
    ) -> crate::Result<f64> {
        let posts = std::f64::consts::PI * (sys.metasurface.diameter_um / 2.0 / pitch_um).powi(2);
        if posts > self.max_posts as f64 {
            return Err(crate::Error::input(
                file,
                "layout.max_posts",
                format!(
                    "a {} um metasurface at {pitch_um} um pitch holds about {posts:.3e} posts, more than layout.max_posts = {} (the reference lens has 3.85e7); raise it if you mean it",
                    sys.metasurface.diameter_um, self.max_posts
                ),
            ));
        }
        Ok(posts)
    }
}

impl Default for LayoutOptions {
    fn default() -> Self {
        LayoutOptions {
            die_um: [2500.0, 2500.0],
            pdk_dir: String::new(),
            library: String::new(),
            lookup: LookupRule::Complex,
            target_amplitude: 0.0,
            use_local_angle: false,
            angle_step_deg: 0.5,
            lookup_bins: 4096,
            max_posts: 1_000_000_000,
            symmetry: Symmetry::Auto,
            arrays: true,
            diagonal_arrays: true,
            phase_centre_um: [0.0, 0.0],
            mark_offset_um: [1450.0, 1450.0],
            mark_design: MarkDesign::Kerf,
            timestamp: "2000-01-01T00:00:00".to_string(),
        }
    }
}

impl LayoutOptions {
    /// Range checks against the system.
    pub fn validate(&self, file: &Path, system: &System) -> Result<()> {
        let r = system.metasurface.diameter_um / 2.0;
        for (k, &v) in ["die_um[0]", "die_um[1]"].iter().zip(&self.die_um) {
            if !(v.is_finite() && v > 0.0 && v <= 1.0e5) {
                return Err(Error::input(
                    file,
                    format!("layout.{k}"),
                    format!("{v} is out of range (allowed: 0 < die <= 100 mm)"),
                ));
            }
            if v < 2.0 * r {
                return Err(Error::input(
                    file,
                    format!("layout.{k}"),
                    format!(
                        "{v} um is smaller than the metasurface (diameter {} um)",
                        2.0 * r
                    ),
                ));
            }
        }
        if !(self.target_amplitude.is_finite() && (0.0..=1.0).contains(&self.target_amplitude)) {
            return Err(Error::input(
                file,
                "layout.target_amplitude",
                format!(
                    "{} is out of range (allowed: 0 (mean library amplitude) to 1)",
                    self.target_amplitude
                ),
            ));
        }
        if !(self.angle_step_deg.is_finite()
            && self.angle_step_deg >= 0.01
            && self.angle_step_deg <= 10.0)
        {
            return Err(Error::input(
                file,
                "layout.angle_step_deg",
                format!(
                    "{} is out of range (allowed: 0.01 to 10)",
                    self.angle_step_deg
                ),
            ));
        }
        if !self.lookup_bins.is_power_of_two() || !(64..=1 << 20).contains(&self.lookup_bins) {
            return Err(Error::input(
                file,
                "layout.lookup_bins",
                format!(
                    "{} is not allowed (allowed: a power of two from 64 to 1048576)",
                    self.lookup_bins
                ),
            ));
        }
        for (i, &v) in self.phase_centre_um.iter().enumerate() {
            if !(v.is_finite() && v.abs() <= r) {
                return Err(Error::input(
                    file,
                    format!("layout.phase_centre_um[{i}]"),
                    format!("{v} is out of range (allowed: within the metasurface radius {r})"),
                ));
            }
        }
        if self.symmetry == Symmetry::Octant && self.phase_centre_um != [0.0, 0.0] {
            return Err(Error::input(
                file,
                "layout.symmetry",
                "`octant` needs phase_centre_um = [0, 0] (use `auto` or `flat`)",
            ));
        }
        for (i, &v) in self.mark_offset_um.iter().enumerate() {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::input(
                    file,
                    format!("layout.mark_offset_um[{i}]"),
                    format!("{v} must be > 0"),
                ));
            }
        }
        if self.mark_offset_um[0].hypot(self.mark_offset_um[1]) <= r {
            return Err(Error::input(
                file,
                "layout.mark_offset_um",
                format!(
                    "marks at {:?} um lie inside the metasurface (radius {r} um)",
                    self.mark_offset_um
                ),
            ));
        }
        crate::gds::GdsTime::parse(&self.timestamp).map_err(|_| {
            Error::input(
                file,
                "layout.timestamp",
                format!("`{}` is not YYYY-MM-DDTHH:MM:SS", self.timestamp),
            )
        })?;
        Ok(())
    }

    /// Whether the octant hierarchy is used.
    pub fn symmetric(&self) -> bool {
        match self.symmetry {
            Symmetry::Flat => false,
            Symmetry::Octant => true,
            Symmetry::Auto => self.phase_centre_um == [0.0, 0.0],
        }
    }
}
