//! Choosing the posts: `n` target phases `phi0 + 2 pi k / n`, `phi0` optimised, each matched by
//! the drawn diameter that minimises the expected complex field error under a fabrication
//! error of `+-fab_error` nm:
//!
//! `cost_k(d) = mean over delta in {-e, 0, +e} of |a(d + delta) - exp(i target_k)|^2`,
//!
//! with `a` the zero-order amplitude (`|a|^2` = power transmission). One number trades phase
//! error (`~ phase_err^2`), transmission (`~ (1 - sqrt T)^2`) and fabrication sensitivity
//! (`~ (dphi/dd e)^2`, which keeps posts out of steep resonant regions) in the units that
//! matter for a lens: lost and misdirected field.
//!
//! Angle-weighted: with `w_a` the fraction of the lens's area that sees incidence angle `a`
//! (`pdk/rules.toml [selection]`), the cost is `sum_a w_a cost_k,a(d)`, each angle's
//! amplitudes (TE and TM averaged in power) rotated by that angle's common phase `c_a` (the
//! phase of `sum_d a_a(d) conj(a_0(d))` over the sweep): a phase shared by every post at an
//! angle is not an error (the lookup picks the posts at each site's own angle), only how well
//! the seven cover the circle there is.

use super::sweep::{AngleSweep, SweepPoint};
use crate::error::{Error, Result};
use faer::c64;
use std::f64::consts::PI;

/// A chosen post with its figures of merit.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Chosen {
    /// Index into the sweep.
    pub index: usize,
    pub diameter_um: f64,
    /// Target phase (raw, before referencing to post 0).
    pub target_rad: f64,
    /// Wrapped `arg(a) - target`.
    pub phase_error_rad: f64,
    pub transmission: f64,
    pub dphase_dd_rad_per_nm: f64,
    /// The cost above.
    pub cost: f64,
}

/// Select `n` posts from `sweep`, candidates restricted to `[min_d, max_d]` (um) and to points
/// with `fab_error_steps` sweep steps on either side.
#[allow(clippy::too_many_arguments)]
pub fn select(
    sweep: &[SweepPoint],
    angles: &AngleSweep,
    weights: &[f64],
    n: usize,
    min_d: f64,
    max_d: f64,
    fab_error_steps: usize,
    step_nm: f64,
) -> Result<(f64, Vec<Chosen>)> {
    let e = fab_error_steps;
    let cands: Vec<usize> = (e..sweep.len().saturating_sub(e))
        .filter(|&i| {
            let d = sweep[i].diameter_um;
            d >= min_d - 1e-12 && d <= max_d + 1e-12
        })
        .collect();
    if cands.len() < n {
        return Err(Error::numerical(
            "pdk select",
            format!("only {} candidate diameters for {n} posts", cands.len()),
        ));
    }
    if weights.len() != angles.angles_deg.len() || angles.te.iter().any(|r| r.len() != sweep.len())
    {
        return Err(Error::numerical(
            "pdk select",
            format!(
                "{} weights for {} sweep angles",
                weights.len(),
                angles.angles_deg.len()
            ),
        ));
    }
    let wsum: f64 = weights.iter().sum();
    // Each angle's amplitudes (TE, TM) rotated by its common phase.
    let rotated: Vec<(f64, Vec<[c64; 2]>)> = (0..weights.len())
        .filter(|&a| weights[a] > 0.0)
        .map(|a| {
            let mut acc = c64::new(0.0, 0.0);
            for (d, pt) in sweep.iter().enumerate() {
                acc += (angles.te[a][d] + angles.tm[a][d]) * pt.amplitude.conj();
            }
            let rot = c64::from_polar(1.0, -acc.arg());
            let v = (0..sweep.len())
                .map(|d| [angles.te[a][d] * rot, angles.tm[a][d] * rot])
                .collect();
            (weights[a] / wsum, v)
        })
        .collect();
    let cost = |i: usize, target: f64| -> f64 {
        let t = c64::from_polar(1.0, target);
        let idx = if e == 0 {
            vec![i]
        } else {
            vec![i - e, i, i + e]
        };
        rotated
            .iter()
            .map(|(w, v)| {
                w * idx
                    .iter()
                    .map(|&j| 0.5 * ((v[j][0] - t).norm_sqr() + (v[j][1] - t).norm_sqr()))
                    .sum::<f64>()
                    / idx.len() as f64
            })
            .sum()
    };
    let steps = 2000usize;
    // (total cost, phi0, picks of (sweep index, target phase))
    type Best = (f64, f64, Vec<(usize, f64)>);
    let mut best: Option<Best> = None;
    for s in 0..steps {
        let phi0 = 2.0 * PI / n as f64 * s as f64 / steps as f64;
        let mut total = 0.0;
        let mut picks = Vec::with_capacity(n);
        for k in 0..n {
            let target = phi0 + 2.0 * PI * k as f64 / n as f64;
            let (bi, bc) = cands.iter().map(|&i| (i, cost(i, target))).fold(
                (usize::MAX, f64::INFINITY),
                |acc, x| if x.1 < acc.1 { x } else { acc },
            );
            total += bc;
            picks.push((bi, target));
        }
        if best.as_ref().is_none_or(|b| total < b.0) {
            best = Some((total, phi0, picks));
        }
    }
    let (_, phi0, picks) = best.expect("at least one phi0");
    let mut chosen: Vec<Chosen> = picks
        .into_iter()
        .map(|(i, target)| {
            let p = &sweep[i];
            let err = wrap(p.amplitude.arg() - target);
            let (lo, hi) = (i.saturating_sub(1), (i + 1).min(sweep.len() - 1));
            let slope = (sweep[hi].phase_rad - sweep[lo].phase_rad) / ((hi - lo) as f64 * step_nm);
            Chosen {
                index: i,
                diameter_um: p.diameter_um,
                target_rad: target,
                phase_error_rad: err,
                transmission: p.transmission,
                dphase_dd_rad_per_nm: slope,
                cost: cost(i, target),
            }
        })
        .collect();
    chosen.sort_by(|a, b| a.diameter_um.total_cmp(&b.diameter_um));
    Ok((phi0, chosen))
}

/// Wrap to `(-pi, pi]`.
pub fn wrap(x: f64) -> f64 {
    let y = x.rem_euclid(2.0 * PI);
    if y > PI {
        y - 2.0 * PI
    } else {
        y
    }
}
