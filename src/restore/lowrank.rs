//! The space-variant forward model of one channel as a [`Blur`]: the model's node kernels
//! (`render::model`) decomposed into orthonormal eigen-PSFs E_k (the renderer's low-rank
//! method, Lauer 2002; Flicker and Denis 2005), each pixel's kernel sum_k c_k(p) E_k with the
//! node coefficients blended by the renderer's hat weights:
//!
//! forward: y = sum_k E_k (*) (c_k . z), adjoint: z = sum_k c_k . (E_k (x) y)
//!
//! ((*) convolution, (x) correlation), both linear (the grid padded by the kernel's reach, so
//! nothing wraps), by FFT with the eigen-PSFs' spectra computed once. A forward and an adjoint
//! cost 2 (rank + 1) FFTs of the padded grid. Each pixel's coefficients are scaled so its
//! kernel sums to one, as every node kernel does.

use super::rl::Blur;
use crate::fft2::{good_size, Fft2};
use crate::render::model::Model;
use nalgebra::{DMatrix, SymmetricEigen};
use num_complex::Complex64;
use rayon::prelude::*;

/// A channel's low-rank blur.
pub struct LowRank {
    n: usize,
    half: usize,
    fft: Fft2,
    /// Eigen-PSF spectra on the padded grid.
    spectra: Vec<Vec<Complex64>>,
    /// Per component, per pixel: c_k(p).
    coef: Vec<Vec<f64>>,
    /// Kernel energy left out by the truncation, relative.
    pub energy_left: f64,
    pub rank: usize,
}

impl LowRank {
    /// Channel `c` of `model`: the fewest components that leave at most `energy_tol` of the
    /// node kernels' energy out, at most `rank`.
    pub fn new(model: &Model, c: usize, rank: usize, energy_tol: f64) -> LowRank {
        let kernels: Vec<&Vec<f64>> = model.kernels.iter().map(|k| &k[c]).collect();
        Self::from_nodes(
            model.pixels,
            model.half,
            &kernels,
            &model.weights,
            rank,
            energy_tol,
        )
    }

    /// The blur of node `kernels` (`2 half + 1` a side, unit sum) blended by per-pixel
    /// `weights` on an `n x n` grid.
    pub fn from_nodes(
        n: usize,
        half: usize,
        kernels: &[&Vec<f64>],
        weights: &[Vec<(usize, f64)>],
        rank: usize,
        energy_tol: f64,
    ) -> LowRank {
        let side = 2 * half + 1;
        let j = kernels.len();
        let rows: Vec<Vec<f64>> = (0..j)
            .into_par_iter()
            .map(|a| {
                (0..j)
                    .map(|b| kernels[a].iter().zip(kernels[b]).map(|(x, y)| x * y).sum())
                    .collect()
            })
            .collect();
        let eig = SymmetricEigen::new(DMatrix::from_fn(j, j, |a, b| rows[a][b]));
        let mut order: Vec<usize> = (0..j).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let total: f64 = eig.eigenvalues.iter().map(|v| v.max(0.0)).sum();
        let positive = order
            .iter()
            .take(rank.max(1))
            .take_while(|&&i| eig.eigenvalues[i] > 0.0)
            .count()
            .max(1);
        let mut r = 1;
        let mut acc = eig.eigenvalues[order[0]].max(0.0);
        while r < positive && total > 0.0 && (total - acc) / total > energy_tol {
            acc += eig.eigenvalues[order[r]].max(0.0);
            r += 1;
        }
        let kept: f64 = order[..r]
            .iter()
            .map(|&i| eig.eigenvalues[i].max(0.0))
            .sum();
        let s = good_size(n + 2 * half);
        let fft = Fft2::new(s);
        let spectra: Vec<Vec<Complex64>> = order[..r]
            .par_iter()
            .map(|&k| {
                let l = eig.eigenvalues[k].max(f64::MIN_POSITIVE).sqrt();
                let mut e = vec![0.0; side * side];
                for (a, kern) in kernels.iter().enumerate() {
                    let v = eig.eigenvectors[(a, k)] / l;
                    for (o, x) in e.iter_mut().zip(kern.iter()) {
                        *o += v * x;
                    }
                }
                fft.kernel_spectrum(&e, side)
            })
            .collect();
        let node_coef: Vec<Vec<f64>> = (0..j)
            .map(|a| {
                order[..r]
                    .iter()
                    .map(|&k| eig.eigenvalues[k].max(0.0).sqrt() * eig.eigenvectors[(a, k)])
                    .collect()
            })
            .collect();
        // Every node kernel has unit sum, so every pixel's must: the truncation's error in the
        // sum is divided out (it would otherwise let a pixel whose kernel sums near zero grow
        // without bound under Richardson-Lucy's multiplicative step).
        let sums: Vec<f64> = order[..r]
            .iter()
            .map(|&k| {
                let l = eig.eigenvalues[k].max(f64::MIN_POSITIVE).sqrt();
                kernels
                    .iter()
                    .enumerate()
                    .map(|(a, kern)| eig.eigenvectors[(a, k)] / l * kern.iter().sum::<f64>())
                    .sum()
            })
            .collect();
        let mut coef: Vec<Vec<f64>> = (0..r)
            .map(|k| {
                weights
                    .iter()
                    .map(|u| u.iter().map(|&(a, w)| w * node_coef[a][k]).sum())
                    .collect()
            })
            .collect();
        for p in 0..n * n {
            let total: f64 = (0..r).map(|k| coef[k][p] * sums[k]).sum();
            if total > 0.0 && !weights[p].is_empty() {
                for c in coef.iter_mut() {
                    c[p] /= total;
                }
            }
        }
        LowRank {
            n,
            half,
            fft,
            spectra,
            coef,
            energy_left: if total > 0.0 {
                ((total - kept) / total).max(0.0)
            } else {
                0.0
            },
            rank: r,
        }
    }

