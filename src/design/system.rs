//! The sequential optical system the tracer follows, in numbers: planes along z, the index of
//! every medium at the design wavelength and the clear radii. Built from a recipe's
//! [`System`] and an air gap (which the optimiser may vary).

use crate::error::Result;
use crate::system::System;

/// Aperture stop (front face) to pixel plane, all planar and normal to z.
///
/// Planes: `z = 0` stop and front face (air to substrate), `z = t` metasurface (substrate to
/// air), `z = t + g` cover glass front, `+ t_c` cover glass back, `+ d_p` pixel plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LensSystem {
    /// Design wavelength (um).
    pub wavelength_um: f64,
    /// Stop radius (um).
    pub stop_radius_um: f64,
    /// Substrate index.
    pub n_substrate: f64,
    /// Substrate thickness (um).
    pub substrate_um: f64,
    /// Clear radius of the metasurface (um).
    pub metasurface_radius_um: f64,
    /// Air gap from metasurface to cover glass (um).
    pub air_gap_um: f64,
    /// Cover-glass index.
    pub n_cover: f64,
    /// Cover-glass thickness (um).
    pub cover_um: f64,
    /// Air from cover glass to pixel plane (um).
    pub cover_to_pixels_um: f64,
}

impl LensSystem {
    /// The system of a recipe at its design wavelength, with the recipe's air gap.
    pub fn from_recipe(system: &System) -> Result<Self> {
        let lambda = system.optics.wavelength_um;
        Ok(LensSystem {
            wavelength_um: lambda,
            stop_radius_um: 0.5 * system.aperture.diameter_um,
            n_substrate: system.substrate_material().n(lambda)?,
            substrate_um: system.substrate.thickness_um,
            metasurface_radius_um: 0.5 * system.metasurface.diameter_um,
            air_gap_um: system.sensor.air_gap_um,
            n_cover: system.cover_glass_material().n(lambda)?,
            cover_um: system.sensor.cover_glass_thickness_um,
            cover_to_pixels_um: system.sensor.cover_to_pixels_um,
        })
    }

    /// The same system with another air gap.
    pub fn with_air_gap(mut self, air_gap_um: f64) -> Self {
        self.air_gap_um = air_gap_um;
        self
    }

    /// z of the metasurface (um).
    pub fn z_metasurface(&self) -> f64 {
        self.substrate_um
    }

    /// z of the cover glass's front face (um).
    pub fn z_cover_front(&self) -> f64 {
        self.substrate_um + self.air_gap_um
    }

    /// z of the cover glass's back face (um).
    pub fn z_cover_back(&self) -> f64 {
        self.z_cover_front() + self.cover_um
    }

    /// z of the pixel plane (um).
    pub fn z_pixels(&self) -> f64 {
        self.z_cover_back() + self.cover_to_pixels_um
    }

    /// Metasurface to pixel plane (um).
    pub fn sensor_distance_um(&self) -> f64 {
        self.air_gap_um + self.cover_um + self.cover_to_pixels_um
    }

    /// Paraxial air-equivalent distance from metasurface to pixels (um): the focal length of
    /// a thin lens that focuses an on-axis bundle on the pixels.
    pub fn reduced_sensor_distance_um(&self) -> f64 {
        self.air_gap_um + self.cover_um / self.n_cover + self.cover_to_pixels_um
    }
}
