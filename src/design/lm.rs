//! Damped least squares (Levenberg–Marquardt with Marquardt's diagonal scaling) for a residual
//! function of a few parameters, with a central finite-difference Jacobian. A trial point at
//! which the residuals are undefined (a ray lost) is treated like an uphill step.

use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Stopping rules and steps of the optimiser.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LmOptions {
    /// Maximum number of Jacobian evaluations (outer iterations).
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the merit by less than this fraction.
    pub rel_tolerance: f64,
    /// Finite-difference step of the (scaled) parameters.
    pub fd_step: f64,
    /// Initial damping relative to diag(J^T J).
    pub initial_damping: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            max_iterations: 200,
            rel_tolerance: 1e-10,
            fd_step: 1e-6,
            initial_damping: 1e-3,
        }
    }
}

/// What the optimiser returns.
#[derive(Debug, Clone, PartialEq)]
pub struct LmResult {
    /// Final parameters.
    pub x: DVector<f64>,
    /// Final merit (squared norm of the residuals).
    pub merit: f64,
    /// Outer iterations (Jacobians) used.
    pub iterations: usize,
    /// Residual evaluations used (Jacobian columns included).
    pub evaluations: usize,
    /// True if a stopping rule other than the iteration limit ended the run.
    pub converged: bool,
}

/// Minimise `|f(x)|^2` from `x0`. `on_iter(iteration, merit)` is called after each outer
/// iteration (for progress reporting).
pub fn minimise<F>(
    f: &F,
    x0: &DVector<f64>,
    opts: &LmOptions,
    mut on_iter: impl FnMut(usize, f64),
) -> Result<LmResult>
where
    F: Fn(&DVector<f64>) -> Option<DVector<f64>> + Sync,
{
    let mut x = x0.clone();
    let mut r = f(&x).ok_or_else(|| {
        Error::numerical("design", "the starting point loses rays (no valid merit)")
    })?;
    let mut merit = r.norm_squared();
    let mut evaluations = 1;
    let mut lambda = opts.initial_damping;
    let mut converged = false;
    let mut iterations = 0;
    let n = x.len();
    while iterations < opts.max_iterations {
        iterations += 1;
        let h = opts.fd_step;
        let cols: Vec<Option<DVector<f64>>> = (0..n)
            .into_par_iter()
            .map(|j| {
                let mut xp = x.clone();
                xp[j] += h;
                let mut xm = x.clone();
                xm[j] -= h;
                match (f(&xp), f(&xm)) {
                    (Some(a), Some(b)) => Some((a - b) / (2.0 * h)),
                    (Some(a), None) => Some((a - &r) / h),
                    (None, Some(b)) => Some((&r - b) / h),
                    (None, None) => None,
                }
            })
            .collect();
        evaluations += 2 * n;
        let mut jac = DMatrix::zeros(r.len(), n);
        for (j, c) in cols.into_iter().enumerate() {
            let c = c.ok_or_else(|| {
                Error::numerical("design", "rays are lost on both sides of a parameter")
            })?;
            jac.set_column(j, &c);
        }
        let jtj = jac.transpose() * &jac;
        let g = jac.transpose() * &r;
        let mut accepted = false;
        while lambda < 1e16 {
            let mut a = jtj.clone();
            for i in 0..n {
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-300);
            }
            let Some(chol) = a.cholesky() else {
                lambda *= 4.0;
                continue;
            };
            let step = -chol.solve(&g);
            let xt = &x + &step;
            evaluations += 1;
            match f(&xt) {
                Some(rt) if rt.norm_squared() < merit => {
                    let mt = rt.norm_squared();
                    let gain = (merit - mt) / merit;
                    x = xt;
                    r = rt;
                    merit = mt;
                    lambda = (lambda / 3.0).max(1e-12);
                    accepted = true;
                    if gain < opts.rel_tolerance {
                        converged = true;
                    }
                    break;
                }
                _ => lambda *= 4.0,
            }
        }
        on_iter(iterations, merit);
        if !accepted {
            // No downhill step even with heavy damping: a (numerically) stationary point.
            converged = true;
        }
        if converged {
            break;
        }
    }
    Ok(LmResult {
        x,
        merit,
        iterations,
        evaluations,
        converged,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rosenbrock_reaches_its_minimum() {
        let f = |x: &DVector<f64>| {
            Some(DVector::from_vec(vec![
                10.0 * (x[1] - x[0] * x[0]),
                1.0 - x[0],
            ]))
        };
        let res = minimise(
            &f,
            &DVector::from_vec(vec![-1.2, 1.0]),
            &LmOptions::default(),
            |_, _| {},
        )
        .unwrap();
        assert!(
            (res.x[0] - 1.0).abs() < 1e-6 && (res.x[1] - 1.0).abs() < 1e-6,
            "{res:?}"
        );
    }
}