    fn pad(&self, x: &[f64], out: &mut [Complex64]) {
        let (n, h, s) = (self.n, self.half, self.fft.s);
        out.fill(Complex64::new(0.0, 0.0));
        for y in 0..n {
            for i in 0..n {
                out[(y + h) * s + i + h] = Complex64::new(x[y * n + i], 0.0);
            }
        }
    }

    fn crop(&self, a: &[Complex64]) -> Vec<f64> {
        let (n, h, s) = (self.n, self.half, self.fft.s);
        let mut out = vec![0.0; n * n];
        for y in 0..n {
            for i in 0..n {
                out[y * n + i] = a[(y + h) * s + i + h].re;
            }
        }
        out
    }
}

/// The index of -f on an `s x s` spectrum (either layout: both axes negate).
fn negated(i: usize, s: usize) -> usize {
    let (u, v) = (i / s, i % s);
    ((s - u) % s) * s + (s - v) % s
}

impl Blur for LowRank {
    fn len(&self) -> usize {
        self.n * self.n
    }

    /// Two components per complex FFT: the transform Z of a + i b (both real) splits into
    /// A(f) = (Z(f) + conj Z(-f)) / 2 and B(f) = (Z(f) - conj Z(-f)) / 2i, so a forward costs
    /// ceil(rank / 2) + 1 FFTs.
    fn forward(&self, z: &[f64]) -> Vec<f64> {
        let s = self.fft.s;
        let pairs: Vec<usize> = (0..self.rank).step_by(2).collect();
        let parts: Vec<Vec<Complex64>> = pairs
            .into_par_iter()
            .map(|k| {
                let two = k + 1 < self.rank;
                let (n, h) = (self.n, self.half);
                let mut a = vec![Complex64::new(0.0, 0.0); s * s];
                for y in 0..n {
                    for i in 0..n {
                        let p = y * n + i;
                        let im = if two { z[p] * self.coef[k + 1][p] } else { 0.0 };
                        a[(y + h) * s + i + h] = Complex64::new(z[p] * self.coef[k][p], im);
                    }
                }
                let mut tmp = Vec::new();
                self.fft.forward(&mut a, &mut tmp);
                if !two {
                    for (v, e) in a.iter_mut().zip(&self.spectra[k]) {
                        *v *= e;
                    }
                    return a;
                }
                let half = Complex64::new(0.5, 0.0);
                let mhalf_i = Complex64::new(0.0, -0.5);
                (0..s * s)
                    .map(|i| {
                        let zf = a[i];
                        let zn = a[negated(i, s)].conj();
                        (zf + zn) * half * self.spectra[k][i]
                            + (zf - zn) * mhalf_i * self.spectra[k + 1][i]
                    })
                    .collect()
            })
            .collect();
        let mut acc = vec![Complex64::new(0.0, 0.0); s * s];
        for p in &parts {
            for (o, v) in acc.iter_mut().zip(p) {
                *o += v;
            }
        }
        let mut tmp = Vec::new();
        self.fft.inverse(&mut acc, &mut tmp);
        self.crop(&acc)
    }

