//! Figures of a PSF: the peak (3x3 paraboloid refinement), the FWHM (half-maximum width of the
//! tangential and sagittal cuts through the refined peak, each crossing found by cubic
//! interpolation between samples; see [`cut_fwhm`]), the power in a disc around the peak
//! (focusing efficiency: radius 3 x FWHM over the power through the front aperture, BRIEF's
//! definition), the centroid, and the coarse map of where the light lands on the sensor (each
//! plane-wave component of the field after the metasurface placed where its ray lands).

use super::propagate::bandlimit::walk;
use super::propagate::{Grid, Layer};
use super::psf::Psf;
use num_complex::Complex64;

/// Figures of one PSF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpotFigures {
    pub peak: f64,
    pub peak_x_um: f64,
    pub peak_y_um: f64,
    /// Interpolated half-maximum width of the cut along x (tangential) through the peak.
    pub fwhm_tangential_um: f64,
    /// The same along y (sagittal).
    pub fwhm_sagittal_um: f64,
    /// sqrt(tangential x sagittal): the diameter of the circle with the area of the ellipse of
    /// those axes (the disc radius of the efficiency is 3 x this).
    pub fwhm_um: f64,
    pub centroid_x_um: f64,
}

/// Peak, FWHM and centroid (within 3 FWHM of the peak).
pub fn spot_figures(psf: &Psf) -> SpotFigures {
    let m = psf.m;
    let (mut kbest, mut best) = (0, f64::NEG_INFINITY);
    for (k, &v) in psf.intensity.iter().enumerate() {
        if v > best {
            best = v;
            kbest = k;
        }
    }
    let (i, j) = (kbest % m, kbest / m);
    let at = |ii: usize, jj: usize| psf.intensity[jj * m + ii];
    let (mut dx, mut dy, mut peak) = (0.0, 0.0, best);
    if i > 0 && j > 0 && i + 1 < m && j + 1 < m {
        let (l, r, c) = (at(i - 1, j), at(i + 1, j), best);
        let (d, u) = (at(i, j - 1), at(i, j + 1));
        let ax = l - 2.0 * c + r;
        let ay = d - 2.0 * c + u;
        if ax < 0.0 && ay < 0.0 {
            dx = (0.5 * (l - r) / ax).clamp(-0.5, 0.5);
            dy = (0.5 * (d - u) / ay).clamp(-0.5, 0.5);
            peak = c - 0.25 * (l - r) * dx - 0.25 * (d - u) * dy;
        }
    }
    let half = 0.5 * peak;
    // The cut along x at the refined peak's y: each column quadratically interpolated across
    // rows j - 1, j, j + 1 to offset dy (and the same for the cut along y).
    let across =
        |a: f64, b: f64, c: f64, t: f64| b + 0.5 * t * (c - a) + 0.5 * t * t * (c - 2.0 * b + a);
    let cut_x: Vec<f64> = (0..m)
        .map(|ii| {
            if j > 0 && j + 1 < m {
                across(at(ii, j - 1), at(ii, j), at(ii, j + 1), dy)
            } else {
                at(ii, j)
            }
        })
        .collect();
    let cut_y: Vec<f64> = (0..m)
        .map(|jj| {
            if i > 0 && i + 1 < m {
                across(at(i - 1, jj), at(i, jj), at(i + 1, jj), dx)
            } else {
                at(i, jj)
            }
        })
        .collect();
    let fwhm_t = cut_fwhm(&cut_x, i, half) * psf.pitch_um;
    let fwhm_s = cut_fwhm(&cut_y, j, half) * psf.pitch_um;
    let fwhm = (fwhm_t * fwhm_s).sqrt();
    let (px, py) = (psf.x(i) + dx * psf.pitch_um, psf.y(j) + dy * psf.pitch_um);
    let r = 3.0 * fwhm;
    let (mut sw, mut sx) = (0.0, 0.0);
    for jj in 0..m {
        for ii in 0..m {
            let (x, y) = (psf.x(ii), psf.y(jj));
            if (x - px).hypot(y - py) <= r {
                let v = at(ii, jj);
                sw += v;
                sx += v * x;
            }
        }
    }
    SpotFigures {
        peak,
        peak_x_um: px,
        peak_y_um: py,
        fwhm_tangential_um: fwhm_t,
        fwhm_sagittal_um: fwhm_s,
        fwhm_um: fwhm,
        centroid_x_um: if sw > 0.0 { sx / sw } else { px },
    }
}

