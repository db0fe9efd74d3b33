//! The design problem handed to the optimiser: the scaled parameter vector (phase coefficients
//! in deflection units `a_i / (k R)`, and the air gap in units of 100 um when it is free), the
//! two seeds, and the run of Levenberg–Marquardt on the merit.

use super::analysis::{coverage, coverage_fields, footprint};
use super::lm::{minimise, LmResult};
use super::merit::{residuals, spots};
use super::pupil::{rings, PupilPoint};
use super::system::LensSystem;
use super::{DesignOptions, EvenPhase};
use crate::error::{Error, Result};
use crate::progress::Progress;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Scale of the air-gap parameter (um per unit).
const GAP_SCALE_UM: f64 = 100.0;

/// How the optimiser is started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Seed {
    /// One-term quadratic lens `-k r^2 / (2 f)` focusing on axis on the pixels (paraxially),
    /// at the recipe's air gap.
    Quadratic,
    /// Least-squares fit of the hyperbolic lens of the same focal length to the polynomial,
    /// at an air gap 10 % longer than the recipe's.
    Hyperbolic,
}

/// Mapping between (phase, air gap) and the optimiser's scaled vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Normalisation radius R (um).
    pub norm_radius_um: f64,
    /// Wavenumber in vacuum (rad/um).
    pub k: f64,
    /// Number of phase terms.
    pub terms: usize,
    /// Whether the air gap is a parameter.
    pub gap_free: bool,
    /// The air gap when it is fixed (um).
    pub fixed_gap_um: f64,
}

impl Params {
    /// Number of scalar parameters.
    pub fn len(&self) -> usize {
        self.terms + usize::from(self.gap_free)
    }

    /// Whether there are no parameters (never: at least one phase term).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Scaled vector of a design.
    pub fn to_vector(&self, phase: &EvenPhase, gap_um: f64) -> DVector<f64> {
        let s = self.k * self.norm_radius_um;
        let mut v: Vec<f64> = (0..self.terms)
            .map(|i| phase.coefficients_rad.get(i).copied().unwrap_or(0.0) / s)
            .collect();
        if self.gap_free {
            v.push(gap_um / GAP_SCALE_UM);
        }
        DVector::from_vec(v)
    }

    /// Design of a scaled vector.
    pub fn from_vector(&self, x: &DVector<f64>) -> (EvenPhase, f64) {
        let s = self.k * self.norm_radius_um;
        let phase = EvenPhase {
            norm_radius_um: self.norm_radius_um,
            coefficients_rad: (0..self.terms).map(|i| x[i] * s).collect(),
        };
        let gap = if self.gap_free {
            x[self.terms] * GAP_SCALE_UM
        } else {
            self.fixed_gap_um
        };
        (phase, gap)
    }
}

/// The starting design of a seed.
pub fn seed_design(sys: &LensSystem, p: &Params, seed: Seed) -> (EvenPhase, f64) {
    let gap = match (seed, p.gap_free) {
        (Seed::Hyperbolic, true) => 1.1 * sys.air_gap_um,
        _ => sys.air_gap_um,
    };
    let f = sys.with_air_gap(gap).reduced_sensor_distance_um();
    let r0 = p.norm_radius_um;
    let mut c = vec![0.0; p.terms];
    match seed {
        Seed::Quadratic => c[0] = -p.k * r0 * r0 / (2.0 * f),
        Seed::Hyperbolic => {
            // Fit the deflection -r / sqrt(r^2 + f^2) with the basis 2i u^(2i-1), u = r / R.
            let m = 200;
            let a = DMatrix::from_fn(m, p.terms, |row, i| {
                let u = (row as f64 + 0.5) / m as f64;
                2.0 * (i + 1) as f64 * u.powi(2 * i as i32 + 1)
            });
            let b = DVector::from_fn(m, |row, _| {
                let r = (row as f64 + 0.5) / m as f64 * r0;
                -r / (r * r + f * f).sqrt()
            });
            let sol = a.svd(true, true).solve(&b, 1e-14).unwrap_or_else(|_| {
                let mut z = DVector::zeros(p.terms);
                z[0] = -r0 / (2.0 * f);
                z
            });
            for (i, ci) in c.iter_mut().enumerate() {
                *ci = sol[i] * p.k * r0;
            }
        }
    }
    (
        EvenPhase {
            norm_radius_um: r0,
            coefficients_rad: c,
        },
        gap,
    )
}

