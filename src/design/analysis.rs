//! Figures of a finished design that later stages need: where each field's rays cross the
//! metasurface (footprints, incidence angles), the local deflection against the lattice's
//! sampling limit over the radii rays actually hit, and the table of incidence angle by radius.

use super::pupil::{rim, square_grid};
use super::system::LensSystem;
use super::trace::{field_direction, trace, RayPath};
use super::EvenPhase;
use nalgebra::Vector2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Where a field's rays cross the metasurface.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Footprint {
    /// Smallest x (um).
    pub x_min_um: f64,
    /// Largest x (um).
    pub x_max_um: f64,
    /// Largest |y| (um).
    pub y_half_width_um: f64,
    /// Smallest radius (um).
    pub r_min_um: f64,
    /// Largest radius (um).
    pub r_max_um: f64,
}

/// The rays of one field used for footprints and incidence statistics: a square grid across
/// the stop plus its rim (lost rays dropped).
pub fn footprint_rays(sys: &LensSystem, phase: &EvenPhase, angle_deg: f64) -> Vec<RayPath> {
    let dir = field_direction(angle_deg);
    let r = sys.stop_radius_um;
    square_grid(r, 41)
        .into_iter()
        .map(|p| p.xy)
        .chain(rim(r, 128))
        .filter_map(|xy| trace(sys, phase, dir, xy).ok())
        .collect()
}

/// Footprint of a set of rays (None if empty).
pub fn footprint(rays: &[RayPath]) -> Option<Footprint> {
    if rays.is_empty() {
        return None;
    }
    let mut f = Footprint {
        x_min_um: f64::INFINITY,
        x_max_um: f64::NEG_INFINITY,
        y_half_width_um: 0.0,
        r_min_um: f64::INFINITY,
        r_max_um: 0.0,
    };
    for p in rays {
        let m: Vector2<f64> = p.metasurface;
        f.x_min_um = f.x_min_um.min(m.x);
        f.x_max_um = f.x_max_um.max(m.x);
        f.y_half_width_um = f.y_half_width_um.max(m.y.abs());
        f.r_min_um = f.r_min_um.min(m.norm());
        f.r_max_um = f.r_max_um.max(m.norm());
    }
    // A bundle is convex and mirror-symmetric about y = 0: it covers the axis when it
    // straddles x = 0 (a finite grid would miss r = 0 itself).
    if f.x_min_um < 0.0 && f.x_max_um > 0.0 {
        f.r_min_um = 0.0;
    }
    Some(f)
}

/// Dense field grid used for the ray-coverage figures: 0 to `half_fov_deg` in 1 deg steps
/// (and the end point).
pub fn coverage_fields(half_fov_deg: f64) -> Vec<f64> {
    let n = half_fov_deg.floor() as usize;
    let mut f: Vec<f64> = (0..=n).map(|i| i as f64).collect();
    if half_fov_deg - n as f64 > 1e-9 {
        f.push(half_fov_deg);
    }
    f
}

/// Local deflection `(lambda / 2 pi) |d phi / d r|` in direction-cosine units.
pub fn deflection(phase: &EvenPhase, wavelength_um: f64, r_um: f64) -> f64 {
    wavelength_um / (2.0 * PI) * phase.dphase_dr(r_um).abs()
}

/// Sampling of the phase by the lattice over the radii rays hit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sampling {
    /// Lattice pitch p (um).
    pub lattice_pitch_um: f64,
    /// The limit lambda / (2 p) (direction-cosine units).
    pub deflection_limit: f64,
    /// Largest local deflection over radii rays hit.
    pub max_local_deflection: f64,
    /// Radius of that maximum (um).
    pub max_deflection_radius_um: f64,
    /// Smallest radius rays hit where the deflection exceeds the limit (um), or null.
    pub aliased_radius_um: Option<f64>,
    /// Radius intervals [r_min, r_max] (um) that rays hit, merged over all fields.
    pub ray_radii_um: Vec<[f64; 2]>,
}