/// Width (in samples) of a cut above `half` around sample `k0`: from `k0` outward on each side to
/// the first sample at or below `half`, the crossing located on the cubic through the two
/// samples that bracket it and their outer neighbours (linear where a neighbour is beyond the
/// cut). A side that never falls to `half` ends at the last sample (the width is then a lower
/// bound: the spot is wider than the window).
pub fn cut_fwhm(cut: &[f64], k0: usize, half: f64) -> f64 {
    let side = |step: isize| -> f64 {
        let n = cut.len() as isize;
        let v = |k: isize| cut[k as usize];
        let mut k = k0 as isize;
        while k + step >= 0 && k + step < n && v(k + step) > half {
            k += step;
        }
        if k + step < 0 || k + step >= n {
            return k as f64;
        }
        // The crossing lies in (k, k + step]: values a > half >= b.
        let (a, b) = (v(k), v(k + step));
        let outer = (k - step, k + 2 * step);
        let s = if outer.0 >= 0 && outer.0 < n && outer.1 >= 0 && outer.1 < n {
            let (y0, y3) = (v(outer.0), v(outer.1));
            // Lagrange cubic through s = -1, 0, 1, 2, minus half; bisection on [0, 1] where it
            // changes sign (a - half > 0 >= b - half).
            let f = |s: f64| {
                -y0 * s * (s - 1.0) * (s - 2.0) / 6.0 + a * (s + 1.0) * (s - 1.0) * (s - 2.0) / 2.0
                    - b * (s + 1.0) * s * (s - 2.0) / 2.0
                    + y3 * (s + 1.0) * s * (s - 1.0) / 6.0
                    - half
            };
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if f(mid) > 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            0.5 * (lo + hi)
        } else if a > b {
            (a - half) / (a - b)
        } else {
            0.0
        };
        k as f64 + step as f64 * s
    };
    side(1) - side(-1)
}

/// The FWHM this module reported before the cuts: the diameter of the disc with the area of the
/// samples above `half` (sample count x pitch^2). Kept for the tests and the record: it moves
/// in steps of whole samples as the spot moves against the grid.
pub fn fwhm_sample_count_um(psf: &Psf, half: f64) -> f64 {
    let area = psf.intensity.iter().filter(|&&v| v > half).count() as f64 * psf.pitch_um.powi(2);
    2.0 * (area / std::f64::consts::PI).sqrt()
}

/// Power of the PSF inside a disc of `radius` about (x0, y0).
pub fn power_in_disc(psf: &Psf, x0: f64, y0: f64, radius: f64) -> f64 {
    let m = psf.m;
    let mut s = 0.0;
    for j in 0..m {
        for i in 0..m {
            if (psf.x(i) - x0).hypot(psf.y(j) - y0) <= radius {
                s += psf.intensity[j * m + i];
            }
        }
    }
    s * psf.pitch_um * psf.pitch_um
}

/// A coarse map of landing positions on the sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct LandingMap {
    pub bin_um: f64,
    pub x0_um: f64,
    pub y0_um: f64,
    pub nx: usize,
    pub ny: usize,
    /// Power per bin, row-major `[y][x]`.
    pub power: Vec<f64>,
}

/// A landing map to accumulate into and the spectral bins `(kx, ky)` it takes.
pub type LandingTarget<'a> = (&'a dyn Fn(usize, usize) -> bool, &'a mut LandingMap);

/// Accumulate the transposed spectrum `spec_t` of a field on `grid` into landing maps: the
/// component (fx, fy) lands at (cx + x_G, cy + y_G), walked once for every map that takes its
/// bin. Components evanescent in a layer are skipped. `w` weights the power (polarisation
/// average).
pub fn accumulate_landing(
    grid: &Grid,
    spec_t: &[Complex64],
    layers: &[Layer],
    wavelength_um: f64,
    w: f64,
    cells: Option<(&[f64], &[f64])>,
    targets: &mut [LandingTarget],
) {
    let n = grid.n;
    let norm = w * grid.pitch_um.powi(2) / (n * n) as f64;
    for kx in 0..n {
        let fx = grid.freq(kx);
        for ky in 0..n {
            let fy = grid.freq(ky);
            if !targets.iter().any(|(take, _)| take(kx, ky)) {
                continue;
            }
            let mut p = spec_t[kx * n + ky].norm_sqr();
            if let Some((cx, cy)) = cells {
                p *= (cx[kx] * cy[ky]).powi(2);
            }
            if p == 0.0 {
                continue;
            }
            let Some([x, y]) = walk(layers, wavelength_um, fx, fy) else {
                continue;
            };
            for (take, map) in targets.iter_mut() {
                if !take(kx, ky) {
                    continue;
                }
                let bx = ((grid.cx_um + x - map.x0_um) / map.bin_um).floor();
                let by = ((grid.cy_um + y - map.y0_um) / map.bin_um).floor();
                let bx = (bx.max(0.0) as usize).min(map.nx - 1);
                let by = (by.max(0.0) as usize).min(map.ny - 1);
                map.power[by * map.nx + bx] += p * norm;
            }
        }
    }
}
