//! Wiener deconvolution of a whole capture channel: shift-invariant with one kernel
//! ([`wiener_global`], the on-axis one), or space-variant by the renderer's blended sectors
//! ([`wiener_blended`]): each node's kernel restores the box its hat weight covers, and the
//! restorations are blended by the same weights (a partition of unity, so the result is
//! seamless; Nagy and O'Leary 1998 section 4 restore this way). Each box is zero-padded by the
//! kernel's reach and restored on a periodic grid of 5-smooth size (the capture is dark beyond
//! its image circle, so zero padding is what the sensor saw).
//!
//! Regularisation is never set by hand: the noise variance per pixel comes from the sensor's
//! noise model at the capture's mean level, and the scene's spectrum from the power law fitted
//! to the capture ([`super::prior`]); `nsr_scale` multiplies the noise-to-signal ratio for the
//! stability study (1: the model's value).

use super::prior::{self, PowerLaw};
use super::wiener::Wiener;
use crate::error::Result;
use crate::fft2::good_size;
use crate::render::model::Model;
use rayon::prelude::*;

/// A square box of pixels: columns x0..x0+w, rows y0..y0+w (may reach past the image).
#[derive(Debug, Clone, Copy)]
struct BoxPx {
    x0: isize,
    y0: isize,
    w: usize,
}

fn extract(img: &[f64], n: usize, b: BoxPx, s: usize) -> Vec<f64> {
    let mut out = vec![0.0; s * s];
    for j in 0..b.w {
        let y = b.y0 + j as isize;
        if y < 0 || y >= n as isize {
            continue;
        }
        for i in 0..b.w {
            let x = b.x0 + i as isize;
            if x >= 0 && x < n as isize {
                out[j * s + i] = img[y as usize * n + x as usize];
            }
        }
    }
    out
}

/// A kernel and the regularisation a box is restored with.
struct BoxFilter<'a> {
    kernel: &'a [f64],
    side: usize,
    noise_var: f64,
    prior: Option<PowerLaw>,
    nsr_scale: f64,
}

/// A restored box (its grid `s` a side) and the prior it used.
type Restored = (Vec<f64>, PowerLaw, usize);

fn restore_box(y: &[f64], n: usize, b: BoxPx, f: &BoxFilter) -> Result<Restored> {
    let BoxFilter {
        kernel,
        side,
        noise_var,
        prior,
        nsr_scale,
    } = *f;
    let s = good_size(b.w);
    let w = Wiener::new(kernel, side, s)?;
    let sub = extract(y, n, b, s);
    let p = prior.unwrap_or_else(|| prior::fit(&w, &sub, noise_var));
    let out = w.apply(&sub, noise_var * nsr_scale, &|fx, fy| p.at(fx, fy))?;
    Ok((out, p, s))
}

/// The mean noise variance (DN^2) over the image circle, from `var(dn)`.
pub fn mean_noise_var(model: &Model, y: &[f64], var: &dyn Fn(f64) -> f64) -> f64 {
    let (mut s, mut k) = (0.0, 0usize);
    for (v, f) in y.iter().zip(&model.flat[1]) {
        if *f > 0.0 {
            s += var(*v);
            k += 1;
        }
    }
    if k > 0 {
        s / k as f64
    } else {
        var(0.0)
    }
}

/// The whole capture padded by the kernel's reach.
fn whole(model: &Model) -> BoxPx {
    let h = model.half as isize;
    BoxPx {
        x0: -h,
        y0: -h,
        w: model.pixels + 2 * model.half,
    }
}

/// Shift-invariant Wiener of channel `c` with the on-axis node's kernel; returns the image
/// and the scene's power law fitted to the capture.
pub fn wiener_global(
    model: &Model,
    c: usize,
    y: &[f64],
    noise_var: f64,
    nsr_scale: f64,
) -> Result<(Vec<f64>, PowerLaw)> {
    let n = model.pixels;
    let (out, p, s) = restore_box(
        y,
        n,
        whole(model),
        &BoxFilter {
            kernel: &model.kernels[0][c],
            side: model.side(),
            noise_var,
            prior: None,
            nsr_scale,
        },
    )?;
    let mut img = vec![0.0; n * n];
    for j in 0..n {
        for i in 0..n {
            img[j * n + i] = out[(j + model.half) * s + i + model.half];
        }
    }
    Ok((img, p))
}

/// Space-variant Wiener of channel `c`: every used node's box restored with its kernel and
/// blended by the hat weights. The scene's power law is fitted once, on the whole capture with
/// the on-axis kernel.
pub fn wiener_blended(
    model: &Model,
    c: usize,
    y: &[f64],
    noise_var: f64,
    nsr_scale: f64,
) -> Result<(Vec<f64>, PowerLaw)> {
    let n = model.pixels;
    // The power law, fitted as the shift-invariant restorer fits it (no restoration needed).
    let prior = {
        let b = whole(model);
        let s = good_size(b.w);
        let w = Wiener::new(&model.kernels[0][c], model.side(), s)?;
        prior::fit(&w, &extract(y, n, b, s), noise_var)
    };
    let j = model.used.len();
    // Each node's bounding box.
    let mut bb = vec![(usize::MAX, usize::MAX, 0usize, 0usize); j];
    for (p, u) in model.weights.iter().enumerate() {
        let (x, yy) = (p % n, p / n);
        for &(a, w) in u {
            if w > 0.0 {
                let e = &mut bb[a];
                e.0 = e.0.min(x);
                e.1 = e.1.min(yy);
                e.2 = e.2.max(x);
                e.3 = e.3.max(yy);
            }
        }
    }
    let h = model.half;
    type Part = (usize, BoxPx, Vec<f64>, usize);
    let parts: Vec<Result<Part>> = (0..j)
        .into_par_iter()
        .filter(|&a| bb[a].0 != usize::MAX)
        .map(|a| {
            let (x0, y0, x1, y1) = bb[a];
            let w = (x1 - x0).max(y1 - y0) + 1 + 2 * h;
            let b = BoxPx {
                x0: x0 as isize - h as isize,
                y0: y0 as isize - h as isize,
                w,
            };
            let (out, _, s) = restore_box(
                y,
                n,
                b,
                &BoxFilter {
                    kernel: &model.kernels[a][c],
                    side: model.side(),
                    noise_var,
                    prior: Some(prior),
                    nsr_scale,
                },
            )?;
            Ok((a, b, out, s))
        })
        .collect();
    let mut img = vec![0.0; n * n];
    for part in parts {
        let (a, b, out, s) = part?;
        let (x0, y0, x1, y1) = bb[a];
        for yy in y0..=y1 {
            for x in x0..=x1 {
                let p = yy * n + x;
                if let Some(&(_, w)) = model.weights[p].iter().find(|&&(s2, _)| s2 == a) {
                    let (bx, by) = ((x as isize - b.x0) as usize, (yy as isize - b.y0) as usize);
                    img[p] += w * out[by * s + bx];
                }
            }
        }
    }
    Ok((img, prior))
}
