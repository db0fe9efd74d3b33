//! MTF from a PSF (modulus of the Fourier transform of the line-spread function, normalised
//! at zero frequency; tangential = along x, the plane of the field tilt; sagittal = along y),
//! the diffraction-limited MTF of a circular pupil, `(2/pi)[acos s - s sqrt(1 - s^2)]`,
//! `s = v / v_c`, `v_c = 2 NA / lambda`, and the effective pupil of an off-axis field: the
//! direction cosines (in air) of the rays from the aperture's shadow on the metasurface to the
//! image point, whose half-spreads are NA_t (along x) and NA_s (along y).

use super::propagate::Layer;
use super::psf::Psf;
use std::f64::consts::{PI, TAU};

/// Diffraction-limited MTF at `v` for cut-off `vc` (same units).
pub fn diffraction_mtf(v: f64, vc: f64) -> f64 {
    let s = (v / vc).abs();
    if s >= 1.0 {
        return 0.0;
    }
    (2.0 / PI) * (s.acos() - s * (1.0 - s * s).sqrt())
}

/// MTF along x (`tangential = true`) or y at frequencies `freqs_per_mm` (cycles/mm).
pub fn mtf_curve(psf: &Psf, tangential: bool, freqs_per_mm: &[f64]) -> Vec<[f64; 2]> {
    let m = psf.m;
    let mut lsf = vec![0.0; m];
    for j in 0..m {
        for i in 0..m {
            let v = psf.intensity[j * m + i];
            lsf[if tangential { i } else { j }] += v;
        }
    }
    let total: f64 = lsf.iter().sum();
    let c = (m / 2) as f64;
    freqs_per_mm
        .iter()
        .map(|&v| {
            let f = v * 1e-3; // cycles/um
            let (mut re, mut im) = (0.0, 0.0);
            for (i, &l) in lsf.iter().enumerate() {
                let ph = TAU * f * (i as f64 - c) * psf.pitch_um;
                re += l * ph.cos();
                im -= l * ph.sin();
            }
            [
                v,
                if total > 0.0 {
                    re.hypot(im) / total
                } else {
                    0.0
                },
            ]
        })
        .collect()
}

/// First frequency where a curve falls to 0.5 (linear interpolation), or None.
pub fn mtf50(curve: &[[f64; 2]]) -> Option<f64> {
    curve.windows(2).find_map(|w| {
        let ([v0, m0], [v1, m1]) = (w[0], w[1]);
        (m0 >= 0.5 && m1 < 0.5).then(|| v0 + (m0 - 0.5) / (m0 - m1) * (v1 - v0))
    })
}

/// Lateral walk (um) of a ray with air direction cosine `s` (transverse n sin) through
/// `layers`.
fn walk(layers: &[Layer], s: f64) -> f64 {
    layers
        .iter()
        .map(|l| l.thickness_um * s / (l.index * l.index - s * s).sqrt())
        .sum()
}

/// The direction cosine whose walk through `layers` is `d` (um), by bisection.
pub fn direction_for_walk(layers: &[Layer], d: f64) -> f64 {
    let smax = layers.iter().map(|l| l.index).fold(f64::INFINITY, f64::min);
    let (mut lo, mut hi) = (0.0, smax * (1.0 - 1e-12));
    let target = d.abs();
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if walk(layers, mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi) * d.signum()
}

/// Effective pupil of one field.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EffectivePupil {
    /// Half-spread of s_x over the pupil (tangential NA).
    pub na_tangential: f64,
    /// Half-spread of s_y (sagittal NA).
    pub na_sagittal: f64,
    /// s_x of the ray from the pupil centre.
    pub s_chief: f64,
}

/// Effective pupil for a disc of `radius` on the metasurface centred at `x_f`, image at
/// `x_i` (um), through `layers` (metasurface to pixels).
pub fn effective_pupil(layers: &[Layer], x_f: f64, radius: f64, x_i: f64) -> EffectivePupil {
    let sp = direction_for_walk(layers, x_i - (x_f + radius));
    let sm = direction_for_walk(layers, x_i - (x_f - radius));
    let (dx, dy) = (x_i - x_f, radius);
    let d = dx.hypot(dy);
    let s = direction_for_walk(layers, d);
    EffectivePupil {
        na_tangential: 0.5 * (sp - sm).abs(),
        na_sagittal: s * dy / d,
        s_chief: direction_for_walk(layers, dx),
    }
}
