//! The optical system of a recipe: wavelength and field, front aperture, substrate,
//! metasurface and sensor package. Units per the crate conventions (um, degrees in air).

use crate::error::{Error, Result};
use crate::input::check_range;
use crate::material::Material;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The system sections of a recipe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct System {
    pub optics: OpticsSpec,
    pub aperture: ApertureSpec,
    pub substrate: SubstrateSpec,
    pub metasurface: MetasurfaceSpec,
    pub sensor: SensorSpec,
}

/// `[optics]`: design wavelength, field of view, effective NA.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpticsSpec {
    /// Design wavelength (um).
    pub wavelength_um: f64,
    /// Half field of view in air (degrees).
    pub half_fov_deg: f64,
    /// Effective image-space numerical aperture (sets the Airy radius 0.61 lambda / NA).
    pub na_eff: f64,
}

/// `[aperture]`: the stop on the front face.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ApertureSpec {
    /// Clear diameter of the front aperture (um).
    pub diameter_um: f64,
}

/// `[substrate]`: the plate carrying aperture (front) and metasurface (back).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SubstrateSpec {
    /// Material name (see [`material_by_name`]).
    pub material: String,
    /// Thickness (um).
    pub thickness_um: f64,
}

/// `[metasurface]`: the phase surface on the back face.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetasurfaceSpec {
    /// Diameter of the patterned disc (um).
    pub diameter_um: f64,
}

/// `[sensor]`: air gap, sensor cover glass, and the gap from cover glass to pixels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// Air gap from the metasurface to the cover glass (um): the starting value when
    /// `optimise_air_gap` is true, the fixed value otherwise.
    pub air_gap_um: f64,
    /// Let the optimiser choose the air gap (and so the metasurface-to-sensor distance).
    pub optimise_air_gap: bool,
    /// Cover-glass material name (see [`material_by_name`]).
    pub cover_glass_material: String,
    /// Cover-glass thickness (um); 0 for a bare sensor.
    pub cover_glass_thickness_um: f64,
    /// Air gap from the back of the cover glass to the pixel plane (um).
    pub cover_to_pixels_um: f64,
    /// Pixel pitch (um), used for sampling checks of images on the sensor.
    pub pixel_pitch_um: f64,
    /// Active area of the sensor `[width, height]` (um), centred on the lens axis: where stray
    /// light through the aperture face counts against the image. Optional; without it the
    /// stray-light figures are given for the image circle only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub active_area_um: Option<[f64; 2]>,
}

/// Materials a recipe may name for substrate and cover glass.
pub const SYSTEM_MATERIALS: &[&str] = &["fused_silica"];

/// Look up a recipe material name.
pub fn material_by_name(file: &Path, key: &str, name: &str) -> Result<Material> {
    match name {
        "fused_silica" => Ok(Material::fused_silica()),
        other => Err(Error::input(
            file,
            key,
            format!(
                "unknown material `{other}` (allowed: {})",
                SYSTEM_MATERIALS.join(", ")
            ),
        )),
    }
}

impl System {
    /// Range checks of every key.
    pub fn validate(&self, file: &Path) -> Result<()> {
        let o = &self.optics;
        check_range(
            file,
            "optics.wavelength_um",
            o.wavelength_um,
            0.21,
            6.7,
            "0.21 to 6.7 um (fused-silica data)",
        )?;
        check_range(
            file,
            "optics.half_fov_deg",
            o.half_fov_deg,
            0.0,
            89.9,
            "0 <= half-FOV < 90 deg",
        )?;
        if !(o.na_eff > 0.0 && o.na_eff < 1.0) {
            return Err(Error::input(
                file,
                "optics.na_eff",
                format!("{} is out of range (allowed: 0 < NA < 1)", o.na_eff),
            ));
        }
        let ms = self.metasurface.diameter_um;
        check_range(
            file,
            "metasurface.diameter_um",
            ms,
            1.0,
            1.0e5,
            "1 um to 100 mm",
        )?;
        let ap = self.aperture.diameter_um;
        if !(ap > 0.0 && ap <= ms) {
            return Err(Error::input(
                file,
                "aperture.diameter_um",
                format!("{ap} is out of range (allowed: 0 < aperture <= metasurface.diameter_um = {ms})"),
            ));
        }
        material_by_name(file, "substrate.material", &self.substrate.material)?;
        check_range(
            file,
            "substrate.thickness_um",
            self.substrate.thickness_um,
            1.0,
            1.0e5,
            "1 um to 100 mm",
        )?;
        let s = &self.sensor;
        check_range(
            file,
            "sensor.air_gap_um",
            s.air_gap_um,
            1.0,
            1.0e5,
            "1 um to 100 mm",
        )?;
        material_by_name(file, "sensor.cover_glass_material", &s.cover_glass_material)?;
        check_range(
            file,
            "sensor.cover_glass_thickness_um",
            s.cover_glass_thickness_um,
            0.0,
            1.0e4,
            "0 to 10 mm",
        )?;
        check_range(
            file,
            "sensor.cover_to_pixels_um",
            s.cover_to_pixels_um,
            0.0,
            1.0e4,
            "0 to 10 mm",
        )?;
        check_range(
            file,
            "sensor.pixel_pitch_um",
            s.pixel_pitch_um,
            0.1,
            100.0,
            "0.1 to 100 um",
        )?;
        if let Some(a) = s.active_area_um {
            for (k, v) in ["width", "height"].iter().zip(a) {
                check_range(
                    file,
                    &format!("sensor.active_area_um ({k})"),
                    v,
                    1.0,
                    1.0e6,
                    "1 um to 1 m",
                )?;
            }
        }
        Ok(())
    }

    /// Substrate material (validated names only).
    pub fn substrate_material(&self) -> Material {
        material_by_name(Path::new(""), "", &self.substrate.material).expect("validated")
    }

    /// Cover-glass material (validated names only).
    pub fn cover_glass_material(&self) -> Material {
        material_by_name(Path::new(""), "", &self.sensor.cover_glass_material).expect("validated")
    }

    /// Airy radius 0.61 lambda / NA at the design wavelength (um), of the recipe's NA
    /// (`optics.na_eff`, the design's target). The design stage judges its spots against the
    /// Airy radius of the NA it traces instead (`design.json` `airy_radius_um`).
    pub fn airy_radius_um(&self) -> f64 {
        0.61 * self.optics.wavelength_um / self.optics.na_eff
    }

    /// Distance from the metasurface to the pixel plane for a given air gap (um).
    pub fn sensor_distance_um(&self, air_gap_um: f64) -> f64 {
        air_gap_um + self.sensor.cover_glass_thickness_um + self.sensor.cover_to_pixels_um
    }
}

/// Who a stage works for: the recipe's name and version (written into reports and mask
/// labels) and its file (named in error messages about the recipe's keys). Stages take the
/// [`System`], their own options and this, never the whole recipe.
#[derive(Debug, Clone, Copy)]
pub struct Origin<'a> {
    pub name: &'a str,
    pub version: &'a str,
    pub file: &'a Path,
}
