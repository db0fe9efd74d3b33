//! Optical constants of the materials in the stack: a dispersion model per material, evaluated
//! at a wavelength in micrometres, with the valid wavelength range enforced.
//!
//! Sources are refractiveindex.info files (public domain) copied into `pdk/materials/`, each
//! naming its publication; [`load_yml`] reads the two entry types they use.

mod sellmeier;
mod table;
mod yml;

pub use sellmeier::Sellmeier;
pub use table::NkTable;
pub use yml::{load_yml, parse_yml_named};

use crate::error::{Error, Result};
use num_complex::Complex64;

/// A dispersive material: complex index `n + i k` as a function of wavelength.
#[derive(Debug, Clone, PartialEq)]
pub enum Material {
    /// Sellmeier formula (lossless).
    Sellmeier(Sellmeier),
    /// Tabulated n, k with linear interpolation.
    Table(NkTable),
    /// A constant complex index (for tests and idealised cases).
    Constant { n: f64, k: f64 },
}

impl Material {
    /// Malitson's Sellmeier formula for fused silica (J. Opt. Soc. Am. 55, 1205, 1965),
    /// valid 0.21 to 6.7 um.
    pub fn fused_silica() -> Self {
        Material::Sellmeier(Sellmeier::malitson_fused_silica())
    }

    /// Wavelength range (um) over which the data are valid.
    pub fn range_um(&self) -> (f64, f64) {
        match self {
            Material::Sellmeier(s) => s.range_um,
            Material::Table(t) => t.range_um(),
            Material::Constant { .. } => (0.0, f64::INFINITY),
        }
    }

    /// Complex refractive index `n + i k` at `wavelength_um`; an error outside the data range.
    pub fn index(&self, wavelength_um: f64) -> Result<Complex64> {
        let (lo, hi) = self.range_um();
        if !(wavelength_um >= lo && wavelength_um <= hi) {
            return Err(Error::input(
                "material",
                "wavelength_um",
                format!("{wavelength_um} um is outside the material data range {lo} to {hi} um"),
            ));
        }
        Ok(match self {
            Material::Sellmeier(s) => Complex64::new(s.n(wavelength_um), 0.0),
            Material::Table(t) => t.index(wavelength_um),
            Material::Constant { n, k } => Complex64::new(*n, *k),
        })
    }

    /// Real part of the index at `wavelength_um`.
    pub fn n(&self, wavelength_um: f64) -> Result<f64> {
        Ok(self.index(wavelength_um)?.re)
    }

    /// Relative permittivity `(n + i k)^2` at `wavelength_um`.
    pub fn permittivity(&self, wavelength_um: f64) -> Result<Complex64> {
        let n = self.index(wavelength_um)?;
        Ok(n * n)
    }

    /// The same material with its extinction coefficient replaced by `k` everywhere (used to
    /// model a low-loss film with the dispersion of a reference data set).
    pub fn with_k(&self, k: f64) -> Self {
        match self {
            Material::Table(t) => Material::Table(t.with_k(k)),
            Material::Sellmeier(_) | Material::Constant { .. } => self.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn malitson_at_532nm() {
        // BRIEF: n(532 nm) = 1.4607.
        let n = Material::fused_silica().n(0.532).unwrap();
        assert!((n - 1.4607).abs() < 5e-5, "{n}");
    }

    #[test]
    fn out_of_range_is_an_error() {
        assert!(Material::fused_silica().index(0.1).is_err());
    }
}
