//! Two-dimensional FFT of a square row-major array with rustfft: rows in parallel (rayon),
//! columns by a blocked transpose. Planned once; scratch is per thread, the transpose buffer
//! is the caller's.

use num_complex::Complex64;
use rayon::prelude::*;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// Forward and inverse plans for an `n` x `n` transform.
#[derive(Clone)]
pub struct Fft2 {
    pub n: usize,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
}

impl std::fmt::Debug for Fft2 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Fft2({0}x{0})", self.n)
    }
}

impl Fft2 {
    /// Plan both directions.
    pub fn new(n: usize, planner: &mut FftPlanner<f64>) -> Self {
        Fft2 {
            n,
            fwd: planner.plan_fft_forward(n),
            inv: planner.plan_fft_inverse(n),
        }
    }

    /// Transform every row in place (unnormalised).
    pub fn rows(&self, data: &mut [Complex64], inverse: bool) {
        let fft = if inverse { &self.inv } else { &self.fwd };
        let len = fft.get_inplace_scratch_len();
        data.par_chunks_mut(self.n).for_each_init(
            || vec![Complex64::new(0.0, 0.0); len],
            |s, row| fft.process_with_scratch(row, s),
        );
    }

    /// `dst = src^T` for n x n arrays.
    pub fn transpose(&self, src: &[Complex64], dst: &mut [Complex64]) {
        let n = self.n;
        const B: usize = 32;
        dst.par_chunks_mut(n * B)
            .enumerate()
            .for_each(|(bj, block)| {
                let j0 = bj * B;
                let rows = block.len() / n;
                for i0 in (0..n).step_by(B) {
                    let i1 = (i0 + B).min(n);
                    for jj in 0..rows {
                        let j = j0 + jj;
                        let out = &mut block[jj * n..(jj + 1) * n];
                        for i in i0..i1 {
                            out[i] = src[i * n + j];
                        }
                    }
                }
            });
    }

    /// Full forward 2D FFT of `data`, leaving the spectrum **transposed** in `tmp`
    /// (`tmp[kx * n + ky]`); `data` is clobbered.
    pub fn forward_t(&self, data: &mut [Complex64], tmp: &mut [Complex64]) {
        self.rows(data, false);
        self.transpose(data, tmp);
        self.rows(tmp, false);
    }

    /// Inverse of [`Fft2::forward_t`]: from the transposed spectrum in `tmp` to the field in
    /// `data`, scaled by 1/n^2; `tmp` is clobbered.
    pub fn inverse_t(&self, tmp: &mut [Complex64], data: &mut [Complex64]) {
        self.rows(tmp, true);
        self.transpose(tmp, data);
        self.rows(data, true);
        let s = 1.0 / (self.n * self.n) as f64;
        data.par_iter_mut().for_each(|c| *c *= s);
    }
}
