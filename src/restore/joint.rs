//! Wiener deconvolution of the three channels jointly (the multichannel Wiener filter of
//! Galatsanos and Chin 1989, "Digital restoration of multichannel images", IEEE Trans. ASSP
//! 37, 415): the unknown is the scene's display primaries x (relative to white), the capture's
//! flat-fielded channels y^_c = y_c / F_c, and per frequency
//!
//! Y^(f) = H(f) X(f) + N(f),  H_ck = sum_l share_cl g_lk K_l(f),
//!
//! with K_l the kept wavelength l's kernel at the node (displaced by its lateral colour, unit
//! sum), share_cl its share of channel c's white signal there and g_lk the primaries' shares of
//! its radiance (`render::model::Model::by_wavelength`, `Spectral::primaries`). The linear
//! minimum-mean-square-error estimate is
//!
//! X^(f) = S(f) H^H (H S(f) H^H + N)^-1 Y^(f),
//!
//! with N the channels' white noise variances (diagonal) and S(f) the primaries'
//! cross-spectral density P(f) C: the 1/f^2 power law of [`super::prior`] (each primary with
//! the amplitude fitted to its channel) and C the primaries' correlation, measured on the
//! flat-fielded capture as the channels' correlation after each is blurred by the other's
//! on-axis kernel (so both carry the same blur), taken for the primaries' (see
//! [`fit_prior`]), shrunk 2 % toward independence so it stays positive definite. The correlation is what lets the R channel's 532 nm share
//! carry detail into the R primary, whose own 635 nm image is defocused; where the capture
//! shows a colour, the data outweigh it. The estimate is mapped to the ideal image by the
//! model's [`Model::ideal_of_primaries`].
//!
//! `global` restores the whole image with the on-axis node; `blended` every used node's box
//! (padded by the kernel's reach, 5-smooth grid) with that node's H, the restorations blended
//! by the renderer's hat weights (Nagy and O'Leary 1998, section 4, restore piecewise this way; a
//! partition of unity, so the result is seamless).

use super::prior::{self, PowerLaw};
use super::rl::{Blur, Convolution};
use super::wiener::{frequency, Wiener};
use crate::error::Result;
use crate::fft2::{good_size, Fft2};
use crate::render::model::Model;
use nalgebra::{Matrix3, Vector3};
use num_complex::Complex64;
use rayon::prelude::*;

/// What the joint Wiener needs besides the model: the flat-fielded channels (stray light
/// subtracted), their noise variances (flat-fielded units), and the noise-to-signal scale.
pub struct JointInput<'a> {
    pub model: &'a Model,
    pub yhat: &'a [Vec<f64>; 3],
    pub noise_var: [f64; 3],
    pub nsr_scale: f64,
    /// Whether `yhat` was registered for lateral colour (`restore::register`): the kernels
    /// are then taken without their displacement.
    pub registered: bool,
}

/// The fitted prior: per primary a power law, and their correlation.
#[derive(Debug, Clone)]
pub struct JointPrior {
    pub laws: [PowerLaw; 3],
    pub correlation: [[f64; 3]; 3],
}

