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

use super::wiener::{Precision, Wiener};
use crate::error::{Error, Result};

/// A linear blur and its adjoint on images of `len()` values.
pub trait Blur {
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    fn forward(&self, x: &[f64]) -> Vec<f64>;
    fn adjoint(&self, y: &[f64]) -> Vec<f64>;
    /// [`Blur::forward`] into a buffer the caller keeps between calls.
    fn forward_into(&self, x: &[f64], out: &mut Vec<f64>) {
        *out = self.forward(x);
    }
    /// [`Blur::adjoint`] into a buffer the caller keeps between calls.
    fn adjoint_into(&self, y: &[f64], out: &mut Vec<f64>) {
        *out = self.adjoint(y);
    }
    /// H^T 1, the data weight of each pixel (a blur that knows it in closed form says so).
    fn adjoint_of_ones(&self) -> Vec<f64> {
        self.adjoint(&vec![1.0; self.len()])
    }
}

/// Periodic convolution with one kernel on an `s x s` grid (the Wiener plan's spectrum and
/// FFT, applied as it stands and conjugated).
pub struct Convolution {
    w: Wiener,
    /// The kernel's sum: H^T 1 at every pixel of the periodic grid.
    sum: f64,
}

impl Convolution {
    /// `kernel`: `side x side`, odd, centred, row-major; transforms in double precision.
    pub fn new(kernel: &[f64], side: usize, s: usize) -> Result<Self> {
        Self::with_precision(kernel, side, s, Precision::F64)
    }

