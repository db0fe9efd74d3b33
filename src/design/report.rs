//! The types of `design.json`: the optimised phase (in the [`EvenPhase`] shape), the sensor
//! position, per-field spot figures, footprints and incidence angles, the sampling check, the
//! pupil sampling with its convergence, and the merit.

use super::analysis::{Footprint, IncidenceRow, Sampling};
use super::optimise::Seed;
use super::penalty::{PenaltyOutcome, SamplingPenalty};
use super::pupil::PupilDensity;
use super::EvenPhase;
use serde::{Deserialize, Serialize};

/// The whole of `design.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignReport {
    /// Recipe name.
    pub recipe: String,
    /// Recipe version.
    pub version: String,
    /// Design wavelength (um).
    pub wavelength_um: f64,
    /// The metasurface diameter designed over (um): later stages refuse the file for a recipe
    /// of another size.
    #[serde(default)]
    pub metasurface_diameter_um: f64,
    /// The recipe's `optics.na_eff`: the NA the optimiser holds when the air gap is free.
    pub na_target: f64,
    /// Whether the optimiser held `na_target` (it does when the air gap is free; with the gap
    /// fixed the focus sets the NA and `na_traced` is what it came to).
    pub na_target_held: bool,
    /// The NA the traced lens has: n sin u of the on-axis marginal ray (through the stop's
    /// edge) at the pixels.
    pub na_traced: f64,
    /// Airy radius 0.61 lambda / na_traced (um): what the spots are judged against.
    pub airy_radius_um: f64,
    /// Substrate index at the wavelength.
    pub substrate_index: f64,
    /// Cover-glass index at the wavelength.
    pub cover_glass_index: f64,
    /// Air gap metasurface to cover glass (um), optimised or fixed.
    pub air_gap_um: f64,
    /// Whether the optimiser chose the air gap.
    pub air_gap_optimised: bool,
    /// Metasurface to pixel plane (um).
    pub sensor_distance_um: f64,
    /// The phase profile.
    pub phase: EvenPhase,
    /// Per reported field.
    pub fields: Vec<FieldReport>,
    /// Largest local deflection over radii rays hit (direction-cosine units).
    pub max_local_deflection: f64,
    /// Smallest radius rays hit where the deflection exceeds lambda / (2 p) (um), or null.
    pub aliased_radius_um: Option<f64>,
    /// The sampling check in full.
    pub sampling: Sampling,
    /// Incidence angle in the substrate by radius on the metasurface.
    pub local_incidence: LocalIncidence,
    /// Pupil sampling of the merit and its convergence.
    pub pupil: PupilReport,
    /// The merit and the optimiser's account.
    pub merit: MeritReport,
    /// Figures written beside design.json (file names).
    pub plots: Vec<String>,
    /// The definitions of the figures above.
    pub definitions: Definitions,
}

/// Definitions printed beside the numbers (BRIEF: every figure carries its definition).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Definitions {
    pub na_traced: String,
    pub airy_radius: String,
    pub rms_spot: String,
    pub image_height: String,
    pub chief_ray: String,
    pub local_deflection: String,
    pub aliased_radius: String,
    pub incidence: String,
}

