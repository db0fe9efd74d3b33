//! MTF from a Siemens star: `cycles` dark/bright sector pairs about a centre. On each circle
//! of radius `r` about the centre the star is a square wave of `cycles` periods a turn, of
//! spatial frequency `cycles / (2 pi r)` cycles per pixel along the circle. The image is
//! sampled on the circle (bilinear, pixel centres at integer coordinates, `ceil(4 * 2 pi r)`
//! points evenly spaced in angle, so about four a pixel of arc), and the fundamental (the
//! `cycles`-th angular harmonic) fitted by least squares, which for evenly spaced samples over
//! the whole turn is the DFT bin: amplitude `(2 / N) |sum_j v_j exp(-i cycles theta_j)|`.
//!
//! The modulation is that amplitude over the mean along the circle, divided by the modulation
//! of the fundamental of an ideal 50 % duty square wave between 0 and 1 (mean 1/2, fundamental
//! amplitude `2 / pi`, modulation [`SQUARE_WAVE_MODULATION`] `= 4 / pi`), so an unblurred
//! star gives 1 at low frequency. A sinusoidal star `a (1 + m cos(cycles theta))` gives
//! `m pi / 4`. Bilinear sampling lowers the fundamental by about `(2 pi f)^2 / 12` relative
//! (about 1e-3 at f = 0.017 c/px), which is not corrected.
//!
//! Every circle must lie inside the image's pixel centres and hold at least
//! [`MIN_PIXELS_PER_CYCLE`] pixels of arc per cycle (`2 pi r / cycles`), so frequencies are at
//! most 1 / [`MIN_PIXELS_PER_CYCLE`] c/px. MTF50 is the first downward crossing of 0.5 along
//! the curve sorted by frequency, interpolated linearly. Deterministic: fixed summation order,
//! no threads.

use super::edge_mtf::mtf50;
use super::image::{finite, Plane, WHERE};
use crate::error::{Error, Result};
use std::f64::consts::{PI, TAU};

/// Modulation (fundamental amplitude over mean) of a 50 % duty square wave between 0 and 1.
pub const SQUARE_WAVE_MODULATION: f64 = 4.0 / PI;
/// Fewest pixels of arc per cycle on a circle.
pub const MIN_PIXELS_PER_CYCLE: f64 = 4.0;
/// Samples on a circle per pixel of arc.
pub const SAMPLES_PER_PIXEL: f64 = 4.0;

/// The modulation on one circle.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StarPoint {
    /// Radius (pixels).
    pub radius: f64,
    /// `cycles / (2 pi radius)` (cycles per pixel).
    pub frequency: f64,
    /// Fundamental modulation over the square wave's, [`SQUARE_WAVE_MODULATION`].
    pub modulation: f64,
}

/// The star's MTF.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StarMtf {
    /// One point a radius, sorted by frequency (largest radius first).
    pub points: Vec<StarPoint>,
    /// First downward crossing of 0.5 (cycles per pixel), `None` where the curve never falls
    /// from at or above 0.5 to below it.
    pub mtf50: Option<f64>,
}

/// `count` radii evenly spaced from `r_min` to `r_max` inclusive (`r_min` alone for one).
pub fn radii(r_min: f64, r_max: f64, count: usize) -> Result<Vec<f64>> {
    if !(r_min.is_finite() && r_max.is_finite() && r_min > 0.0 && r_max >= r_min && count > 0) {
        return Err(Error::input(
            WHERE,
            "star radii",
            format!("r_min {r_min}, r_max {r_max}, count {count} (allowed: 0 < r_min <= r_max, both finite, count at least 1)"),
        ));
    }
    Ok((0..count)
        .map(|i| {
            if count == 1 {
                r_min
            } else {
                r_min + (r_max - r_min) * i as f64 / (count - 1) as f64
            }
        })
        .collect())
}