    /// Two components per inverse FFT: Y conj(E_k) is Hermitian (real kernels, real y), so
    /// the inverse of Y conj(E_a) + i Y conj(E_b) is u_a + i u_b.
    fn adjoint(&self, y: &[f64]) -> Vec<f64> {
        let s = self.fft.s;
        let mut a = vec![Complex64::new(0.0, 0.0); s * s];
        self.pad(y, &mut a);
        let mut tmp = Vec::new();
        self.fft.forward(&mut a, &mut tmp);
        let pairs: Vec<usize> = (0..self.rank).step_by(2).collect();
        let parts: Vec<Vec<f64>> = pairs
            .into_par_iter()
            .map(|k| {
                let two = k + 1 < self.rank;
                let i_unit = Complex64::new(0.0, 1.0);
                let mut b: Vec<Complex64> = if two {
                    a.iter()
                        .zip(&self.spectra[k])
                        .zip(&self.spectra[k + 1])
                        .map(|((v, e), f)| v * e.conj() + i_unit * v * f.conj())
                        .collect()
                } else {
                    a.iter()
                        .zip(&self.spectra[k])
                        .map(|(v, e)| v * e.conj())
                        .collect()
                };
                let mut tmp = Vec::new();
                self.fft.inverse(&mut b, &mut tmp);
                let (n, h) = (self.n, self.half);
                let mut u = vec![0.0; n * n];
                for yy in 0..n {
                    for i in 0..n {
                        let p = yy * n + i;
                        let v = b[(yy + h) * s + i + h];
                        u[p] = v.re * self.coef[k][p]
                            + if two { v.im * self.coef[k + 1][p] } else { 0.0 };
                    }
                }
                u
            })
            .collect();
        let mut out = vec![0.0; self.n * self.n];
        for p in &parts {
            for (o, v) in out.iter_mut().zip(p) {
                *o += v;
            }
        }
        out
    }
}

/// A channel's blur by wavelength (`render::model::Spectral`): y = sum_l B_l W_l (a_l . z),
/// each wavelength's share a_l of the channel, carried by its lateral-colour warp W_l and
/// blurred by its registered low-rank B_l. Exact lateral colour where the shifted kernels of
/// [`LowRank::new`] blend displaced images between nodes.
pub struct ChannelBlur<'a> {
    model: &'a Model,
    parts: Vec<(&'a [f64], usize, LowRank)>,
}

impl<'a> ChannelBlur<'a> {
    /// Channel `c` of `model`, each wavelength's basis as [`LowRank::from_nodes`].
    pub fn new(model: &'a Model, c: usize, rank: usize, energy_tol: f64) -> Self {
        let parts = model.shares[c]
            .iter()
            .map(|(l, share)| {
                let sp = &model.spectral[*l];
                let ks: Vec<&Vec<f64>> = sp.kernels.iter().collect();
                let lr =
                    LowRank::from_nodes(model.pixels, sp.half, &ks, &sp.weights, rank, energy_tol);
                (share.as_slice(), *l, lr)
            })
            .collect();
        ChannelBlur { model, parts }
    }

    /// The largest rank and kernel energy left out over the wavelengths.
    pub fn rank(&self) -> usize {
        self.parts.iter().map(|p| p.2.rank).max().unwrap_or(0)
    }

    pub fn energy_left(&self) -> f64 {
        self.parts
            .iter()
            .map(|p| p.2.energy_left)
            .fold(0.0, f64::max)
    }
}

impl Blur for ChannelBlur<'_> {
    fn len(&self) -> usize {
        self.model.pixels * self.model.pixels
    }

    fn forward(&self, z: &[f64]) -> Vec<f64> {
        let n = self.model.pixels;
        let mut out = vec![0.0; n * n];
        for (share, l, lr) in &self.parts {
            let a: Vec<f64> = z.iter().zip(share.iter()).map(|(v, s)| v * s).collect();
            let w = self.model.spectral[*l].warp(&a, n);
            for (o, v) in out.iter_mut().zip(lr.forward(&w)) {
                *o += v;
            }
        }
        out
    }

    fn adjoint(&self, y: &[f64]) -> Vec<f64> {
        let n = self.model.pixels;
        let mut out = vec![0.0; n * n];
        for (share, l, lr) in &self.parts {
            let u = self.model.spectral[*l].warp_adjoint(&lr.adjoint(y), n);
            for ((o, v), s) in out.iter_mut().zip(u).zip(share.iter()) {
                *o += v * s;
            }
        }
        out
    }
}

