//! `[backsim]` options of a recipe: fields and wavelengths to simulate, window margins, PSF
//! window, MTF sampling, polarisations and the aliasing tolerances. Every key has a default.

use crate::error::{Error, Result};
use crate::system::System;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Which polarisations are propagated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Polarisations {
    /// TE and TM propagated separately, intensities averaged (unpolarised light).
    Both,
    /// TE only (half the cost; for quick looks).
    Te,
    /// TM only.
    Tm,
}

/// What one complex sample per post stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CellModel {
    /// Each post is its whole lattice cell: the field is piecewise constant, and the power its
    /// cells send into the lattice's higher orders is lost to the image (exact for the
    /// piecewise-constant field; see `propagate::asm::cell_factor`).
    Cell,
    /// Each post is one point sample of a band-limited field (no higher orders: overestimates
    /// the efficiency where the local phase gradient is steep, at the rim).
    Point,
    /// Brute-force reference for the cell model: each cell is `subcells` x `subcells` point
    /// samples at the midpoints of its sub-cells (pitch p / m), each its post's transmission
    /// times the incident wave there, and the whole run (substrate, posts, sensor) is on that
    /// fine grid; the PSF is read back at the lattice pitch. Converges to the exact
    /// piecewise-constant field as 1 / m^2; costs about m^2 the time and 66 (m n)^2 bytes.
    Subcell,
}

/// Where the light's exit from the cover into air is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExitModel {
    /// At the direction each site sends the light (the local phase gradient): the post
    /// layer's response composed with the cover film there (`pdk::exit`). Needs a library
    /// with post-layer tables; otherwise falls back to `plane_wave` and says so.
    Leaving,
    /// At the incident plane wave's direction (the uniform array's response, `table`).
    PlaneWave,
}

/// Options of the back-simulation stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BacksimOptions {
    /// Field angles in air (deg), each within the recipe's half-FOV.
    pub fields_deg: Vec<f64>,
    /// Wavelengths (um); the first is the one the figures of merit quote. Each must lie in
    /// the PDK tables and the materials' ranges.
    pub wavelengths_um: Vec<f64>,
    /// Extra half-width (um) around the aperture's shadow on the metasurface; 0 = automatic
    /// (max(10 um, 2 sqrt(lambda d / n)), two Fresnel-zone widths of the edge diffraction).
    pub edge_margin_um: f64,
    /// Half-width (um) of the PSF window around the predicted image point.
    pub psf_half_width_um: f64,
    /// Frequency step of the MTF curves (cycles/mm).
    pub mtf_step_cycles_per_mm: f64,
    /// Polarisations propagated.
    pub polarisations: Polarisations,
    /// Largest fraction of the aperture power the substrate band limit may drop before the
    /// run is refused (the window is then too small for the beam). The hard-edged aperture
    /// diffracts about 1.5e-3 of its power into angles that leave a +-(a + 2 m) window at
    /// 532 nm (real light landing elsewhere, not aliasing); the default is 5e-3.
    pub substrate_cut_tolerance: f64,
    /// Bin size (um) of the coarse map of where the light lands on the sensor.
    pub miss_map_bin_um: f64,
    /// What a post's sample stands for (the post as its cell, or a point, or m x m sub-cell
    /// samples).
    pub cell_model: CellModel,
    /// Sub-samples per cell and axis of `cell_model = "subcell"` (2 to 8; required there and
    /// allowed nowhere else).
    pub subcells: Option<usize>,
    /// Where the exit into air is evaluated.
    pub exit_model: ExitModel,
    /// Back-simulate an ideal metasurface of this many unit-amplitude phase levels on the
    /// same lattice instead of the masks (each site at the level nearest the design phase),
    /// written to `backsim_ideal<N>/`: the loss budget of sampling and quantisation alone.
    /// Set by `metafab backsim --ideal N` only (not a recipe key: `run` simulates the masks).
    #[serde(skip)]
    pub ideal_levels: Option<usize>,
    /// Distance (um) of a point source in front of the aperture face (a flat object plane:
    /// the source of field theta at x = -D tan(theta)), or None for an object at infinity
    /// (the plane wave). The sensor stays at the infinity focus. Written to
    /// `backsim_d<D>mm/` ([`folder_name`]). Set by `metafab backsim --object-distance-mm D`
    /// and by the render for a close flat scene, checked by [`object_distance_um`]; not a
    /// recipe key, because `run` simulates the bank at infinity in `backsim/` that
    /// compare-mtf and the render's default read.
    #[serde(skip)]
    pub object_distance_um: Option<f64>,
    /// The clear aperture as fabricated (burrs, decentre), or None for the recipe's disc on
    /// the axis. Set by the digital twin and the tolerance analysis only (not a recipe key);
    /// the windows then hold its whole reach ([`crate::backsim::pupil::ApertureShape::reach_um`]).
    #[serde(skip)]
    pub aperture: Option<crate::backsim::pupil::ApertureShape>,
}