/// Merge intervals (sorted by start).
fn merge(mut iv: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    iv.sort_by(|a, b| a[0].total_cmp(&b[0]));
    let mut out: Vec<[f64; 2]> = Vec::new();
    for i in iv {
        match out.last_mut() {
            Some(last) if i[0] <= last[1] => last[1] = last[1].max(i[1]),
            _ => out.push(i),
        }
    }
    out
}

/// Deflection against the sampling limit over the radii in `footprints`.
pub fn sampling(
    phase: &EvenPhase,
    wavelength_um: f64,
    lattice_pitch_um: f64,
    footprints: &[Footprint],
) -> Sampling {
    let limit = wavelength_um / (2.0 * lattice_pitch_um);
    let radii = merge(
        footprints
            .iter()
            .map(|f| [f.r_min_um, f.r_max_um])
            .collect(),
    );
    let d = |r: f64| deflection(phase, wavelength_um, r);
    let (mut best, mut best_r) = (0.0, 0.0);
    let mut aliased: Option<f64> = None;
    let step = 0.05;
    for iv in &radii {
        let n = ((iv[1] - iv[0]) / step).ceil().max(1.0) as usize;
        let mut prev = iv[0];
        for i in 0..=n {
            let r = iv[0] + (iv[1] - iv[0]) * i as f64 / n as f64;
            let v = d(r);
            if v > best {
                best = v;
                best_r = r;
            }
            if aliased.is_none() && v > limit {
                // Bisect the crossing between the previous sample and this one.
                let (mut lo, mut hi) = (prev, r);
                if i == 0 || d(lo) > limit {
                    aliased = Some(r);
                } else {
                    for _ in 0..60 {
                        let mid = 0.5 * (lo + hi);
                        if d(mid) > limit {
                            hi = mid;
                        } else {
                            lo = mid;
                        }
                    }
                    aliased = Some(hi);
                }
            }
            prev = r;
        }
    }
    Sampling {
        lattice_pitch_um,
        deflection_limit: limit,
        max_local_deflection: best,
        max_deflection_radius_um: best_r,
        aliased_radius_um: aliased,
        ray_radii_um: radii,
    }
}

/// One row of the incidence table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IncidenceRow {
    /// Centre of the radial bin (um).
    pub radius_um: f64,
    /// Rays crossing the bin (all coverage fields).
    pub rays: usize,
    /// Largest incidence angle in the substrate (deg), or null if no ray crosses.
    pub max_deg: Option<f64>,
    /// Ray-weighted mean incidence angle in the substrate (deg), or null.
    pub mean_deg: Option<f64>,
}

/// Incidence angle in the substrate by radius on the metasurface, over every ray of every
/// coverage field (each field carrying the same grid of rays, i.e. fields weighted equally).
/// Bins are `[r - step/2, r + step/2)` around `r = 0, step, ..., R`.
pub fn local_incidence(
    per_field: &[Vec<RayPath>],
    radius_um: f64,
    step_um: f64,
) -> Vec<IncidenceRow> {
    let nb = (radius_um / step_um).floor() as usize + 1;
    let mut count = vec![0usize; nb];
    let mut sum = vec![0.0f64; nb];
    let mut max = vec![f64::NEG_INFINITY; nb];
    for rays in per_field {
        for p in rays {
            let b = (p.metasurface.norm() / step_um + 0.5).floor() as usize;
            if b < nb {
                let a = p.incidence_rad.to_degrees();
                count[b] += 1;
                sum[b] += a;
                max[b] = max[b].max(a);
            }
        }
    }
    (0..nb)
        .map(|b| IncidenceRow {
            radius_um: b as f64 * step_um,
            rays: count[b],
            max_deg: (count[b] > 0).then_some(max[b]),
            mean_deg: (count[b] > 0).then(|| sum[b] / count[b] as f64),
        })
        .collect()
}

/// Footprint rays of every field, traced in parallel, in field order.
pub fn coverage(sys: &LensSystem, phase: &EvenPhase, fields_deg: &[f64]) -> Vec<Vec<RayPath>> {
    fields_deg
        .par_iter()
        .map(|&a| footprint_rays(sys, phase, a))
        .collect()
}