/// The three channels' blur of the scene's display primaries, jointly
/// (`render::model::Spectral`): per kept wavelength l, the relative radiance of primaries u
/// at each reference pixel is `primaries_l . u`, carried to the sensor by its lateral-colour
/// warp W_l and blurred by its low-rank B_l once, then shared among the channels by their
/// responses:
///
/// y_c = (1 / s) sum_l resp_c(l) B_l W_l (G_l . (primaries_l . u)),
///
/// one blur per wavelength for all three channels. Exact for any scene in the display's
/// span, where [`ChannelBlur`] gives every source its channel's white-spectrum kernel (a blue
/// bar seen by the B channel through 450 nm only, not white's 450 and 532 nm). The scale s
/// (the brightest pixel's white DN) keeps the adjoint of ones near 1, as a unit-sum blur's
/// is, so Richardson-Lucy's TV weight means what it means on one channel. The three planes
/// are concatenated R, G, B (`3 n^2` values, in and out).
pub struct JointBlur<'a> {
    model: &'a Model,
    parts: Vec<(usize, LowRank)>,
    scale: f64,
}

impl<'a> JointBlur<'a> {
    /// Every kept wavelength of `model`, each basis as [`LowRank::from_nodes`].
    pub fn new(model: &'a Model, rank: usize, energy_tol: f64) -> Self {
        let parts = (0..model.spectral.len())
            .map(|l| {
                let sp = &model.spectral[l];
                let ks: Vec<&Vec<f64>> = sp.kernels.iter().collect();
                let lr =
                    LowRank::from_nodes(model.pixels, sp.half, &ks, &sp.weights, rank, energy_tol);
                (l, lr)
            })
            .collect();
        let peak = model.flat.iter().flatten().copied().fold(0.0, f64::max);
        JointBlur {
            model,
            parts,
            scale: if peak > 0.0 { peak } else { 1.0 },
        }
    }

    /// The largest rank and kernel energy left out over the wavelengths.
    pub fn rank(&self) -> usize {
        self.parts.iter().map(|p| p.1.rank).max().unwrap_or(0)
    }

    pub fn energy_left(&self) -> f64 {
        self.parts
            .iter()
            .map(|p| p.1.energy_left)
            .fold(0.0, f64::max)
    }

    /// The ideal image t_c of the estimate `u` (`render::model`'s definition: each channel's
    /// signal relative to white, no blur): [`Model::ideal_of_primaries`] of u / s.
    pub fn ideal(&self, u: &[f64]) -> [Vec<f64>; 3] {
        let x: Vec<f64> = u.iter().map(|v| v / self.scale).collect();
        self.model.ideal_of_primaries(&x)
    }

    /// The estimate `u` whose ideal image is `t` ([`Model::primaries_of_ideal`] times s).
    pub fn from_ideal(&self, t: &[Vec<f64>; 3]) -> Vec<f64> {
        self.model
            .primaries_of_ideal(t)
            .into_iter()
            .map(|v| v * self.scale)
            .collect()
    }
}

impl Blur for JointBlur<'_> {
    fn len(&self) -> usize {
        3 * self.model.pixels * self.model.pixels
    }

    fn forward(&self, u: &[f64]) -> Vec<f64> {
        let n = self.model.pixels;
        let m = n * n;
        let blurred: Vec<Vec<f64>> = self
            .parts
            .par_iter()
            .map(|(l, lr)| {
                let sp = &self.model.spectral[*l];
                let v: Vec<f64> = (0..m)
                    .map(|q| {
                        sp.white[q] * (0..3).map(|k| sp.primaries[k] * u[k * m + q]).sum::<f64>()
                    })
                    .collect();
                lr.forward(&sp.warp(&v, n))
            })
            .collect();
        let mut out = vec![0.0; 3 * m];
        for ((l, _), b) in self.parts.iter().zip(&blurred) {
            let sp = &self.model.spectral[*l];
            for c in 0..3 {
                let r = sp.resp[c] / self.scale;
                for (o, v) in out[c * m..(c + 1) * m].iter_mut().zip(b) {
                    *o += r * v;
                }
            }
        }
        out
    }

    fn adjoint(&self, y: &[f64]) -> Vec<f64> {
        let n = self.model.pixels;
        let m = n * n;
        let back: Vec<Vec<f64>> = self
            .parts
            .par_iter()
            .map(|(l, lr)| {
                let sp = &self.model.spectral[*l];
                let a: Vec<f64> = (0..m)
                    .map(|p| (0..3).map(|c| sp.resp[c] * y[c * m + p]).sum::<f64>() / self.scale)
                    .collect();
                sp.warp_adjoint(&lr.adjoint(&a), n)
            })
            .collect();
        let mut out = vec![0.0; 3 * m];
        for ((l, _), b) in self.parts.iter().zip(&back) {
            let sp = &self.model.spectral[*l];
            for k in 0..3 {
                let g = sp.primaries[k];
                for ((o, v), w) in out[k * m..(k + 1) * m].iter_mut().zip(b).zip(&sp.white) {
                    *o += g * w * v;
                }
            }
        }
        out
    }
}
