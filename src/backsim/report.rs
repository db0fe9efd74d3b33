//! The types of `mtf.json`: per field and wavelength the figures of merit with their
//! definitions, the sampling chosen, the post source and the USAF contrast at the centre.

use super::engine::{PowerBudget, Sampling};
use super::mtf::EffectivePupil;
use serde::{Deserialize, Serialize};

/// The whole of `mtf.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BacksimReport {
    pub recipe: String,
    pub version: String,
    /// Where the posts came from.
    pub post_source: String,
    /// The PDK library used (material key and file).
    pub library: String,
    /// The PDK folder, library and its sha256 (absent for the synthetic library and in
    /// reports written before it was recorded).
    #[serde(default)]
    pub pdk: Option<crate::pdk::PdkRecord>,
    /// The sampling chosen automatically.
    pub sampling: Sampling,
    /// Polarisation rule.
    pub polarisation: String,
    /// What each post's sample stands for (`cell` or `point`, with its definition; empty in
    /// reports written before the cell model, which were point samples).
    #[serde(default)]
    pub cell_model: String,
    /// Where the exit into air was evaluated (empty in reports written before the choice).
    #[serde(default)]
    pub exit_model: String,
    /// Distance of the point source in front of the aperture face (mm); null for an object
    /// at infinity (the plane wave; also in reports written before finite distances).
    #[serde(default)]
    pub object_distance_mm: Option<f64>,
    pub fields: Vec<FieldResult>,
    pub usaf: UsafResult,
    /// Warnings (also printed by the CLI).
    pub warnings: Vec<String>,
    pub definitions: Definitions,
}

/// One field at one wavelength.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FieldResult {
    pub angle_deg: f64,
    pub wavelength_nm: f64,
    /// Strehl against the power the posts transmit: post loss (1 - |t|^2) is NOT in it (see the
    /// definitions). `strehl` in reports written before the rename.
    #[serde(alias = "strehl")]
    pub strehl_excl_post_loss: f64,
    /// Strehl against the power through the front aperture: post loss and every other loss are
    /// in it. `strehl_aperture` in reports written before the rename; 0 in reports written
    /// before it was recorded.
    #[serde(default, alias = "strehl_aperture")]
    pub strehl_incl_post_loss: f64,
    pub efficiency: f64,
    /// Interpolated half-maximum width of the cut through the peak along x (um; 0 in reports
    /// written before it, which had `fwhm_um`, a count of samples above half maximum).
    #[serde(default)]
    pub fwhm_tangential_um: f64,
    /// The same along y (um).
    #[serde(default)]
    pub fwhm_sagittal_um: f64,
    /// sqrt(fwhm_tangential_um x fwhm_sagittal_um) (um): the FWHM the efficiency's disc uses.
    #[serde(default)]
    pub fwhm_geomean_um: f64,
    pub image_height_um: f64,
    pub miss_fraction: f64,
    pub mtf_tangential: Vec<[f64; 2]>,
    pub mtf_sagittal: Vec<[f64; 2]>,
    pub diffraction_limit: DiffractionLimit,
    pub mtf50_tangential_cycles_per_mm: Option<f64>,
    pub mtf50_sagittal_cycles_per_mm: Option<f64>,
    /// Incidence angle in the substrate (deg), used for the PDK lookup.
    pub incidence_deg: f64,
    /// Chief-ray hit on the metasurface (um), the centre of the window.
    pub chief_ray_hit_um: f64,
    /// Image x predicted before the run (window centre on the sensor, um).
    pub predicted_image_um: f64,
    /// Fractions of the aperture power.
    pub power: PowerBudget,
    /// Files written for this case (relative to the output folder).
    pub files: Vec<String>,
    /// Where the PSF file's samples lie on the pixel plane (absent in reports written before
    /// it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub psf_window: Option<PsfWindow>,
    /// The map of the light beyond the PSF window's reach (`psf/stray_*.npy`): where its bins
    /// lie and its total (absent in reports written before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stray: Option<LandingGeometry>,
    /// Light through the aperture face's clear areas besides the stop (the mark windows) at
    /// this field: unfocused, outside the power budget above (which is the stop's). Absent
    /// where the masks have no `aperture.gds` or in reports written before it was traced.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aperture_face: Option<ApertureFaceLight>,
}

/// What the aperture face's clear areas besides the stop send to the pixels at one field
/// (`crate::straylight::field_light`: geometric optics through the stack, a collimated beam).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ApertureFaceLight {
    /// Clear areas besides the stop.
    pub clear_areas: usize,
    /// Their clear area as a fraction of the stop's.
    pub area_vs_stop: f64,
    /// Their power landing on the sensor's active area, as a fraction of the power the stop
    /// takes (absent when the recipe gives no active area).
    pub sensor_power_vs_stop: Option<f64>,
    /// Their power landing in the image circle, as a fraction of the power the stop takes.
    pub image_circle_power_vs_stop: f64,
    /// Centre of their light on the pixel plane (um), where any lands.
    pub centroid_um: Option<[f64; 2]>,
}

/// The PSF file's grid: `m` x `m` samples (row-major `[y][x]`) at `pitch_um`, sample
/// `(m / 2, m / 2)` at `centre_um` (x, y on the pixel plane, um); x is tangential (the plane
/// of the field tilt). `power` = sum of the samples x pitch^2 (`power.psf_window` x
/// `power.aperture`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PsfWindow {
    pub m: usize,
    pub pitch_um: f64,
    pub centre_um: [f64; 2],
    pub power: f64,
}

