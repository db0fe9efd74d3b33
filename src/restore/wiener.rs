//! Wiener deconvolution of a shift-invariant blur, one channel on an S x S periodic grid:
//!
//! X^(f) = conj(H(f)) Y(f) / (|H(f)|^2 + sigma^2 / P_x(f)),
//!
//! the linear minimum-mean-square-error estimate of a scene that is a stationary field of
//! power spectral density P_x (per sample) blurred by the kernel of spectrum H and disturbed
//! by white noise of variance sigma^2 per sample (Wiener 1949; e.g. Gonzalez and Woods,
//! "Digital Image Processing", section 5.8). With the crate's unnormalised forward FFT both
//! E|X(f)|^2 and E|N(f)|^2 carry the factor S^2, which cancels. Its mean square error per
//! sample is (1 / S^2) sum_f P_x sigma^2 / (|H|^2 P_x + sigma^2) ([`Wiener::mse`]).
//!
//! [`Wiener::inverse_band`] is the noiseless limit: Y / H where the MTF |H| / |H(0)| is above a
//! floor, zero elsewhere (where the blur left nothing to recover). Spectra are in
//! [`crate::fft2`]'s transposed layout: index `kx * S + ky`.

use crate::error::{Error, Result};
use crate::fft2::Fft2;
use num_complex::Complex64;

/// A planned Wiener filter: the kernel's spectrum on the S x S grid.
pub struct Wiener {
    pub s: usize,
    fft: Fft2,
    h: Vec<Complex64>,
}

/// Signed frequency (cycles per sample) of FFT index `k` on `s` samples.
pub fn frequency(k: usize, s: usize) -> f64 {
    let k = k as f64;
    let s = s as f64;
    if k <= s / 2.0 {
        k / s
    } else {
        k / s - 1.0
    }
}

impl Wiener {
    /// Plan for `kernel` (`side x side`, odd, centred; row-major) on an `s x s` grid.
    pub fn new(kernel: &[f64], side: usize, s: usize) -> Result<Self> {
        if side % 2 == 0 || kernel.len() != side * side || side > s {
            return Err(Error::input(
                "wiener kernel",
                format!("{side} x {side} ({} values) on {s} x {s}", kernel.len()),
                "allowed: an odd square kernel no larger than the grid",
            ));
        }
        let fft = Fft2::new(s);
        let h = side / 2;
        let mut a = vec![Complex64::new(0.0, 0.0); s * s];
        for ky in 0..side {
            for kx in 0..side {
                let (y, x) = ((ky + s - h) % s, (kx + s - h) % s);
                a[y * s + x] += Complex64::new(kernel[ky * side + kx], 0.0);
            }
        }
        let mut tmp = Vec::new();
        fft.forward(&mut a, &mut tmp);
        Ok(Wiener { s, fft, h: a })
    }

    /// The kernel's spectrum (transposed layout).
    pub fn spectrum(&self) -> &[Complex64] {
        &self.h
    }

    /// The spectrum of an image `y` (`s x s`) in the same layout.
    pub fn spectrum_of(&self, y: &[f64]) -> Vec<Complex64> {
        let mut a: Vec<Complex64> = y.iter().map(|&v| Complex64::new(v, 0.0)).collect();
        let mut tmp = Vec::new();
        self.fft.forward(&mut a, &mut tmp);
        a
    }

    fn check(&self, y: &[f64]) -> Result<()> {
        if y.len() != self.s * self.s {
            return Err(Error::input(
                "wiener image",
                format!("{} values", y.len()),
                format!("allowed: {} x {} values", self.s, self.s),
            ));
        }
        Ok(())
    }

    /// `y` through the filter `gain(index, H)` (transposed layout): the FFT, the product, the
    /// inverse. Also the blur itself (`gain = H`) and its adjoint (`conj H`).
    pub(crate) fn filtered(
        &self,
        y: &[f64],
        gain: impl Fn(usize, Complex64) -> Complex64,
    ) -> Vec<f64> {
        let mut a: Vec<Complex64> = y.iter().map(|&v| Complex64::new(v, 0.0)).collect();
        let mut tmp = Vec::new();
        self.fft.forward(&mut a, &mut tmp);
        for (i, (v, &h)) in a.iter_mut().zip(&self.h).enumerate() {
            *v *= gain(i, h);
        }
        self.fft.inverse(&mut a, &mut tmp);
        a.iter().map(|v| v.re).collect()
    }

    /// Wiener estimate of the scene from `y` (`s x s`) with white noise of variance
    /// `noise_var` per sample and the scene's power spectral density `psd(fx, fy)` (per
    /// sample, frequencies in cycles per sample).
    pub fn apply(
        &self,
        y: &[f64],
        noise_var: f64,
        psd: &dyn Fn(f64, f64) -> f64,
    ) -> Result<Vec<f64>> {
        self.check(y)?;
        if !(noise_var.is_finite() && noise_var >= 0.0) {
            return Err(Error::input(
                "wiener noise variance",
                noise_var.to_string(),
                "allowed: a finite variance >= 0",
            ));
        }
        let s = self.s;
        Ok(self.filtered(y, |i, h| {
            let p = psd(frequency(i / s, s), frequency(i % s, s));
            let d = h.norm_sqr()
                + if p > 0.0 {
                    noise_var / p
                } else {
                    f64::INFINITY
                };
            if d.is_finite() && d > 0.0 {
                h.conj() / d
            } else {
                Complex64::new(0.0, 0.0)
            }
        }))
    }

    /// The noiseless inverse where the MTF |H| / |H(0)| exceeds `floor`, zero elsewhere.
    pub fn inverse_band(&self, y: &[f64], floor: f64) -> Result<Vec<f64>> {
        self.check(y)?;
        let dc = self.h[0].norm();
        Ok(self.filtered(y, |_, h| {
            if dc > 0.0 && h.norm() > floor * dc {
                1.0 / h
            } else {
                Complex64::new(0.0, 0.0)
            }
        }))
    }

    /// The filter's expected mean square error per sample for that scene and noise.
    pub fn mse(&self, noise_var: f64, psd: &dyn Fn(f64, f64) -> f64) -> f64 {
        let s = self.s;
        let total: f64 = self
            .h
            .iter()
            .enumerate()
            .map(|(i, h)| {
                let p = psd(frequency(i / s, s), frequency(i % s, s));
                let d = h.norm_sqr() * p + noise_var;
                if d > 0.0 {
                    p * noise_var / d
                } else {
                    0.0
                }
            })
            .sum();
        total / (s * s) as f64
    }
}
