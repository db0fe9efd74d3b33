//! The design problem handed to the optimiser: the scaled parameter vector (phase coefficients
//! in deflection units `a_i / (k R)`, and the air gap in units of 100 um when it is free), the
//! NA it holds, the two seeds, and the run of Levenberg–Marquardt on the merit.
//!
//! The NA target is an exact equality, not a weighted residual. The on-axis ray through the
//! stop's edge (radius `r_s`) crosses the planar substrate parallel to the axis and meets the
//! metasurface at `r_s`; there generalised Snell gives it the transverse direction cosine
//! `D(r_s) = (lambda / 2 pi) dphi/dr (r_s)`, which the planar air gap and cover glass keep, so
//! its n sin u at the pixels (the traced NA) is `|D(r_s)| = |sum_i x_i 2i (r_s/R)^(2i-1)|` in
//! the scaled coefficients `x_i`: linear in the phase and independent of the air gap. Holding
//! `D(r_s) = -NA` therefore removes one parameter: `x_1` is solved from the others, every
//! point the optimiser tries has the target NA to rounding, and no weight trades the NA against
//! the spots. The air gap (when free) then moves the pixels to where that lens focuses.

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
    /// One-term quadratic lens `-k r^2 / (2 f)` at the recipe's air gap: with an NA held, of
    /// the focal length that gives that NA (`f = r_s / NA`), else focusing on axis on the
    /// pixels (paraxially).
    Quadratic,
    /// Least-squares fit of the hyperbolic lens to the polynomial (with an NA held, of the
    /// focal length whose marginal ray has that NA, else of the quadratic's), at an air gap
    /// 10 % longer than the recipe's.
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
    /// The NA held exactly, if any: `x_1` is then solved from the other coefficients.
    pub na_hold: Option<NaHold>,
}

/// An NA the design holds: the on-axis ray through the stop's edge leaves the metasurface with
/// transverse direction cosine `-na` (a converging lens), so its n sin u at the pixels is `na`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NaHold {
    /// Stop radius r_s (um): where the on-axis marginal ray meets the metasurface.
    pub stop_radius_um: f64,
    /// The NA held.
    pub na: f64,
}

impl Params {
    /// Number of scalar parameters.
    pub fn len(&self) -> usize {
        self.free_terms() + usize::from(self.gap_free)
    }

    /// Whether there are no parameters (only a one-term phase held at its NA, gap fixed).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Index of the first phase coefficient that is a parameter (1 when `x_1` is solved).
    fn first_free(&self) -> usize {
        usize::from(self.na_hold.is_some())
    }

    /// Number of phase coefficients that are parameters.
    fn free_terms(&self) -> usize {
        self.terms.saturating_sub(self.first_free())
    }