/// A landing map's bins: `nx` x `ny` (row-major `[y][x]`) of `bin_um`, bin (0, 0) from
/// (`x0_um`, `y0_um`); power per bin in the PSF's units x um^2, each plane-wave component of the
/// field after the metasurface placed where its direction carries the beam's centre (the
/// metasurface window's centre plus its walk through the gap and the cover): right for light
/// that leaves unfocused (the zero order, wide scattering), a directional histogram for
/// focused light. The stray map holds only the components the band limit drops (beyond the
/// PSF window's reach: `power.sensor_cut` x `power.aperture`); `power` = the map's sum.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LandingGeometry {
    pub bin_um: f64,
    pub x0_um: f64,
    pub y0_um: f64,
    pub nx: usize,
    pub ny: usize,
    pub power: f64,
}

/// The diffraction limit of the field's effective pupil.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DiffractionLimit {
    pub pupil: EffectivePupil,
    pub cutoff_tangential_cycles_per_mm: f64,
    pub cutoff_sagittal_cycles_per_mm: f64,
    pub mtf_tangential: Vec<[f64; 2]>,
    pub mtf_sagittal: Vec<[f64; 2]>,
}

/// USAF 1951 contrast through the on-axis PSF.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UsafResult {
    pub group: i32,
    pub element: i32,
    pub lp_per_mm: f64,
    pub line_width_um: f64,
    pub wavelength_nm: f64,
    pub contrast_vertical: f64,
    pub contrast_horizontal: f64,
    pub criterion: f64,
    pub pass: bool,
}

/// Definitions printed beside the numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Definitions {
    pub psf: String,
    pub mtf: String,
    pub diffraction_limit: String,
    #[serde(alias = "strehl")]
    pub strehl_excl_post_loss: String,
    #[serde(default, alias = "strehl_aperture")]
    pub strehl_incl_post_loss: String,
    pub fwhm: String,
    pub efficiency: String,
    pub miss_fraction: String,
    pub image_height: String,
    pub usaf: String,
    pub model: String,
}

impl Default for Definitions {
    fn default() -> Self {
        Definitions {
            psf: "intensity |u|^2 on the pixel plane (unit-amplitude incident plane wave; with object_distance_mm D the spherical wave (R0 / R) exp(i k (R - R0)) of a point at x = -D tan(theta), D in front of the aperture face, unit amplitude at the aperture centre, the sensor left where it focuses a distant object), TE and TM averaged, in a +-psf_half_width window around the predicted image point".into(),
            mtf: "|FT of the line-spread function| normalised at 0, from the PSF window; tangential along x (plane of the field tilt), sagittal along y; [cycles_per_mm, value]".into(),
            diffraction_limit: "(2/pi)[acos s - s sqrt(1-s^2)], s = v/v_c, v_c = 2 NA/lambda with NA_t, NA_s the half-spreads of the air direction cosines s_x, s_y of the rays from the aperture's shadow on the metasurface to the image point".into(),
            strehl_excl_post_loss: "PSF peak (3x3 paraboloid) / (P_t pi NA_t NA_s / lambda^2), P_t the power transmitted by the posts: post loss (1 - |t|^2, power.post_loss) is NOT in this Strehl; the light the posts transmit but scatter out of focus, including the cells' higher orders, is".into(),
            strehl_incl_post_loss: "PSF peak / (P_aperture pi NA_t NA_s / lambda^2), P_aperture the power through the front aperture: post loss IS in this Strehl, with every other loss (higher orders, scattering, cuts); strehl_incl_post_loss / strehl_excl_post_loss = P_t / P_aperture".into(),
            fwhm: "fwhm_tangential_um, fwhm_sagittal_um: full width at half maximum (half of the refined peak) of the cuts through the refined peak along x (tangential) and y (sagittal), the cut taken at the peak's sub-sample offset (quadratic across the three nearest rows or columns) and each half-maximum crossing located on the cubic through the four samples around it; fwhm_geomean_um = sqrt(tangential x sagittal); a cut that does not fall to half maximum inside the PSF window ends at its edge (a lower bound). Airy pattern: 0.5145 lambda / NA = 1.029 lambda / (2 NA). Before these fields, fwhm_um was 2 sqrt(A / pi), A the area of the samples above half maximum, which moved in steps of whole samples".into(),
            efficiency: "power within a disc of radius 3 x fwhm_geomean_um around the PSF peak / power through the front aperture (BRIEF; radius 3 x FWHM)".into(),
            miss_fraction: "1 - efficiency; its parts are in `power` (substrate cut, outside region, post loss, sensor cut = light landing beyond the PSF window's reach, evanescent); zero_order is the undiffracted (specular) part of the transmitted light, the central bright speckle of the seed".into(),
            image_height: "x of the PSF centroid within 3 FWHM of the peak on the pixel plane (um)".into(),
            usaf: "contrast (I_max - I_min)/(I_max + I_min) of a USAF 1951 three-bar element (bars w = 1/(2R), length 5w) imaged through the on-axis PSF at the first wavelength; I_max mean at the bar centres, I_min at the gap centres".into(),
            model: "scalar band-limited angular spectrum (Matsushima 2009) with shifted windows (Matsushima 2010) through substrate, air gap, cover glass; metasurface in the local periodic approximation from the PDK zero-order transmission at the plane wave's substrate incidence angle; Fresnel losses at the aperture face and cover glass, multiple reflections, near-field coupling of unlike neighbours and vector effects neglected".into(),
        }
    }
}
