//! Figures of a PSF: the peak (3x3 paraboloid refinement), the FWHM (diameter of the disc with
//! the area where I > I_peak / 2, i.e. the equivalent-area FWHM), the power in a disc around
//! the peak (focusing efficiency: radius 3 x FWHM over the power through the front aperture,
//! BRIEF's definition), the centroid, and the coarse map of where the light lands on the
//! sensor (each plane-wave component of the field after the metasurface placed where its ray
//! lands).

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
    let area = psf.intensity.iter().filter(|&&v| v > half).count() as f64 * psf.pitch_um.powi(2);
    let fwhm = 2.0 * (area / std::f64::consts::PI).sqrt();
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
        fwhm_um: fwhm,
        centroid_x_um: if sw > 0.0 { sx / sw } else { px },
    }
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

/// Accumulate the transposed spectrum `spec_t` of a field on `grid` into a landing map: the
/// component (fx, fy) lands at (cx + x_G, cy + y_G). Components evanescent in a layer are
/// skipped. `w` weights the power (polarisation average).
pub fn accumulate_landing(
    grid: &Grid,
    spec_t: &[Complex64],
    layers: &[Layer],
    wavelength_um: f64,
    w: f64,
    cells: Option<(&[f64], &[f64])>,
    map: &mut LandingMap,
) {
    let n = grid.n;
    let norm = w * grid.pitch_um.powi(2) / (n * n) as f64;
    for kx in 0..n {
        let fx = grid.freq(kx);
        for ky in 0..n {
            let fy = grid.freq(ky);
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
            let bx = ((grid.cx_um + x - map.x0_um) / map.bin_um).floor();
            let by = ((grid.cy_um + y - map.y0_um) / map.bin_um).floor();
            let bx = (bx.max(0.0) as usize).min(map.nx - 1);
            let by = (by.max(0.0) as usize).min(map.ny - 1);
            map.power[by * map.nx + bx] += p * norm;
        }
    }
}