    /// Scaled vector of a design (with an NA held, `a_1` is not in it: [`Params::from_vector`]
    /// solves it, so a round trip projects a design onto the NA).
    pub fn to_vector(&self, phase: &EvenPhase, gap_um: f64) -> DVector<f64> {
        let s = self.k * self.norm_radius_um;
        let mut v: Vec<f64> = (self.first_free()..self.terms)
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
        let f0 = self.first_free();
        let mut scaled: Vec<f64> = (0..self.terms)
            .map(|i| if i < f0 { 0.0 } else { x[i - f0] })
            .collect();
        if let (Some(h), Some(_)) = (self.na_hold, scaled.first()) {
            // D(r_s) = sum_i x_i 2i u^(2i-1), u = r_s / R (i from 1): solve D(r_s) = -NA for x_1.
            let u = h.stop_radius_um / self.norm_radius_um;
            let rest: f64 = scaled
                .iter()
                .enumerate()
                .skip(1)
                .map(|(i, xi)| xi * 2.0 * (i + 1) as f64 * u.powi(2 * i as i32 + 1))
                .sum();
            scaled[0] = (-h.na - rest) / (2.0 * u);
        }
        let phase = EvenPhase {
            norm_radius_um: self.norm_radius_um,
            coefficients_rad: scaled.iter().map(|xi| xi * s).collect(),
        };
        let gap = if self.gap_free {
            x[self.free_terms()] * GAP_SCALE_UM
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
    // The focal length: the one whose lens has the held NA at the stop's edge (D(r) = r / f for
    // the quadratic, sin u = r / sqrt(r^2 + f^2) for the hyperbolic), else the one focusing on
    // the pixels at the starting gap (paraxially).
    let f = match (p.na_hold, seed) {
        (Some(h), Seed::Quadratic) => h.stop_radius_um / h.na,
        (Some(h), Seed::Hyperbolic) => h.stop_radius_um * (1.0 - h.na * h.na).sqrt() / h.na,
        (None, _) => sys.with_air_gap(gap).reduced_sensor_distance_um(),
    };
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

/// The parametrisation of a recipe's design problem; `na_target` (n sin u of the on-axis
/// marginal ray at the pixels) is held exactly when given.
pub fn params(
    sys: &LensSystem,
    opts: &DesignOptions,
    gap_free: bool,
    na_target: Option<f64>,
) -> Params {
    Params {
        norm_radius_um: sys.metasurface_radius_um,
        k: 2.0 * PI / sys.wavelength_um,
        terms: opts.phase_terms,
        gap_free,
        fixed_gap_um: sys.air_gap_um,
        na_hold: na_target.map(|na| NaHold {
            stop_radius_um: sys.stop_radius_um,
            na,
        }),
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
    if start.1.is_nan() || start.1 <= 0.0 {
        return Err(Error::numerical(
            "design",
            format!("the starting air gap {} um is not positive", start.1),
        ));
    }
    // The start as the optimiser sees it (with an NA held, projected onto it).
    let x0 = p.to_vector(start.0, start.1);
    let (phase0, gap0) = p.from_vector(&x0);
    let start_sys = sys.with_air_gap(gap0);
    for s in spots(&start_sys, &phase0, fields_deg, &pupil) {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn p(hold: Option<f64>, gap_free: bool) -> Params {
        Params {
            norm_radius_um: 770.0,
            k: 2.0 * PI / 0.532,
            terms: 4,
            gap_free,
            fixed_gap_um: 450.0,
            na_hold: hold.map(|na| NaHold {
                stop_radius_um: 110.0,
                na,
            }),
        }
    }

    #[test]
    fn a_held_na_removes_one_parameter_and_fixes_the_stop_edge_deflection() {
        let free = p(None, true);
        let held = p(Some(0.167), true);
        assert_eq!(
            (free.len(), held.len(), p(Some(0.2), false).len()),
            (5, 4, 3)
        );
        let x = DVector::from_vec(vec![0.03, -0.01, 0.004, 5.6]);
        let (phase, gap) = held.from_vector(&x);
        assert_eq!(gap, 560.0);
        // (lambda / 2 pi) dphi/dr at the stop's edge is -NA, whatever the other coefficients.
        let d = 0.532 / (2.0 * PI) * phase.dphase_dr(110.0);
        assert!((d + 0.167).abs() < 1e-12, "{d}");
        // The free coefficients are the vector's; a round trip is the identity on the vector.
        assert!((phase.coefficients_rad[1] / (held.k * 770.0) - 0.03).abs() < 1e-15);
        assert!((held.to_vector(&phase, gap) - &x).norm() < 1e-12);
        // Without the hold every coefficient is a parameter and the deflection is free.
        let y = DVector::from_vec(vec![-0.5, 0.03, -0.01, 0.004, 5.6]);
        let (ph, _) = free.from_vector(&y);
        assert!((free.to_vector(&ph, 560.0) - &y).norm() < 1e-12);
        let d = 0.532 / (2.0 * PI) * ph.dphase_dr(110.0);
        assert!((d + 0.167).abs() > 0.01, "{d}");
    }
}
