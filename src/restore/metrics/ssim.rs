//! Structural similarity (SSIM) exactly as Wang, Bovik, Sheikh and Simoncelli (2004, IEEE TIP
//! 13(4) 600-612) define it: local means, variances and covariance weighted by the normalised
//! 11 x 11 circular Gaussian window of sigma 1.5 samples, and
//!
//! `SSIM = (2 mu_x mu_y + C1)(2 sigma_xy + C2) / ((mu_x^2 + mu_y^2 + C1)(sigma_x^2 + sigma_y^2 + C2))`
//!
//! with `C1 = (K1 L)^2`, `C2 = (K2 L)^2`, `K1 = 0.01`, `K2 = 0.03` and `L` the stated data range.
//! The variances are the window-weighted population moments (`E_w[x^2] - mu_x^2`, no sample
//! correction), as in the paper.
//!
//! **Border convention:** the index is evaluated only where the whole window fits inside the
//! image (the paper's MATLAB `filter2(..., 'valid')`), and the mean SSIM is the plain mean over
//! those (H - 10) x (W - 10) positions. This equals scikit-image's
//! `structural_similarity(x, y, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
//! data_range=L)`, which filters with reflected borders but crops (11 - 1) / 2 = 5 samples
//! from each border before the mean (checked against it in `tests/restore.rs`, golden
//! `tests/data/ssim_skimage.json`). Images must be at least 11 x 11. Colour images: SSIM per
//! channel, and the mean over the three channels.
//!
//! The window is separable (the normalised 2-D Gaussian is the product of normalised 1-D
//! ones), so the local moments are filtered along rows and then columns; the order of every sum
//! is fixed, so results are deterministic, and exactly symmetric in the two images.

use super::image::{check_range, finite, same_size, Plane, Rgb, WHERE};
use crate::error::{Error, Result};

/// Side of the Gaussian window (samples).
pub const WINDOW: usize = 11;
/// Standard deviation of the Gaussian window (samples).
pub const SIGMA: f64 = 1.5;
/// The paper's stabilising constants: `C1 = (K1 L)^2`, `C2 = (K2 L)^2`.
pub const K1: f64 = 0.01;
pub const K2: f64 = 0.03;

/// SSIM of the three channels and their mean.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SsimRgb {
    /// R, G, B.
    pub channels: [f64; 3],
    /// Mean of the three.
    pub mean: f64,
}

/// The 1-D Gaussian weights of the window, normalised to sum 1 (the 2-D window is the outer
/// product of these with themselves).
pub fn window_weights() -> [f64; WINDOW] {
    let half = (WINDOW / 2) as f64;
    let mut g = [0.0; WINDOW];
    for (k, w) in g.iter_mut().enumerate() {
        let d = k as f64 - half;
        *w = (-d * d / (2.0 * SIGMA * SIGMA)).exp();
    }
    let sum: f64 = g.iter().sum();
    g.iter_mut().for_each(|w| *w /= sum);
    g
}

/// Mean SSIM of `x` against `y` over the positions where the whole window fits; `data_range`
/// is `L` (the peak value, e.g. the reference's white level).
pub fn ssim(x: &Plane, y: &Plane, data_range: f64) -> Result<f64> {
    same_size(x, y, "ssim")?;
    check_range(data_range, "ssim data range")?;
    if x.width() < WINDOW || x.height() < WINDOW {
        return Err(Error::input(
            WHERE,
            "ssim",
            format!(
                "a {} x {} image is smaller than the {WINDOW} x {WINDOW} window (allowed: at least {WINDOW} x {WINDOW})",
                x.width(),
                x.height()
            ),
        ));
    }
    let c1 = (K1 * data_range).powi(2);
    let c2 = (K2 * data_range).powi(2);
    let [mx, my, mxx, myy, mxy] = local_moments(x, y);
    let sum: f64 = (0..mx.len())
        .map(|i| {
            let (ux, uy) = (mx[i], my[i]);
            let vx = mxx[i] - ux * ux;
            let vy = myy[i] - uy * uy;
            let vxy = mxy[i] - ux * uy;
            ((2.0 * ux * uy + c1) * (2.0 * vxy + c2)) / ((ux * ux + uy * uy + c1) * (vx + vy + c2))
        })
        .sum();
    finite(sum / mx.len() as f64, "ssim")
}

