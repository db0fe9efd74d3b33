//! USAF 1951 contrast through a PSF: a three-bar element (bars of width w = 1 / (2 R), R the
//! element's line pairs per mm, length 5 w, spacing w) is imaged by convolution with the
//! PSF; the contrast `(I_max - I_min) / (I_max + I_min)` takes I_max as the mean image at the
//! three bar centres and I_min at the two gap centres. Vertical bars (modulation along x)
//! give the "vertical" contrast, horizontal bars the "horizontal" one.

use super::psf::Psf;

/// USAF 1951 resolution of group g, element e (line pairs per mm).
pub fn usaf_lp_per_mm(group: i32, element: i32) -> f64 {
    2f64.powf(group as f64 + (element as f64 - 1.0) / 6.0)
}

/// Fraction of the pixel [x - p/2, x + p/2] covered by [a, b].
fn overlap(x: f64, p: f64, a: f64, b: f64) -> f64 {
    ((x + 0.5 * p).min(b) - (x - 0.5 * p).max(a)).max(0.0) / p
}

/// Target transmission at (x, y): bars along y (vertical bars) of width w at x = -2w, 0, 2w.
fn target(x: f64, y: f64, p: f64, w: f64) -> f64 {
    let len = 5.0 * w;
    let fy = overlap(y, p, -0.5 * len, 0.5 * len);
    if fy == 0.0 {
        return 0.0;
    }
    let fx: f64 = [-2.0, 0.0, 2.0]
        .iter()
        .map(|&c| overlap(x, p, c * w - 0.5 * w, c * w + 0.5 * w))
        .sum();
    fx * fy
}

/// Contrast of the element of `lp_per_mm` imaged through `psf`; `vertical` bars modulate x.
pub fn contrast(psf: &Psf, lp_per_mm: f64, vertical: bool) -> f64 {
    let w = 1e3 / (2.0 * lp_per_mm);
    let m = psf.m;
    let p = psf.pitch_um;
    let c = (m / 2) as f64;
    // Image at a point u along the modulation axis (on the bars' centre line).
    let image = |u: f64| -> f64 {
        let mut s = 0.0;
        for j in 0..m {
            for i in 0..m {
                let v = psf.intensity[j * m + i];
                if v == 0.0 {
                    continue;
                }
                let (dx, dy) = ((i as f64 - c) * p, (j as f64 - c) * p);
                let (tx, ty) = if vertical {
                    (u - dx, -dy)
                } else {
                    (-dx, u - dy)
                };
                let t = if vertical {
                    target(tx, ty, p, w)
                } else {
                    target(ty, tx, p, w)
                };
                s += v * t;
            }
        }
        s
    };
    let imax = ([-2.0, 0.0, 2.0].iter().map(|&k| image(k * w)).sum::<f64>()) / 3.0;
    let imin = ([-1.0, 1.0].iter().map(|&k| image(k * w)).sum::<f64>()) / 2.0;
    (imax - imin) / (imax + imin)
}