/// Fit the prior: each channel's power law on its flat-fielded capture with its on-axis
/// kernel, the correlation of the capture's primaries over the image circle.
pub fn fit_prior(inp: &JointInput) -> Result<JointPrior> {
    let m = inp.model;
    let n = m.pixels;
    let s = good_size(n + 2 * m.half);
    let laws: Vec<Result<PowerLaw>> = (0..3)
        .into_par_iter()
        .map(|c| {
            let w = Wiener::new(&m.kernels[0][c], m.side(), s)?;
            let mut sub = vec![0.0; s * s];
            for j in 0..n {
                for i in 0..n {
                    sub[(j + m.half) * s + i + m.half] = inp.yhat[c][j * n + i];
                }
            }
            Ok(prior::fit(&w, &sub, inp.noise_var[c]))
        })
        .collect();
    let mut out = [PowerLaw {
        amplitude: 0.0,
        f0: 0.0,
        samples: 0,
    }; 3];
    for (o, l) in out.iter_mut().zip(laws) {
        *o = l?;
    }
    // The channels' correlation after each is blurred by the other's on-axis kernel (so both
    // carry the same blur, K_c * K_d: a grey scene then correlates to 1 however different the
    // blurs), over the image circle; the primaries take the channels' correlation (each
    // primary is mostly one channel's). Lateral colour, which turns with the azimuth, is not
    // equalised: it lowers the measured correlation of a grey scene at wide fields.
    let nn = n * n;
    let pad = |img: &[f64]| -> Vec<f64> {
        let mut out = vec![0.0; s * s];
        for j in 0..n {
            for i in 0..n {
                out[(j + m.half) * s + i + m.half] = img[j * n + i];
            }
        }
        out
    };
    let convs: Vec<Result<Convolution>> = (0..3)
        .into_par_iter()
        .map(|c| Convolution::new(&m.kernels[0][c], m.side(), s))
        .collect();
    let convs: Vec<Convolution> = convs.into_iter().collect::<Result<_>>()?;
    let padded: Vec<Vec<f64>> = (0..3).map(|c| pad(&inp.yhat[c])).collect();
    // blurred[c][d] = y^_c blurred by K_d.
    let blurred: Vec<Vec<Vec<f64>>> = (0..3)
        .into_par_iter()
        .map(|c| (0..3).map(|d| convs[d].forward(&padded[c])).collect())
        .collect();
    let inside: Vec<usize> = (0..nn)
        .filter(|&q| m.theta[q].is_finite())
        .map(|q| (q / n + m.half) * s + q % n + m.half)
        .collect();
    let pearson = |u: &[f64], v: &[f64]| -> f64 {
        let k = inside.len() as f64;
        if k < 2.0 {
            return 0.0;
        }
        let mu = inside.iter().map(|&i| u[i]).sum::<f64>() / k;
        let mv = inside.iter().map(|&i| v[i]).sum::<f64>() / k;
        let (mut suv, mut suu, mut svv) = (0.0, 0.0, 0.0);
        for &i in &inside {
            let (a, b) = (u[i] - mu, v[i] - mv);
            suv += a * b;
            suu += a * a;
            svv += b * b;
        }
        let d = (suu * svv).sqrt();
        if d > 0.0 {
            suv / d
        } else {
            0.0
        }
    };
    // The channels' correlation stands for the primaries'. Mapping it by the centre pixel's
    // A (C_x = A^-1 C_y A^-T: the sensor's responses overlap, so even uncorrelated primaries
    // light correlated channels) is exact in principle but amplifies the measurement's error:
    // tried on the reference lens, it put a grey bar target's primaries at 0.35-0.6
    // correlation and cost the grey scenes 1-5 dB, for 1.5-2 dB on the colour bars. So a
    // saturated scene's correlation is overstated (the colour bars: 0.88-0.97), and the prior
    // leans toward grey there.
    let mut corr = [[0.0; 3]; 3];
    for c in 0..3 {
        for d in 0..3 {
            corr[c][d] = if c == d {
                1.0
            } else {
                pearson(&blurred[c][d], &blurred[d][c])
            };
        }
    }
    for (a, row) in corr.iter_mut().enumerate() {
        for (b, v) in row.iter_mut().enumerate() {
            let id = if a == b { 1.0 } else { 0.0 };
            *v = 0.98 * *v + 0.02 * id;
            if a == b {
                *v = 1.0;
            }
        }
    }
    Ok(JointPrior {
        laws: out,
        correlation: corr,
    })
}

