//! The scene's power spectrum the Wiener restorers regularise with, fitted to the capture, not
//! set by hand: natural scenes have a power spectral density close to A / |f|^2 (Field 1987;
//! van der Schaaf and van Hateren 1996), here A / (|f|^2 + f0^2) with f0 one cycle per grid so
//! the mean stays finite. The capture's periodogram is |H|^2 P_x + sigma^2 per sample; A is
//! the median of (|Y|^2 / S^2 - sigma^2) (|f|^2 + f0^2) / |H|^2 over the frequencies where the
//! kernel passes at least half (|H| / |H(0)| >= 0.5), the signal stands at least twice above
//! the noise and |f| lies between 2 / S and 1/4 cycle per pixel. With no such frequency (a flat
//! or noise-only capture) A comes from the capture's variance.

use super::wiener::{frequency, Wiener};
use num_complex::Complex64;

/// A fitted power law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerLaw {
    pub amplitude: f64,
    /// f0 (cycles per sample).
    pub f0: f64,
    /// Frequencies the median was taken over (0: the variance fallback).
    pub samples: usize,
}

impl PowerLaw {
    /// P_x at (fx, fy) cycles per sample.
    pub fn at(&self, fx: f64, fy: f64) -> f64 {
        self.amplitude / (fx * fx + fy * fy + self.f0 * self.f0)
    }
}

/// Fit A to the capture `y` (`s x s`, the Wiener plan's grid) with white noise `noise_var`.
pub fn fit(w: &Wiener, y: &[f64], noise_var: f64) -> PowerLaw {
    let s = w.s;
    let f0 = 1.0 / s as f64;
    let spec = w.spectrum_of(y);
    let h = w.spectrum();
    let dc = h[0].norm();
    let mut vals: Vec<f64> = spec
        .iter()
        .zip(h)
        .enumerate()
        .filter_map(|(i, (yv, hv)): (usize, (&Complex64, &Complex64))| {
            let (fx, fy) = (frequency(i / s, s), frequency(i % s, s));
            let f2 = fx * fx + fy * fy;
            let p = yv.norm_sqr() / (s * s) as f64;
            let m = if dc > 0.0 { hv.norm() / dc } else { 0.0 };
            let band = f2 >= (2.0 * f0).powi(2) && f2 <= 0.0625;
            (band && m >= 0.5 && p > 2.0 * noise_var)
                .then(|| (p - noise_var) * (f2 + f0 * f0) / hv.norm_sqr())
        })
        .collect();
    if vals.is_empty() {
        let n = y.len().max(1) as f64;
        let mean = y.iter().sum::<f64>() / n;
        let var = y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        // sum over f of A / (f^2 + f0^2) ~ S^2 x 2 pi A ln(1 / (2 f0)) per-sample variance.
        let norm = std::f64::consts::TAU * (0.5 / f0).ln().max(1.0);
        return PowerLaw {
            amplitude: (var / norm).max(f64::MIN_POSITIVE),
            f0,
            samples: 0,
        };
    }
    vals.sort_by(f64::total_cmp);
    PowerLaw {
        amplitude: vals[vals.len() / 2].max(f64::MIN_POSITIVE),
        f0,
        samples: vals.len(),
    }
}