    /// [`Convolution::new`] with the transforms in `precision`.
    pub fn with_precision(
        kernel: &[f64],
        side: usize,
        s: usize,
        precision: Precision,
    ) -> Result<Self> {
        Ok(Convolution {
            w: Wiener::with_precision(kernel, side, s, precision)?,
            sum: kernel.iter().sum(),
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
    fn forward_into(&self, x: &[f64], out: &mut Vec<f64>) {
        self.w.filtered_into(x, |_, _, h| h, out)
    }
    fn adjoint_into(&self, y: &[f64], out: &mut Vec<f64>) {
        self.w.filtered_into(y, |_, _, h| h.conj(), out)
    }
    fn adjoint_of_ones(&self) -> Vec<f64> {
        vec![self.sum; self.len()]
    }
}

/// Total-variation regularisation of a square image `width` a side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tv {
    pub lambda: f64,
    pub width: usize,
}

/// div(grad x / |grad x|) on each `w x w` plane of `x` (one or more planes, concatenated):
/// forward differences, the divergence by backward differences (its adjoint), |grad x|
/// smoothed by eps (relative to the plane's mean).
pub fn tv_divergence(x: &[f64], w: usize) -> Vec<f64> {
    if w == 0 || x.len() <= w * w {
        return tv_plane(x, w);
    }
    x.chunks(w * w).flat_map(|p| tv_plane(p, w)).collect()
}

fn tv_plane(x: &[f64], w: usize) -> Vec<f64> {
    let mean = x.iter().sum::<f64>() / x.len().max(1) as f64;
    tv_plane_eps(x, w, (1e-3 * mean.abs()).max(f64::MIN_POSITIVE))
}

fn tv_plane_eps(x: &[f64], w: usize, eps: f64) -> Vec<f64> {
    let n = x.len();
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

/// Lanes of the sums below: that many independent partial sums, added in a fixed order, so
/// the loop vectorises and every run gives the same bits.
const LANES: usize = 8;

/// sum (a - b)^2 w.
fn weighted_square_sum(a: &[f64], b: &[f64], w: &[f64]) -> f64 {
    let mut acc = [0.0; LANES];
    let (ca, cb, cw) = (
        a.chunks_exact(LANES),
        b.chunks_exact(LANES),
        w.chunks_exact(LANES),
    );
    let rest: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .zip(cw.remainder())
        .map(|((a, b), w)| (a - b) * (a - b) * w)
        .sum();
    for ((a, b), w) in ca.zip(cb).zip(cw) {
        for l in 0..LANES {
            let d = a[l] - b[l];
            acc[l] += d * d * w[l];
        }
    }
    acc.iter().sum::<f64>() + rest
}

/// The step g = next - p (into `g`) and its correlation with the last step: (sum g g_prev,
/// sum g_prev^2).
fn step_correlation(next: &[f64], p: &[f64], g_prev: &[f64], g: &mut [f64]) -> (f64, f64) {
    let (mut num, mut den) = ([0.0; LANES], [0.0; LANES]);
    let mut cg = g.chunks_exact_mut(LANES);
    let (cn, cp, cq) = (
        next.chunks_exact(LANES),
        p.chunks_exact(LANES),
        g_prev.chunks_exact(LANES),
    );
    let (rn, rp, rq) = (cn.remainder(), cp.remainder(), cq.remainder());
    for (((g, n), p), q) in (&mut cg).zip(cn).zip(cp).zip(cq) {
        for l in 0..LANES {
            g[l] = n[l] - p[l];
            num[l] += g[l] * q[l];
            den[l] += q[l] * q[l];
        }
    }
    let (mut rnum, mut rden) = (0.0, 0.0);
    for (((g, n), p), q) in cg.into_remainder().iter_mut().zip(rn).zip(rp).zip(rq) {
        *g = n - p;
        rnum += *g * q;
        rden += q * q;
    }
    (
        num.iter().sum::<f64>() + rnum,
        den.iter().sum::<f64>() + rden,
    )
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
    /// Biggs-Andrews vector extrapolation (same fixed points, fewer iterations).
    pub accelerate: bool,
    /// Stop also when the discrepancy falls by less than this share in an iteration while
    /// still above the noise (0: never): what is left is the model's mismatch with the
    /// capture, which more iterations only fit.
    pub stall: f64,
    /// The first iterate (`None`: flat, at the flux-conserving level). Richardson-Lucy never
    /// changes what the blur cannot see, so the start supplies it.
    pub start: Option<Vec<f64>>,
    /// White's (1994) damping threshold T, in noise standard deviations (`None`: none; needs
    /// `noise_var`): a pixel whose residual is well within T sigma is left nearly alone, so
    /// the flat parts of a scene do not fit their noise while the edges go on sharpening.
    pub damping: Option<f64>,
}

/// The exponent N of White's damping (his choice, 10: the update is off below about T sigma
/// and full above it).
const DAMPING_N: f64 = 10.0;

impl Default for RlOptions {
    fn default() -> Self {
        RlOptions {
            tv: None,
            max_iterations: 200,
            offset: 0.0,
            noise_var: None,
            accelerate: true,
            stall: 0.0,
            start: None,
            damping: None,
        }
    }
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RlReport {
    pub iterations: usize,
    /// True when the discrepancy principle stopped it (false: `max_iterations` or a stall).
    pub by_discrepancy: bool,
    /// True when the residual stalled above the noise ([`RlOptions::stall`]).
    pub by_stall: bool,
    /// sum (y - H x)^2 / var per pixel at the end (NaN-free; 0 without a noise model).
    pub discrepancy: f64,
    /// The share of the last update taken (1, or less where the discrepancy stop met the
    /// noise between two iterates).
    pub last_step: f64,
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
        if tv.width == 0
            || n % (tv.width * tv.width) != 0
            || !(tv.lambda.is_finite() && tv.lambda >= 0.0)
        {
            return Err(Error::input(
                "richardson-lucy tv",
                format!("lambda {} on {} x {}", tv.lambda, tv.width, tv.width),
                format!("allowed: lambda >= 0 on square planes that tile the {n} values"),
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
    let norm = blur.adjoint_of_ones();
    // 1 / H^T 1 (0 where the blur sees nothing), so the update multiplies.
    let inv_norm: Vec<f64> = norm
        .iter()
        .map(|&w| if w > 0.0 { 1.0 / w } else { 0.0 })
        .collect();
    // A flat start at the scale that conserves flux: sum H x = sum y (sum H 1 = sum H^T 1).
    let reach: f64 = norm.iter().sum();
    let start = if reach > 0.0 {
        y.iter().sum::<f64>() / reach
    } else {
        0.0
    };
    let mut x = match &o.start {
        Some(s0) if s0.len() == n && s0.iter().all(|v| v.is_finite()) => {
            let floor = 1e-3 * start.max(f64::MIN_POSITIVE);
            s0.iter().map(|v| v.max(floor)).collect()
        }
        _ => vec![start.max(f64::MIN_POSITIVE); n],
    };
    let inv_var: Option<Vec<f64>> = o
        .noise_var
        .as_ref()
        .map(|v| v.iter().map(|s| 1.0 / s).collect());
    let discrepancy = |hx: &[f64]| -> f64 {
        inv_var
            .as_ref()
            .map_or(0.0, |w| weighted_square_sum(y, hx, w) / n as f64)
    };
    // Biggs and Andrews (1997) vector extrapolation: each update starts from the point
    // p = x + alpha (x - x_prev) along the last step, alpha from the last two updates'
    // correlation (0 when they disagree; below 1). Each iteration still costs one forward and
    // one adjoint; the discrepancy is that of the point the update starts from.
    // The loop's buffers, kept and swapped, never reallocated: the point p and its blur hp,
    // the last point q and its blur hq (for the exact discrepancy stop), the ratio y / Hp and
    // its adjoint c, the update, and the last two steps.
    let mut x_prev = x.clone();
    let (mut p, mut hp) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let (mut q, mut hq) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let (mut ratio, mut c) = (vec![0.0; n], Vec::with_capacity(n));
    let mut next = Vec::with_capacity(n);
    let (mut g, mut g_prev) = (vec![0.0; n], vec![0.0; n]);
    let mut have_g_prev = false;
    let mut alpha = 0.0;
    let mut prev_d: Option<f64> = None;
    for it in 0..o.max_iterations {
        p.clear();
        if alpha > 0.0 {
            p.extend(
                x.iter()
                    .zip(&x_prev)
                    .map(|(a, b)| (a + alpha * (a - b)).max(0.0)),
            );
        } else {
            p.extend_from_slice(&x);
        }
        blur.forward_into(&p, &mut hp);
        let d = discrepancy(&hp);
        if o.noise_var.is_some() && d <= 1.0 {
            // The residual met the noise between the last two points: take the share beta of
            // the step between them at which it equals the noise exactly (H is linear, so the
            // discrepancy along the step is a quadratic in beta; a convex combination of two
            // non-negative points stays non-negative).
            let (mut est, mut hest, mut last_step) = (p, hp, 1.0);
            if let (Some(dq), Some(v)) = (prev_d, &o.noise_var) {
                if dq > 1.0 {
                    let (mut a, mut b) = (0.0, 0.0);
                    for (((yy, h0), h1), s) in y.iter().zip(&hq).zip(&hest).zip(v) {
                        let dlt = h1 - h0;
                        a += dlt * dlt / s;
                        b += (yy - h0) * dlt / s;
                    }
                    let (a, b) = (a / n as f64, b / n as f64);
                    let disc = b * b - a * (dq - 1.0);
                    if a > 0.0 && disc >= 0.0 {
                        let beta = ((b - disc.sqrt()) / a).clamp(0.0, 1.0);
                        for (e, q) in est.iter_mut().zip(&q) {
                            *e = q + beta * (*e - q);
                        }
                        for (h, q) in hest.iter_mut().zip(&hq) {
                            *h = q + beta * (*h - q);
                        }
                        last_step = beta;
                    }
                }
            }
            let d = discrepancy(&hest);
            return Ok((
                est,
                RlReport {
                    iterations: it,
                    by_discrepancy: true,
                    by_stall: false,
                    discrepancy: d,
                    last_step,
                },
            ));
        }
        if let (true, Some(dq)) = (o.stall > 0.0, prev_d) {
            if dq - d < o.stall * d {
                return Ok((
                    p,
                    RlReport {
                        iterations: it,
                        by_discrepancy: false,
                        by_stall: true,
                        discrepancy: d,
                        last_step: 1.0,
                    },
                ));
            }
        }
        match (o.damping, &o.noise_var) {
            (Some(t), Some(v)) => {
                // White (1994), eq. 10 with the Gaussian deviance (a - b)^2 / var for his
                // Poisson one: ratio = 1 + U^(N-1) (N - (N-1) U) (a - b) / b, U the deviance
                // over T^2 clamped at 1 (where it is 1 the plain ratio a / b).
                for (((r, &a), &b), &s) in ratio.iter_mut().zip(y).zip(&hp).zip(v) {
                    let d = b.max(0.0) + o.offset;
                    *r = if d > 0.0 {
                        let u = ((a - b) * (a - b) / (t * t * s)).min(1.0);
                        let f = u.powf(DAMPING_N - 1.0) * (DAMPING_N - (DAMPING_N - 1.0) * u);
                        1.0 + f * ((a + o.offset) / d - 1.0)
                    } else {
                        0.0
                    };
                }
            }
            _ => {
                // Branch-free, so it vectorises: a zero model gives a zero ratio.
                for ((r, &a), &b) in ratio.iter_mut().zip(y).zip(&hp) {
                    let d = b.max(0.0) + o.offset;
                    let q = (a + o.offset) / d;
                    *r = if d > 0.0 { q } else { 0.0 };
                }
            }
        }
        blur.adjoint_into(&ratio, &mut c);
        next.clear();
        match o.tv {
            None => {
                next.extend(
                    p.iter()
                        .zip(&c)
                        .zip(&inv_norm)
                        .map(|((v, c), w)| (v * c * w).max(0.0)),
                );
            }
            Some(tv) => {
                let div = tv_divergence(&p, tv.width);
                next.extend_from_slice(&p);
                for (((v, c), w), d) in next.iter_mut().zip(&c).zip(&norm).zip(&div) {
                    // The penalty relative to the pixel's own data weight H^T 1 (Dey et al.'s
                    // form for a unit-sum blur, where H^T 1 = 1): a vignetted pixel is not
                    // regularised harder than a bright one.
                    let d = tv.lambda * d;
                    let den = w * (1.0 - d).max(0.1);
                    *v = if *w > 0.0 {
                        (*v * c / den).max(0.0)
                    } else {
                        0.0
                    };
                }
            }
        }
        if o.accelerate {
            let (num, den) = step_correlation(&next, &p, &g_prev, &mut g);
            alpha = if have_g_prev {
                if den > 0.0 {
                    (num / den).clamp(0.0, 0.95)
                } else {
                    0.0
                }
            } else {
                0.0
            };
            std::mem::swap(&mut g, &mut g_prev);
            have_g_prev = true;
        }
        if o.noise_var.is_some() {
            std::mem::swap(&mut p, &mut q);
            std::mem::swap(&mut hp, &mut hq);
            prev_d = Some(d);
        }
        // x_prev <- x, x <- next (the old x_prev's buffer becomes the next update's).
        std::mem::swap(&mut x_prev, &mut x);
        std::mem::swap(&mut x, &mut next);
    }
    // The residual of the last iterate (only with a noise model; without one it is 0).
    let d = if o.noise_var.is_some() {
        discrepancy(&blur.forward(&x))
    } else {
        0.0
    };
    Ok((
        x,
        RlReport {
            iterations: o.max_iterations,
            by_discrepancy: false,
            by_stall: false,
            discrepancy: d,
            last_step: 1.0,
        },
    ))
}
