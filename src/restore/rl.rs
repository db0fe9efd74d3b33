//! Richardson-Lucy deconvolution (Richardson 1972, Lucy 1974): the multiplicative update
//!
//! x <- x * H^T(y / H x) / H^T 1,
//!
//! the expectation-maximisation step of the Poisson likelihood of the capture y under the
//! blur H. It keeps x >= 0, never lowers the likelihood, and (H^T 1 = 1 for a kernel of unit
//! sum on a periodic grid) keeps the flux: sum x = sum y after every step. The blur is a
//! [`Blur`], so a space-variant forward model (the renderer's low-rank or ring method) plugs
//! in where the shift-invariant [`Convolution`] stands today.
//!
//! Stopping without the ground truth: the discrepancy principle (Morozov 1966): stop at the
//! first iterate whose residual sum (y - H x)^2 / var is at most the number of pixels, i.e.
//! the model explains the capture to its noise and no further (further iterations fit the
//! noise). `max_iterations` bounds the work either way.

use super::wiener::Wiener;
use crate::error::{Error, Result};

/// A linear blur and its adjoint on images of `len()` values.
pub trait Blur {
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    fn forward(&self, x: &[f64]) -> Vec<f64>;
    fn adjoint(&self, y: &[f64]) -> Vec<f64>;
}

/// Periodic convolution with one kernel on an `s x s` grid (the Wiener plan's spectrum and
/// FFT, applied as it stands and conjugated).
pub struct Convolution {
    w: Wiener,
}

impl Convolution {
    /// `kernel`: `side x side`, odd, centred, row-major.
    pub fn new(kernel: &[f64], side: usize, s: usize) -> Result<Self> {
        Ok(Convolution {
            w: Wiener::new(kernel, side, s)?,
        })
    }
}

impl Blur for Convolution {
    fn len(&self) -> usize {
        self.w.s * self.w.s
    }
    fn forward(&self, x: &[f64]) -> Vec<f64> {
        self.w.filtered(x, |_, _, h| h)
    }
    fn adjoint(&self, y: &[f64]) -> Vec<f64> {
        self.w.filtered(y, |_, _, h| h.conj())
    }
}

/// Options of a Richardson-Lucy run.
#[derive(Debug, Clone, PartialEq)]
pub struct RlOptions {
    pub max_iterations: usize,
    /// Noise variance per pixel for the discrepancy stop (`None`: run `max_iterations`).
    pub noise_var: Option<Vec<f64>>,
}

impl Default for RlOptions {
    fn default() -> Self {
        RlOptions {
            max_iterations: 200,
            noise_var: None,
        }
    }
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RlReport {
    pub iterations: usize,
    /// True when the discrepancy principle stopped it (false: `max_iterations`).
    pub by_discrepancy: bool,
    /// sum (y - H x)^2 / var per pixel at the end (NaN-free; 0 without a noise model).
    pub discrepancy: f64,
}

/// Richardson-Lucy from a flat start (the capture's mean) on `y` (values >= 0).
pub fn richardson_lucy(y: &[f64], blur: &dyn Blur, o: &RlOptions) -> Result<(Vec<f64>, RlReport)> {
    let n = blur.len();
    if y.len() != n || y.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
        return Err(Error::input(
            "richardson-lucy capture",
            format!("{} values", y.len()),
            format!("allowed: {n} finite values >= 0"),
        ));
    }
    if let Some(v) = &o.noise_var {
        if v.len() != n || v.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
            return Err(Error::input(
                "richardson-lucy noise variance",
                format!("{} values", v.len()),
                format!("allowed: {n} finite variances > 0"),
            ));
        }
    }
    let mean = y.iter().sum::<f64>() / n as f64;
    let mut x = vec![mean.max(f64::MIN_POSITIVE); n];
    let norm = blur.adjoint(&vec![1.0; n]);
    let discrepancy = |hx: &[f64]| -> f64 {
        o.noise_var.as_ref().map_or(0.0, |v| {
            y.iter()
                .zip(hx)
                .zip(v)
                .map(|((a, b), s)| (a - b) * (a - b) / s)
                .sum::<f64>()
                / n as f64
        })
    };
    let mut hx = blur.forward(&x);
    for it in 0..o.max_iterations {
        let d = discrepancy(&hx);
        if o.noise_var.is_some() && d <= 1.0 {
            return Ok((
                x,
                RlReport {
                    iterations: it,
                    by_discrepancy: true,
                    discrepancy: d,
                },
            ));
        }
        let ratio: Vec<f64> = y
            .iter()
            .zip(&hx)
            .map(|(&a, &b)| if b > 0.0 { a / b } else { 0.0 })
            .collect();
        let c = blur.adjoint(&ratio);
        for ((v, c), w) in x.iter_mut().zip(&c).zip(&norm) {
            *v = if *w > 0.0 { (*v * c / w).max(0.0) } else { 0.0 };
        }
        hx = blur.forward(&x);
    }
    let d = discrepancy(&hx);
    Ok((
        x,
        RlReport {
            iterations: o.max_iterations,
            by_discrepancy: false,
            discrepancy: d,
        },
    ))
}