/// SSIM per channel (R, G, B) and the mean over the channels.
pub fn ssim_rgb(x: &Rgb, y: &Rgb, data_range: f64) -> Result<SsimRgb> {
    let mut channels = [0.0; 3];
    for (c, s) in channels.iter_mut().enumerate() {
        *s = ssim(&x.channel(c), &y.channel(c), data_range)?;
    }
    Ok(SsimRgb {
        channels,
        mean: (channels[0] + channels[1] + channels[2]) / 3.0,
    })
}

/// The window-weighted `E[x], E[y], E[x^2], E[y^2], E[xy]` at every valid position, row-major
/// over (H - 10) x (W - 10): filtered along each row, then along each column.
fn local_moments(x: &Plane, y: &Plane) -> [Vec<f64>; 5] {
    let g = window_weights();
    let (w, h) = (x.width(), x.height());
    let (vw, vh) = (w + 1 - WINDOW, h + 1 - WINDOW);
    // Along rows: every image row, valid columns.
    let mut rows: [Vec<f64>; 5] = std::array::from_fn(|_| vec![0.0; h * vw]);
    for r in 0..h {
        for c in 0..vw {
            let mut s = [0.0; 5];
            for (k, gk) in g.iter().enumerate() {
                let (a, b) = (x.at(r, c + k), y.at(r, c + k));
                s[0] += gk * a;
                s[1] += gk * b;
                s[2] += gk * (a * a);
                s[3] += gk * (b * b);
                s[4] += gk * (a * b);
            }
            for q in 0..5 {
                rows[q][r * vw + c] = s[q];
            }
        }
    }
    // Along columns: valid rows.
    let mut out: [Vec<f64>; 5] = std::array::from_fn(|_| vec![0.0; vh * vw]);
    for r in 0..vh {
        for c in 0..vw {
            for q in 0..5 {
                let mut s = 0.0;
                for (k, gk) in g.iter().enumerate() {
                    s += gk * rows[q][(r + k) * vw + c];
                }
                out[q][r * vw + c] = s;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic structured test image: bars, a ramp and a hashed texture.
    fn image(w: usize, h: usize, seed: u64) -> Vec<f64> {
        (0..w * h)
            .map(|i| {
                let (r, c) = ((i / w) as f64, (i % w) as f64);
                let hash = ((i as u64 + seed).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40) as f64
                    / (1u64 << 24) as f64;
                0.2 + 0.3 * ((c / 3.0).floor() % 2.0) + 0.01 * r + 0.2 * hash
            })
            .collect()
    }

    #[test]
    fn window_is_normalised_and_symmetric() {
        let g = window_weights();
        assert!((g.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        for k in 0..WINDOW {
            assert_eq!(g[k], g[WINDOW - 1 - k]);
        }
    }

    #[test]
    fn an_image_against_itself_is_exactly_one() {
        let a = image(23, 17, 1);
        let p = Plane::new(&a, 23, 17, "a").unwrap();
        assert_eq!(ssim(&p, &p, 1.0).unwrap(), 1.0);
    }

    #[test]
    fn symmetric_in_its_arguments() {
        let (a, b) = (image(20, 31, 1), image(20, 31, 7));
        let pa = Plane::new(&a, 20, 31, "a").unwrap();
        let pb = Plane::new(&b, 20, 31, "b").unwrap();
        let (ab, ba) = (ssim(&pa, &pb, 1.0).unwrap(), ssim(&pb, &pa, 1.0).unwrap());
        assert_eq!(ab, ba);
        assert!(ab < 0.99 && ab > -1.0, "{ab}");
    }

    #[test]
    fn bad_input_is_a_one_line_error() {
        let a = vec![0.5; 100];
        let p = Plane::new(&a, 10, 10, "a").unwrap();
        let e = ssim(&p, &p, 1.0).unwrap_err().to_string();
        assert!(e.contains("smaller than the 11 x 11 window"), "{e}");
        let b = vec![0.5; 144];
        let q = Plane::new(&b, 12, 12, "b").unwrap();
        assert!(ssim(&p, &q, 1.0).is_err());
        assert!(ssim(&q, &q, 0.0).is_err());
        assert!(ssim(&q, &q, f64::NAN).is_err());
        let huge = vec![1e200; 144];
        let h = Plane::new(&huge, 12, 12, "h").unwrap();
        assert!(ssim(&h, &q, 1.0).is_err());
    }
}