/// Restore the primaries on a box of the flat-fielded capture with node `a`'s H: returns the
/// box's three planes (`s x s` each, concatenated) and `s`.
fn restore_box(
    inp: &JointInput,
    prior: &JointPrior,
    a: usize,
    x0: isize,
    y0: isize,
    w: usize,
) -> (Vec<Vec<Complex64>>, usize) {
    let m = inp.model;
    let n = m.pixels;
    let s = good_size(w);
    let fft = Fft2::new(s);
    let mut tmp = Vec::new();
    let mut planes: Vec<Vec<Complex64>> = (0..3)
        .map(|c| {
            let mut p = vec![Complex64::new(0.0, 0.0); s * s];
            for j in 0..w {
                let y = y0 + j as isize;
                if y < 0 || y >= n as isize {
                    continue;
                }
                for i in 0..w {
                    let x = x0 + i as isize;
                    if x >= 0 && x < n as isize {
                        p[j * s + i] =
                            Complex64::new(inp.yhat[c][y as usize * n + x as usize], 0.0);
                    }
                }
            }
            p
        })
        .collect();
    for p in planes.iter_mut() {
        fft.forward(p, &mut tmp);
    }
    let kernels: Vec<(Vec<Complex64>, [f64; 3], [f64; 3])> = m.by_wavelength[a]
        .iter()
        .map(|(l, k, share, d)| {
            let mut kf = fft.kernel_spectrum(k, m.side());
            if inp.registered && (d[0] != 0.0 || d[1] != 0.0) {
                // The capture was registered (`restore::register`): the displacement by
                // lateral colour is no longer in it, so it comes out of the kernel too,
                // K(f) e^{+i 2 pi f . d} (the forward FFT's shift theorem undone).
                for (i, v) in kf.iter_mut().enumerate() {
                    let (fx, fy) = (frequency(i / s, s), frequency(i % s, s));
                    *v *=
                        Complex64::from_polar(1.0, std::f64::consts::TAU * (fx * d[0] + fy * d[1]));
                }
            }
            (kf, *share, m.spectral[*l].primaries)
        })
        .collect();
    let amp: Vec<f64> = prior.laws.iter().map(|p| p.amplitude).collect();
    let f0 = prior.laws[1].f0;
    let c0 = Matrix3::from_fn(|i, j| {
        Complex64::new((amp[i] * amp[j]).sqrt() * prior.correlation[i][j], 0.0)
    });
    let noise = Matrix3::from_diagonal(&Vector3::new(
        Complex64::new(inp.noise_var[0] * inp.nsr_scale, 0.0),
        Complex64::new(inp.noise_var[1] * inp.nsr_scale, 0.0),
        Complex64::new(inp.noise_var[2] * inp.nsr_scale, 0.0),
    ));
    let mut out: Vec<Vec<Complex64>> = vec![vec![Complex64::new(0.0, 0.0); s * s]; 3];
    let gains: Vec<[Complex64; 3]> = (0..s * s)
        .into_par_iter()
        .map(|i| {
            let mut h = Matrix3::<Complex64>::zeros();
            for (kf, share, g) in &kernels {
                for c in 0..3 {
                    for k in 0..3 {
                        h[(c, k)] += kf[i] * (share[c] * g[k]);
                    }
                }
            }
            let (fx, fy) = (frequency(i / s, s), frequency(i % s, s));
            let sp = c0 * Complex64::new(1.0 / (fx * fx + fy * fy + f0 * f0), 0.0);
            let hh = h.adjoint();
            let mmat = h * sp * hh + noise;
            let y = Vector3::new(planes[0][i], planes[1][i], planes[2][i]);
            match mmat.try_inverse() {
                Some(inv) => {
                    let x = sp * hh * inv * y;
                    [x[0], x[1], x[2]]
                }
                None => [Complex64::new(0.0, 0.0); 3],
            }
        })
        .collect();
    for (i, g) in gains.iter().enumerate() {
        for k in 0..3 {
            out[k][i] = g[k];
        }
    }
    for p in out.iter_mut() {
        fft.inverse(p, &mut tmp);
    }
    (out, s)
}

/// The whole image with the on-axis node: the primaries, three planes concatenated.
pub fn global(inp: &JointInput, prior: &JointPrior) -> Vec<f64> {
    let m = inp.model;
    let (n, h) = (m.pixels, m.half);
    let (out, s) = restore_box(inp, prior, 0, -(h as isize), -(h as isize), n + 2 * h);
    let nn = n * n;
    let mut x = vec![0.0; 3 * nn];
    for k in 0..3 {
        for j in 0..n {
            for i in 0..n {
                x[k * nn + j * n + i] = out[k][(j + h) * s + i + h].re;
            }
        }
    }
    x
}

/// Every used node's box with its H, blended by the hat weights: the primaries.
pub fn blended(inp: &JointInput, prior: &JointPrior) -> Vec<f64> {
    let m = inp.model;
    let n = m.pixels;
    let j = m.used.len();
    let mut bb = vec![(usize::MAX, usize::MAX, 0usize, 0usize); j];
    for (p, u) in m.weights.iter().enumerate() {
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
    let h = m.half;
    type Part = (usize, isize, isize, Vec<Vec<Complex64>>, usize);
    let parts: Vec<Part> = (0..j)
        .into_par_iter()
        .filter(|&a| bb[a].0 != usize::MAX)
        .map(|a| {
            let (x0, y0, x1, y1) = bb[a];
            let w = (x1 - x0).max(y1 - y0) + 1 + 2 * h;
            let (bx, by) = (x0 as isize - h as isize, y0 as isize - h as isize);
            let (out, s) = restore_box(inp, prior, a, bx, by, w);
            (a, bx, by, out, s)
        })
        .collect();
    let nn = n * n;
    let mut x = vec![0.0; 3 * nn];
    for (a, bx, by, out, s) in parts {
        let (x0, y0, x1, y1) = bb[a];
        for yy in y0..=y1 {
            for xx in x0..=x1 {
                let p = yy * n + xx;
                if let Some(&(_, w)) = m.weights[p].iter().find(|&&(s2, _)| s2 == a) {
                    let (u, v) = ((xx as isize - bx) as usize, (yy as isize - by) as usize);
                    for k in 0..3 {
                        x[k * nn + p] += w * out[k][v * s + u].re;
                    }
                }
            }
        }
    }
    x
}