impl Default for BacksimOptions {
    fn default() -> Self {
        BacksimOptions {
            fields_deg: vec![0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 65.0, 70.0],
            wavelengths_um: vec![0.532, 0.450, 0.488, 0.635, 0.680],
            edge_margin_um: 0.0,
            psf_half_width_um: 40.0,
            mtf_step_cycles_per_mm: 10.0,
            polarisations: Polarisations::Both,
            substrate_cut_tolerance: 5e-3,
            miss_map_bin_um: 50.0,
            cell_model: CellModel::Cell,
            subcells: None,
            exit_model: ExitModel::Leaving,
            ideal_levels: None,
            object_distance_um: None,
            aperture: None,
        }
    }
}

/// Smallest and largest object distance accepted (mm): beyond 1e9 mm (1000 km) a point is at
/// infinity to any aperture; below 1 um the folder name and the sampling lose their meaning.
pub const OBJECT_DISTANCE_RANGE_MM: (f64, f64) = (1e-3, 1e9);

/// An object distance given in mm (by `flag`, e.g. `--object-distance-mm`) as um, checked:
/// finite and in front of the aperture face, within [`OBJECT_DISTANCE_RANGE_MM`].
pub fn object_distance_um(flag: &str, distance_mm: f64) -> Result<f64> {
    let (lo, hi) = OBJECT_DISTANCE_RANGE_MM;
    if !(distance_mm.is_finite() && (lo..=hi).contains(&distance_mm)) {
        return Err(Error::input(
            flag,
            "object_distance_mm",
            format!("{distance_mm} (allowed: a finite distance in front of the aperture face, {lo} to {hi} mm; leave it out for a distant object, a plane wave)"),
        ));
    }
    Ok(distance_mm * 1e3)
}

/// The object distance in mm as recorded and named: `distance_um / 1000` rounded to 12
/// significant digits, so a distance typed in mm and carried in um comes back as typed
/// (12.3 mm, not 12.300000000000002).
pub fn canonical_mm(distance_um: f64) -> f64 {
    format!("{:.11e}", distance_um / 1e3)
        .parse()
        .unwrap_or(distance_um / 1e3)
}

/// The output folder of a back-simulation with `options`: `backsim` (the masks, object at
/// infinity), `backsim_ideal<N>` (`--ideal N`), `backsim_d<D>mm` (`--object-distance-mm D`),
/// `backsim_ideal<N>_d<D>mm` (both). D is [`canonical_mm`] printed as the shortest decimal
/// that reads back to it, never with an exponent: `backsim_d20mm`, `backsim_d12.5mm`,
/// `backsim_d0.5mm`.
pub fn folder_name(options: &BacksimOptions) -> String {
    let mut name = String::from("backsim");
    if let Some(n) = options.ideal_levels {
        name.push_str(&format!("_ideal{n}"));
    }
    if let Some(d) = options.object_distance_um {
        name.push_str(&format!("_d{}mm", canonical_mm(d)));
    }
    name
}

impl BacksimOptions {
    /// Samples per lattice cell and axis: m for the sub-cell model, else 1.
    pub fn samples_per_cell(&self) -> usize {
        match self.cell_model {
            CellModel::Subcell => self.subcells.unwrap_or(1),
            CellModel::Cell | CellModel::Point => 1,
        }
    }

