//! The meta-atom library file `pdk/library_<material>.json`: the unit cell, the chosen posts and
//! their complex zero-order transmission against wavelength and incidence angle, written by
//! `metafab pdk build` and read by every later stage.

use crate::error::{Error, Result};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Version of the library file format; readers reject other versions.
pub const LIBRARY_SCHEMA_VERSION: u32 = 1;

/// The modelled unit cell (all lengths um).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnitCell {
    /// Square-lattice pitch.
    pub pitch_um: f64,
    /// Post height.
    pub post_height_um: f64,
    /// SiO2 cover above the posts' base (the posts are embedded in it).
    pub cover_thickness_um: f64,
    /// Post material key (e.g. `si_green2008`).
    pub post_material: String,
    /// Substrate material key (light arrives through it).
    pub substrate_material: String,
    /// Cover material key.
    pub cover_material: String,
    /// Medium after the cover (light leaves into it), usually `air`.
    pub exit_medium: String,
}

/// One post of the library.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PostEntry {
    /// Drawn diameter (um).
    pub diameter_um: f64,
    /// Phase of the zero-order transmission at the design wavelength, normal incidence,
    /// relative to post 0 (rad, in [0, 2 pi)).
    pub phase_rad: f64,
    /// Zero-order power transmission at the design wavelength, normal incidence.
    pub transmission: f64,
    /// Sensitivity of the phase to the diameter there (rad per nm).
    pub dphase_dd_rad_per_nm: f64,
}

/// Complex zero-order transmission tables: index `[post][wavelength][angle]`, each `[re, im]`
/// of the field transmission coefficient, phase referenced so that post 0 at the design
/// wavelength and normal incidence has phase 0 for all tables.
///
/// As written by `metafab pdk build`: amplitudes are normalised so that `|t|^2` is the
/// zero-order power transmission (substrate to exit medium); the plane of incidence is x-z, TE
/// has E along y and TM has E in the x-z plane (amplitude along `p = s x k`); angles are in the
/// substrate. Beyond the exit's critical angle (43.2 deg for SiO2 to air) `|t|` is 0 and the
/// phase is meaningless.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResponseTable {
    /// Wavelengths (um), ascending.
    pub wavelengths_um: Vec<f64>,
    /// Incidence angles in the substrate (deg), ascending from 0.
    pub angles_deg: Vec<f64>,
    /// TE (s) polarisation.
    pub te: Vec<Vec<Vec<[f64; 2]>>>,
    /// TM (p) polarisation.
    pub tm: Vec<Vec<Vec<[f64; 2]>>>,
}

/// The library file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Library {
    pub schema_version: u32,
    /// Material key of the posts (the file name's suffix).
    pub material: String,
    /// Where the optical constants come from.
    pub material_source: String,
    pub cell: UnitCell,
    /// Design wavelength (um).
    pub design_wavelength_um: f64,
    /// Fourier harmonics per direction used (the truncation is (2N+1)^2 orders).
    pub harmonics: usize,
    /// The posts, ordered by phase.
    pub posts: Vec<PostEntry>,
    pub table: ResponseTable,
}

/// Polarisation of a table lookup.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Polarisation {
    Te,
    Tm,
}

impl Library {
    /// Read and check a library file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        Self::parse(&crate::io::read_text(path)?, path)
    }

    /// Parse and check the text of a library file (`path` names it in errors).
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let lib: Library = serde_json::from_str(text)
            .map_err(|e| Error::input(path, format!("line {}", e.line()), e.to_string()))?;
        if lib.schema_version != LIBRARY_SCHEMA_VERSION {
            return Err(Error::input(
                path,
                "schema_version",
                format!(
                    "{} is not supported (allowed: {LIBRARY_SCHEMA_VERSION})",
                    lib.schema_version
                ),
            ));
        }
        lib.check_shape(path)?;
        Ok(lib)
    }

    fn check_shape(&self, path: &Path) -> Result<()> {
        let t = &self.table;
        let (np, nw, na) = (self.posts.len(), t.wavelengths_um.len(), t.angles_deg.len());
        if np == 0 || nw == 0 || na == 0 {
            return Err(Error::input(
                path,
                "posts/table",
                "library has no posts, wavelengths or angles",
            ));
        }
        for (name, tab) in [("table.te", &t.te), ("table.tm", &t.tm)] {
            if tab.len() != np
                || tab
                    .iter()
                    .any(|w| w.len() != nw || w.iter().any(|a| a.len() != na))
            {
                return Err(Error::input(
                    path,
                    name,
                    format!("shape must be [{np}][{nw}][{na}]"),
                ));
            }
        }
        for (i, p) in self.posts.iter().enumerate() {
            if !(p.diameter_um > 0.0 && p.diameter_um < self.cell.pitch_um) {
                return Err(Error::input(
                    path,
                    format!("posts[{i}].diameter_um"),
                    format!(
                        "{} must be > 0 and < pitch {}",
                        p.diameter_um, self.cell.pitch_um
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Wavelength range (um) of the tables.
    pub fn wavelength_range_um(&self) -> (f64, f64) {
        let w = &self.table.wavelengths_um;
        (w[0], w[w.len() - 1])
    }

    /// Largest tabulated incidence angle in the substrate (deg).
    pub fn max_angle_deg(&self) -> f64 {
        *self.table.angles_deg.last().expect("non-empty")
    }

    /// Complex transmission of `post` at `wavelength_um` and substrate incidence angle
    /// `angle_deg`, bilinear in the table (angles beyond the table are clamped to its edge;
    /// callers check [`Library::max_angle_deg`] and warn).
    pub fn transmission(
        &self,
        post: usize,
        wavelength_um: f64,
        angle_deg: f64,
        pol: Polarisation,
    ) -> Complex64 {
        let tab = match pol {
            Polarisation::Te => &self.table.te[post],
            Polarisation::Tm => &self.table.tm[post],
        };
        let (iw, fw) = bracket(&self.table.wavelengths_um, wavelength_um);
        let (ia, fa) = bracket(&self.table.angles_deg, angle_deg.abs());
        let at = |w: usize, a: usize| Complex64::new(tab[w][a][0], tab[w][a][1]);
        let nw = self.table.wavelengths_um.len();
        let na = self.table.angles_deg.len();
        let (w1, a1) = ((iw + 1).min(nw - 1), (ia + 1).min(na - 1));
        let lo = at(iw, ia) * (1.0 - fa) + at(iw, a1) * fa;
        let hi = at(w1, ia) * (1.0 - fa) + at(w1, a1) * fa;
        lo * (1.0 - fw) + hi * fw
    }
}

/// Index `i` and fraction `f` such that `x = xs[i] + f (xs[i+1] - xs[i])`, clamped to the ends.
fn bracket(xs: &[f64], x: f64) -> (usize, f64) {
    if xs.len() < 2 || x <= xs[0] {
        return (0, 0.0);
    }
    let last = xs.len() - 1;
    if x >= xs[last] {
        return (last, 0.0);
    }
    let i = xs.partition_point(|&v| v <= x) - 1;
    (i, (x - xs[i]) / (xs[i + 1] - xs[i]))
}