impl Default for Definitions {
    fn default() -> Self {
        Definitions {
            na_traced: "n sin u at the pixels of the on-axis ray through the stop's edge; it \
                        crosses the substrate parallel to the axis, so it equals the phase's \
                        deflection (lambda / 2 pi) |dphi/dr| at the stop radius, which the \
                        optimiser holds at na_target (a_1 solved from the other \
                        coefficients) when na_target_held"
                .into(),
            airy_radius: "0.61 lambda / na_traced (the lens's own NA, not the recipe's)".into(),
            rms_spot: "sqrt of the area-weighted mean squared distance of the rays on the pixel \
                       plane from their weighted centroid (pupil sampling in `pupil`)"
                .into(),
            image_height: "|x| of the spot centroid on the pixel plane; fields tilt towards +x \
                           (s_x = sin theta) and for this front-stop lens the image lands at \
                           positive x, on the same side as the chief ray's crossing of the \
                           metasurface"
                .into(),
            chief_ray: "the ray through the centre of the aperture stop; chief_ray_hit_um is \
                        its x on the metasurface, chief_ray_image_um its (signed) x on the \
                        pixel plane"
                .into(),
            local_deflection: "(lambda / 2 pi) |d phi / d r| in direction-cosine units: the \
                               change of n s_t at the metasurface (generalised Snell's law)"
                .into(),
            aliased_radius: "smallest radius rays cross where the local deflection exceeds \
                             lambda / (2 p), i.e. |grad phi| > pi / p (fewer than 2 lattice \
                             sites per 2 pi); null if none"
                .into(),
            incidence: "angle of the ray to the axis in the substrate where it meets the \
                        metasurface"
                .into(),
        }
    }
}

/// One reported field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FieldReport {
    /// Field angle in air (deg).
    pub angle_deg: f64,
    /// RMS spot radius about the centroid on the pixel plane (um).
    pub rms_spot_um: f64,
    /// Airy radius 0.61 lambda / na_traced (um).
    pub airy_radius_um: f64,
    /// |x| of the spot centroid on the pixel plane (um).
    pub image_height_um: f64,
    /// x of the chief ray (stop centre) on the metasurface (um).
    pub chief_ray_hit_um: f64,
    /// x of the chief ray on the pixel plane (um).
    pub chief_ray_image_um: f64,
    /// Where the field's rays cross the metasurface.
    pub footprint: Option<Footprint>,
    /// Mean incidence angle of the field's rays in the substrate at the metasurface (deg).
    pub mean_incidence_deg: f64,
    /// Rays of the merit's pupil sampling lost on the way (outside the metasurface,
    /// evanescent).
    pub lost_rays: usize,
}

/// The incidence table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalIncidence {
    /// How the table is made.
    pub definition: String,
    /// Bin width (um).
    pub step_um: f64,
    /// Fields whose rays enter the table (deg).
    pub fields_deg: Vec<f64>,
    /// Rows from r = 0 to the metasurface radius.
    pub rows: Vec<IncidenceRow>,
}

/// Pupil sampling and its convergence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PupilReport {
    /// How the stop is sampled.
    pub scheme: String,
    /// The density used.
    pub density: PupilDensity,
    /// Rays per field.
    pub rays_per_field: usize,
    /// RMS of the final design at increasing densities.
    pub convergence: Vec<ConvergenceRow>,
}

/// RMS of the final design at one pupil density.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConvergenceRow {
    /// Density.
    pub density: PupilDensity,
    /// RMS per reported field (um), in field order.
    pub rms_spot_um: Vec<f64>,
    /// Largest relative difference from the densest row.
    pub max_rel_diff_from_densest: f64,
}

/// The merit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeritReport {
    /// What is minimised.
    pub definition: String,
    /// Its final value (um^2): spot term plus sampling term.
    pub value_um2: f64,
    /// The spot term, sum over the merit's fields of RMS^2 (um^2).
    pub spot_term_um2: f64,
    /// The sampling-penalty term (um^2; 0 when the penalty is off or satisfied).
    pub sampling_term_um2: f64,
    /// The sampling penalty's settings.
    pub sampling_penalty: SamplingPenalty,
    /// Whether the penalised design was kept, and why.
    pub sampling_penalty_outcome: PenaltyOutcome,
    /// Fields it sums over (deg).
    pub fields_deg: Vec<f64>,
    /// The optimiser's seed.
    pub seed: Seed,
    /// Outer iterations of the optimisation that produced the reported design (the
    /// penalised stage when the penalty is applied).
    pub iterations: usize,
    /// Residual evaluations of that optimisation.
    pub evaluations: usize,
    /// Whether a stopping rule other than the iteration limit ended the run.
    pub converged: bool,
}
