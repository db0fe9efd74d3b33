//! Square 2-D FFTs (a shared room: the render's convolution methods; the restorers keep its layout) (rustfft rows, a transpose, rows again).
//! Forward transforms leave the spectrum transposed; products of two such spectra are in the
//! same layout, and [`Fft2::inverse`] takes that layout back to the image's. Unnormalised
//! forward, inverse divided by S^2 (the crate's convention, `lib.rs`).

use num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// A planned S x S transform.
#[derive(Clone)]
pub struct Fft2 {
    pub s: usize,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
}

/// The smallest size >= `n` whose prime factors are 2, 3 and 5.
pub fn good_size(n: usize) -> usize {
    (n.max(1)..)
        .find(|&m| {
            let mut k = m;
            for p in [2, 3, 5] {
                while k % p == 0 {
                    k /= p;
                }
            }
            k == 1
        })
        .expect("a 5-smooth number exists above any n")
}

fn transpose(a: &mut [Complex64], s: usize, tmp: &mut Vec<Complex64>) {
    tmp.clear();
    tmp.extend_from_slice(a);
    for y in 0..s {
        for x in 0..s {
            a[x * s + y] = tmp[y * s + x];
        }
    }
}

impl Fft2 {
    pub fn new(s: usize) -> Self {
        let mut p = FftPlanner::new();
        Fft2 {
            s,
            fwd: p.plan_fft_forward(s),
            inv: p.plan_fft_inverse(s),
        }
    }

    /// The spectrum of a centred `side x side` kernel (odd side, row-major) wrapped onto the
    /// grid so its centre sits at the origin (the transposed layout of [`Fft2::forward`]).
    pub fn kernel_spectrum(&self, kernel: &[f64], side: usize) -> Vec<Complex64> {
        let (s, half) = (self.s, side / 2);
        let mut kp = vec![Complex64::new(0.0, 0.0); s * s];
        for ky in 0..side {
            let yy = (ky + s - half) % s;
            for kx in 0..side {
                kp[yy * s + (kx + s - half) % s] = Complex64::new(kernel[ky * side + kx], 0.0);
            }
        }
        let mut tmp = Vec::new();
        self.forward(&mut kp, &mut tmp);
        kp
    }

    /// Forward, in place; leaves the spectrum transposed.
    pub fn forward(&self, a: &mut [Complex64], tmp: &mut Vec<Complex64>) {
        self.fwd.process(a);
        transpose(a, self.s, tmp);
        self.fwd.process(a);
    }

    /// Inverse of a transposed spectrum, in place, normalised.
    pub fn inverse(&self, a: &mut [Complex64], tmp: &mut Vec<Complex64>) {
        self.inv.process(a);
        transpose(a, self.s, tmp);
        self.inv.process(a);
        let k = 1.0 / (self.s * self.s) as f64;
        for v in a.iter_mut() {
            *v *= k;
        }
    }
}
