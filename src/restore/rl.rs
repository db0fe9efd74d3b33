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
//! The total-variation variant (Dey et al. 2006, "Richardson-Lucy algorithm with total
//! variation regularization for 3D confocal microscope deconvolution"): the update's
//! denominator becomes H^T 1 - lambda div(grad x / |grad x|), the step of the Poisson likelihood
//! plus lambda TV(x). The TV term's gradient is scale-free (unit vectors), so lambda is
//! dimensionless; Dey et al. use 0.002, the default here. The denominator is kept above a
//! tenth of H^T 1 so no step divides by zero or flips sign. Flux is then kept only to
//! O(lambda).
//!
//! Read noise and quantisation: the capture is not Poisson where it is dark, and the plain
//! ratio y / H x blows up where the model is near zero and the noise is not. The shifted
//! Poisson model (Snyder, Hammoud and White 1993) treats y + s as Poisson with mean H x + s,
//! s the read-out variance in counts (`offset`; 0: plain Richardson-Lucy).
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

/// Total-variation regularisation of a square image `width` a side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tv {
    pub lambda: f64,
    pub width: usize,
}

/// div(grad x / |grad x|) on a `w x w` image: forward differences, the divergence by backward
/// differences (its adjoint), |grad x| smoothed by eps (relative to the image's mean).
pub fn tv_divergence(x: &[f64], w: usize) -> Vec<f64> {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n.max(1) as f64;
    let eps = (1e-3 * mean.abs()).max(f64::MIN_POSITIVE);
    let mut gx = vec![0.0; n];
    let mut gy = vec![0.0; n];
    for j in 0..w {
        for i in 0..w {
            let p = j * w + i;
            let dx = if i + 1 < w { x[p + 1] - x[p] } else { 0.0 };
            let dy = if j + 1 < w { x[p + w] - x[p] } else { 0.0 };
            let m = (dx * dx + dy * dy + eps * eps).sqrt();
            gx[p] = dx / m;
            gy[p] = dy / m;
        }
    }
    let mut d = vec![0.0; n];
    for j in 0..w {
        for i in 0..w {
            let p = j * w + i;
            let ax = if i > 0 { gx[p] - gx[p - 1] } else { gx[p] };
            let ay = if j > 0 { gy[p] - gy[p - w] } else { gy[p] };
            d[p] = ax + ay;
        }
    }
    d
}

/// Options of a Richardson-Lucy run.
#[derive(Debug, Clone, PartialEq)]
pub struct RlOptions {
    /// Total-variation regularisation (`None`: plain Richardson-Lucy).
    pub tv: Option<Tv>,
    pub max_iterations: usize,
    /// The shifted-Poisson offset s (same units as the capture; 0: none).
    pub offset: f64,
    /// Noise variance per pixel for the discrepancy stop (`None`: run `max_iterations`).
    pub noise_var: Option<Vec<f64>>,
}

impl Default for RlOptions {
    fn default() -> Self {
        RlOptions {
            tv: None,
            max_iterations: 200,
            offset: 0.0,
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
    if let Some(tv) = o.tv {
        if tv.width * tv.width != n || !(tv.lambda.is_finite() && tv.lambda >= 0.0) {
            return Err(Error::input(
                "richardson-lucy tv",
                format!("lambda {} on {} x {}", tv.lambda, tv.width, tv.width),
                format!("allowed: lambda >= 0 on the {n}-pixel square image"),
            ));
        }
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
            .map(|(&a, &b)| {
                let d = b.max(0.0) + o.offset;
                if d > 0.0 {
                    (a + o.offset) / d
                } else {
                    0.0
                }
            })
            .collect();
        let c = blur.adjoint(&ratio);
        match o.tv {
            None => {
                for ((v, c), w) in x.iter_mut().zip(&c).zip(&norm) {
                    *v = if *w > 0.0 { (*v * c / w).max(0.0) } else { 0.0 };
                }
            }
            Some(tv) => {
                let div = tv_divergence(&x, tv.width);
                for (((v, c), w), d) in x.iter_mut().zip(&c).zip(&norm).zip(&div) {
                    let den = (w - tv.lambda * d).max(0.1 * w);
                    *v = if *w > 0.0 {
                        (*v * c / den).max(0.0)
                    } else {
                        0.0
                    };
                }
            }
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