/// An optimised design.
#[derive(Debug, Clone, PartialEq)]
pub struct Optimum {
    /// The phase.
    pub phase: EvenPhase,
    /// The air gap (um).
    pub air_gap_um: f64,
    /// The optimiser's account.
    pub lm: LmResult,
}

/// The parametrisation of a recipe's design problem.
pub fn params(sys: &LensSystem, opts: &DesignOptions, gap_free: bool) -> Params {
    Params {
        norm_radius_um: sys.metasurface_radius_um,
        k: 2.0 * PI / sys.wavelength_um,
        terms: opts.phase_terms,
        gap_free,
        fixed_gap_um: sys.air_gap_um,
    }
}

/// Minimise the merit over `fields_deg` from a starting design.
pub fn optimise_from(
    sys: &LensSystem,
    p: &Params,
    start: (&EvenPhase, f64),
    fields_deg: &[f64],
    opts: &DesignOptions,
    progress: &Progress,
) -> Result<Optimum> {
    let pupil: Vec<PupilPoint> = rings(sys.stop_radius_um, opts.pupil);
    let pen = opts.sampling_penalty;
    let limit = sys.wavelength_um / (2.0 * opts.lattice_pitch_um);
    // Where rays cross the metasurface does not depend on the phase or the gap.
    let r_max = coverage(
        sys,
        start.0,
        &coverage_fields(fields_deg.iter().copied().fold(0.0, f64::max)),
    )
    .iter()
    .filter_map(|c| footprint(c))
    .map(|f| f.r_max_um)
    .fold(0.0, f64::max);
    let f = |x: &DVector<f64>| {
        let (phase, gap) = p.from_vector(x);
        if gap.is_nan() || gap <= 0.0 {
            return None;
        }
        let r = residuals(&sys.with_air_gap(gap), &phase, fields_deg, &pupil)?;
        if !pen.is_active() {
            return Some(r);
        }
        let extra: Vec<f64> = pen
            .residuals(&phase, sys.wavelength_um, limit, r_max)
            .collect();
        Some(DVector::from_iterator(
            r.len() + extra.len(),
            r.iter().copied().chain(extra),
        ))
    };
    let x0 = p.to_vector(start.0, start.1);
    if start.1.is_nan() || start.1 <= 0.0 {
        return Err(Error::numerical(
            "design",
            format!("the starting air gap {} um is not positive", start.1),
        ));
    }
    let start_sys = sys.with_air_gap(start.1);
    for s in spots(&start_sys, start.0, fields_deg, &pupil) {
        if let Some(cause) = s.lost.first() {
            return Err(Error::numerical(
                "design",
                format!(
                    "at the starting point {} of {} rays of the {} deg field are lost ({}); \
                     check the metasurface diameter, substrate thickness and air gap",
                    s.lost.len(),
                    pupil.len(),
                    s.angle_deg,
                    cause.describe()
                ),
            ));
        }
    }
    progress.set_len(opts.optimiser.max_iterations as u64);
    let lm = minimise(&f, &x0, &opts.optimiser, |_, _| progress.inc(1))?;
    let (phase, air_gap_um) = p.from_vector(&lm.x);
    Ok(Optimum {
        phase,
        air_gap_um,
        lm,
    })
}

/// Minimise the merit from one of the seeds.
pub fn optimise(
    sys: &LensSystem,
    p: &Params,
    seed: Seed,
    fields_deg: &[f64],
    opts: &DesignOptions,
    progress: &Progress,
) -> Result<Optimum> {
    let (phase, gap) = seed_design(sys, p, seed);
    optimise_from(sys, p, (&phase, gap), fields_deg, opts, progress)
}