/// The MTF of a Siemens star of `cycles` sector pairs centred at `centre` (x, y pixels) in
/// `image`, one point a radius of `radii`.
pub fn siemens_star(
    image: &Plane,
    centre: (f64, f64),
    cycles: usize,
    radii: &[f64],
) -> Result<StarMtf> {
    let (cx, cy) = centre;
    if cycles == 0 {
        return Err(Error::input(
            WHERE,
            "star cycles",
            "0 sector pairs (allowed: at least 1)",
        ));
    }
    if radii.is_empty() {
        return Err(Error::input(
            WHERE,
            "star radii",
            "no radii (allowed: at least one)",
        ));
    }
    let (w, h) = (image.width() as f64 - 1.0, image.height() as f64 - 1.0);
    if !(cx.is_finite() && cy.is_finite()) {
        return Err(Error::input(
            WHERE,
            "star centre",
            format!("({cx}, {cy}) (allowed: finite pixel coordinates)"),
        ));
    }
    let min_radius = MIN_PIXELS_PER_CYCLE * cycles as f64 / TAU;
    let mut points = Vec::with_capacity(radii.len());
    for &r in radii {
        if !(r.is_finite() && r >= min_radius) {
            return Err(Error::input(
                WHERE,
                "star radius",
                format!(
                    "{r} px holds {:.3} px of arc a cycle of {cycles} (allowed: at least {MIN_PIXELS_PER_CYCLE}, a radius of at least {min_radius:.3} px)",
                    if r.is_finite() { TAU * r.max(0.0) / cycles as f64 } else { 0.0 }
                ),
            ));
        }
        if !(cx - r >= 0.0 && cx + r <= w && cy - r >= 0.0 && cy + r <= h) {
            return Err(Error::input(
                WHERE,
                "star radius",
                format!(
                    "{r} px about ({cx}, {cy}) leaves the {} x {} image (allowed: circles within the pixel centres, 0..={w} by 0..={h})",
                    image.width(),
                    image.height()
                ),
            ));
        }
        let n = (SAMPLES_PER_PIXEL * TAU * r).ceil() as usize;
        let (mut total, mut re, mut im) = (0.0, 0.0, 0.0);
        for j in 0..n {
            let theta = TAU * j as f64 / n as f64;
            let v = bilinear(image, cx + r * theta.cos(), cy + r * theta.sin());
            let phase = TAU * ((cycles * j) % n) as f64 / n as f64;
            total += v;
            re += v * phase.cos();
            im -= v * phase.sin();
        }
        let mean = finite(total / n as f64, "star mtf")?;
        if mean <= 0.0 {
            return Err(Error::input(
                WHERE,
                "star radius",
                format!("the mean along the circle of {r} px is {mean} (allowed: a star of positive mean)"),
            ));
        }
        let amplitude = finite(2.0 * re.hypot(im) / n as f64, "star mtf")?;
        points.push(StarPoint {
            radius: r,
            frequency: cycles as f64 / (TAU * r),
            modulation: finite(amplitude / mean / SQUARE_WAVE_MODULATION, "star mtf")?,
        });
    }
    points.sort_by(|a, b| a.frequency.total_cmp(&b.frequency));
    let f: Vec<f64> = points.iter().map(|p| p.frequency).collect();
    let m: Vec<f64> = points.iter().map(|p| p.modulation).collect();
    Ok(StarMtf {
        mtf50: mtf50(&f, &m),
        points,
    })
}

/// The bilinear interpolation of `image` at (`x`, `y`), both within the pixel centres
/// (`0..=width - 1`, `0..=height - 1`).
fn bilinear(image: &Plane, x: f64, y: f64) -> f64 {
    let cell = |v: f64, size: usize| {
        let i = (v.floor() as usize).min(size.saturating_sub(2));
        (i, (i + 1).min(size - 1), v - i as f64)
    };
    let (c0, c1, tx) = cell(x, image.width());
    let (r0, r1, ty) = cell(y, image.height());
    let top = image.at(r0, c0) + tx * (image.at(r0, c1) - image.at(r0, c0));
    let bottom = image.at(r1, c0) + tx * (image.at(r1, c1) - image.at(r1, c0));
    top + ty * (bottom - top)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_is_exact_on_planes() {
        let d: Vec<f64> = (0..20)
            .map(|i| 1.0 + 0.5 * (i % 5) as f64 + 0.25 * (i / 5) as f64)
            .collect();
        let p = Plane::new(&d, 5, 4, "p").unwrap();
        for (x, y) in [(0.0, 0.0), (4.0, 3.0), (1.3, 2.7), (3.999, 0.5)] {
            assert!((bilinear(&p, x, y) - (1.0 + 0.5 * x + 0.25 * y)).abs() < 1e-14);
        }
    }

    #[test]
    fn radii_are_evenly_spaced() {
        assert_eq!(radii(10.0, 20.0, 3).unwrap(), vec![10.0, 15.0, 20.0]);
        assert_eq!(radii(7.0, 7.0, 1).unwrap(), vec![7.0]);
        assert!(radii(0.0, 5.0, 2).is_err());
        assert!(radii(5.0, 4.0, 2).is_err());
        assert!(radii(1.0, 5.0, 0).is_err());
    }
}
