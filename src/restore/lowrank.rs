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
                let mut kp = vec![Complex64::new(0.0, 0.0); s * s];
                for ky in 0..side {
                    let yy = (ky + s - half) % s;
                    for kx in 0..side {
                        kp[yy * s + (kx + s - half) % s] = Complex64::new(e[ky * side + kx], 0.0);
                    }
                }
                let mut tmp = Vec::new();
                fft.forward(&mut kp, &mut tmp);
                kp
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

impl Blur for LowRank {
    fn len(&self) -> usize {
        self.n * self.n
    }

    fn forward(&self, z: &[f64]) -> Vec<f64> {
        let s = self.fft.s;
        let parts: Vec<Vec<Complex64>> = (0..self.rank)
            .into_par_iter()
            .map(|k| {
                let m: Vec<f64> = z.iter().zip(&self.coef[k]).map(|(a, b)| a * b).collect();
                let mut a = vec![Complex64::new(0.0, 0.0); s * s];
                self.pad(&m, &mut a);
                let mut tmp = Vec::new();
                self.fft.forward(&mut a, &mut tmp);
                for (v, e) in a.iter_mut().zip(&self.spectra[k]) {
                    *v *= e;
                }
                a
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

    fn adjoint(&self, y: &[f64]) -> Vec<f64> {
        let s = self.fft.s;
        let mut a = vec![Complex64::new(0.0, 0.0); s * s];
        self.pad(y, &mut a);
        let mut tmp = Vec::new();
        self.fft.forward(&mut a, &mut tmp);
        let parts: Vec<Vec<f64>> = (0..self.rank)
            .into_par_iter()
            .map(|k| {
                let mut b: Vec<Complex64> = a
                    .iter()
                    .zip(&self.spectra[k])
                    .map(|(v, e)| v * e.conj())
                    .collect();
                let mut tmp = Vec::new();
                self.fft.inverse(&mut b, &mut tmp);
                let u = self.crop(&b);
                u.iter().zip(&self.coef[k]).map(|(a, c)| a * c).collect()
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