    /// Range checks against the system.
    pub fn validate(&self, file: &Path, system: &System) -> Result<()> {
        let h = system.optics.half_fov_deg;
        if self.fields_deg.is_empty() || self.wavelengths_um.is_empty() {
            return Err(Error::input(
                file,
                "backsim.fields_deg",
                "needs at least one field and one wavelength",
            ));
        }
        for (i, &f) in self.fields_deg.iter().enumerate() {
            if !(f.is_finite() && (0.0..=h).contains(&f)) {
                return Err(Error::input(
                    file,
                    format!("backsim.fields_deg[{i}]"),
                    format!("{f} is beyond the design field of view (allowed: 0 to optics.half_fov_deg = {h})"),
                ));
            }
        }
        for (i, &w) in self.wavelengths_um.iter().enumerate() {
            if !(w.is_finite() && (0.2..=2.0).contains(&w)) {
                return Err(Error::input(
                    file,
                    format!("backsim.wavelengths_um[{i}]"),
                    format!("{w} is out of range (allowed: 0.2 to 2.0 um)"),
                ));
            }
        }
        for (key, v, lo, hi) in [
            ("edge_margin_um", self.edge_margin_um, 0.0, 500.0),
            ("psf_half_width_um", self.psf_half_width_um, 2.0, 200.0),
            (
                "mtf_step_cycles_per_mm",
                self.mtf_step_cycles_per_mm,
                0.1,
                200.0,
            ),
            (
                "substrate_cut_tolerance",
                self.substrate_cut_tolerance,
                0.0,
                0.5,
            ),
            ("miss_map_bin_um", self.miss_map_bin_um, 1.0, 1000.0),
        ] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(Error::input(
                    file,
                    format!("backsim.{key}"),
                    format!("{v} is out of range (allowed: {lo} to {hi})"),
                ));
            }
        }
        match (self.cell_model, self.subcells) {
            (CellModel::Subcell, Some(m)) if (2..=8).contains(&m) => Ok(()),
            (CellModel::Subcell, Some(m)) => Err(Error::input(
                file,
                "backsim.subcells",
                format!("{m} is out of range (allowed: 2 to 8 sub-samples per cell and axis)"),
            )),
            (CellModel::Subcell, None) => Err(Error::input(
                file,
                "backsim.subcells",
                "cell_model = \"subcell\" needs subcells = m (2 to 8 sub-samples per cell and axis)",
            )),
            (_, Some(_)) => Err(Error::input(
                file,
                "backsim.subcells",
                "applies only to cell_model = \"subcell\"",
            )),
            (_, None) => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Folder names carry the distance as typed, in the shortest decimal that reads back.
    #[test]
    fn the_distance_folder_is_the_shortest_decimal_of_the_mm() {
        for (mm, name) in [
            (20.0, "backsim_d20mm"),
            (13.0, "backsim_d13mm"),
            (445.0, "backsim_d445mm"),
            (12.5, "backsim_d12.5mm"),
            (12.3, "backsim_d12.3mm"),
            (0.5, "backsim_d0.5mm"),
            (1e6, "backsim_d1000000mm"),
        ] {
            let o = BacksimOptions {
                object_distance_um: Some(object_distance_um("--object-distance-mm", mm).unwrap()),
                ..Default::default()
            };
            assert_eq!(folder_name(&o), name);
            assert_eq!(canonical_mm(o.object_distance_um.unwrap()), mm);
        }
        let both = BacksimOptions {
            ideal_levels: Some(7),
            object_distance_um: Some(2e4),
            ..Default::default()
        };
        assert_eq!(folder_name(&both), "backsim_ideal7_d20mm");
        assert_eq!(folder_name(&BacksimOptions::default()), "backsim");
        for bad in [0.0, -3.0, f64::NAN, f64::INFINITY, 1e-4, 2e9] {
            let e = object_distance_um("--object-distance-mm", bad)
                .unwrap_err()
                .to_string();
            assert!(e.contains("allowed") && !e.contains('\n'), "{e}");
        }
    }
}
