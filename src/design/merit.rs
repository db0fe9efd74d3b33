//! Spot statistics and the merit. The RMS spot radius of a field is taken about the field's
//! weighted centroid on the pixel plane; the merit is the unweighted sum over the optimisation
//! fields of RMS^2, written as a residual vector whose squared norm is that sum.

use super::profile::PhaseProfile;
use super::pupil::PupilPoint;
use super::system::LensSystem;
use super::trace::{field_direction, trace, Lost, RayPath};
use nalgebra::{DVector, Vector2};
use rayon::prelude::*;

/// The traced bundle of one field.
#[derive(Debug, Clone, PartialEq)]
pub struct Spot {
    /// Field angle in air (deg).
    pub angle_deg: f64,
    /// Rays that reached the pixel plane, with their pupil weights.
    pub rays: Vec<(RayPath, f64)>,
    /// Rays lost on the way, by cause.
    pub lost: Vec<Lost>,
    /// Weighted centroid on the pixel plane (um).
    pub centroid: Vector2<f64>,
    /// Weighted RMS distance from the centroid (um).
    pub rms_um: f64,
}

/// Trace one field through every pupil point.
pub fn spot(
    sys: &LensSystem,
    phase: &dyn PhaseProfile,
    angle_deg: f64,
    pupil: &[PupilPoint],
) -> Spot {
    let dir = field_direction(angle_deg);
    let mut rays = Vec::with_capacity(pupil.len());
    let mut lost = Vec::new();
    for p in pupil {
        match trace(sys, phase, dir, p.xy) {
            Ok(path) => rays.push((path, p.weight)),
            Err(l) => lost.push(l),
        }
    }
    let w: f64 = rays.iter().map(|r| r.1).sum();
    let (centroid, rms_um) = if w > 0.0 {
        let c = rays
            .iter()
            .fold(Vector2::zeros(), |acc, (r, wt)| acc + r.image * *wt)
            / w;
        let m2: f64 = rays
            .iter()
            .map(|(r, wt)| wt * (r.image - c).norm_squared())
            .sum::<f64>()
            / w;
        (c, m2.sqrt())
    } else {
        (Vector2::new(f64::NAN, f64::NAN), f64::NAN)
    };
    Spot {
        angle_deg,
        rays,
        lost,
        centroid,
        rms_um,
    }
}

/// Spots of several fields, traced in parallel, returned in field order.
pub fn spots(
    sys: &LensSystem,
    phase: &dyn PhaseProfile,
    fields_deg: &[f64],
    pupil: &[PupilPoint],
) -> Vec<Spot> {
    fields_deg
        .par_iter()
        .map(|&a| spot(sys, phase, a, pupil))
        .collect()
}

/// The merit residuals: for each field and ray, `sqrt(w / W) (p - c)` (x and y), so that the
/// squared norm is `sum_fields RMS^2`. `None` if any ray is lost (the optimiser then rejects
/// the step).
pub fn residuals(
    sys: &LensSystem,
    phase: &dyn PhaseProfile,
    fields_deg: &[f64],
    pupil: &[PupilPoint],
) -> Option<DVector<f64>> {
    let spots = spots(sys, phase, fields_deg, pupil);
    let mut out = Vec::with_capacity(2 * fields_deg.len() * pupil.len());
    for s in &spots {
        if !s.lost.is_empty() {
            return None;
        }
        let w: f64 = s.rays.iter().map(|r| r.1).sum();
        for (r, wt) in &s.rays {
            let d = (r.image - s.centroid) * (wt / w).sqrt();
            out.push(d.x);
            out.push(d.y);
        }
    }
    Some(DVector::from_vec(out))
}
