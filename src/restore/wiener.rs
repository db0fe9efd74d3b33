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
//!
//! The filters run on real-to-complex transforms: a real image's spectrum is Hermitian, so
//! two real rows share one complex row FFT and only the half plane kx <= S / 2 is transformed
//! along columns and multiplied (half the work of a complex transform; the columns a tile at
//! a time, the buffers kept between calls). A gain is therefore taken as Hermitian,
//! G(-f) = conj G(f): true of the blur, its adjoint and every filter here when the kernel is
//! real and the scene's spectral density even, P(-f) = P(f), as a real field's is.

use crate::error::{Error, Result};
use num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use std::sync::{Arc, Mutex, OnceLock};

/// Real S x S transforms to and from the half spectrum: `m = S / 2 + 1` columns of
/// frequencies kx = 0 .. m (the first `m * S` values of the transposed layout, `kx * S +
/// ky`). The row stage keeps each row's half spectrum (`y * m + kx`, in `Scratch::work`); the
/// column stage takes [`TILE`] columns at a time into a buffer the cache holds, transforms
/// them there and, for a filter, multiplies and transforms them back before they leave it.
struct RealFft2 {
    s: usize,
    m: usize,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
}

/// Columns a tile of the column stage holds.
const TILE: usize = 16;

/// The buffers of one transform: the rows' half spectra (`m * S`), a tile of columns, a row
/// and the FFTs' scratch.
struct Scratch {
    work: Vec<Complex64>,
    tile: Vec<Complex64>,
    row: Vec<Complex64>,
    fft: Vec<Complex64>,
}

impl RealFft2 {
    fn new(s: usize) -> Self {
        let mut p = FftPlanner::new();
        RealFft2 {
            s,
            m: s / 2 + 1,
            fwd: p.plan_fft_forward(s),
            inv: p.plan_fft_inverse(s),
        }
    }

    fn scratch(&self) -> Scratch {
        let z = Complex64::new(0.0, 0.0);
        let f = self
            .fwd
            .get_inplace_scratch_len()
            .max(self.inv.get_inplace_scratch_len());
        Scratch {
            work: vec![z; self.m * self.s],
            tile: vec![z; TILE * self.s],
            row: vec![z; self.s],
            fft: vec![z; f],
        }
    }

    /// The half spectra of the rows of the real image `x` into `b.work`. Rows 2j and 2j + 1
    /// are the real and imaginary parts of one complex row, whose FFT Z is taken apart:
    /// R0(k) = (Z(k) + conj Z(-k)) / 2, R1(k) = (Z(k) - conj Z(-k)) / 2i. Rows of zeros (a
    /// kernel's) have a zero spectrum.
    fn rows_forward(&self, x: &[f64], b: &mut Scratch) {
        let (s, m) = (self.s, self.m);
        let half_i = Complex64::new(0.0, -0.5);
        for j in 0..s.div_ceil(2) {
            let r0 = &x[2 * j * s..(2 * j + 1) * s];
            let r1 = x.get((2 * j + 1) * s..(2 * j + 2) * s);
            let (w0, w1) = b.work[2 * j * m..].split_at_mut(m);
            if r0.iter().chain(r1.unwrap_or(&[])).all(|&v| v == 0.0) {
                w0.fill(Complex64::new(0.0, 0.0));
                if r1.is_some() {
                    w1[..m].fill(Complex64::new(0.0, 0.0));
                }
                continue;
            }
            let z = &mut b.row;
            match r1 {
                Some(r1) => {
                    for ((z, &a), &c) in z.iter_mut().zip(r0).zip(r1) {
                        *z = Complex64::new(a, c);
                    }
                }
                None => {
                    for (z, &a) in z.iter_mut().zip(r0) {
                        *z = Complex64::new(a, 0.0);
                    }
                }
            }
            self.fwd.process_with_scratch(z, &mut b.fft);
            if r1.is_some() {
                let (a, c) = (z[0], z[0].conj());
                w0[0] = (a + c) * 0.5;
                w1[0] = (a - c) * half_i;
                for k in 1..m {
                    let (a, c) = (z[k], z[s - k].conj());
                    w0[k] = (a + c) * 0.5;
                    w1[k] = (a - c) * half_i;
                }
            } else {
                w0.copy_from_slice(&z[..m]);
            }
        }
    }

    /// The real image (normalised by 1 / S^2) of the rows' half spectra in `b.work`, row by
    /// row onto the end of `out`; the self-conjugate columns (kx = 0, and S / 2 for even S) keep their real part,
    /// so the image is that of the Hermitian spectrum the half stands for.
    fn rows_inverse(&self, b: &mut Scratch, out: &mut Vec<f64>) {
        let (s, m) = (self.s, self.m);
        let norm = 1.0 / (s * s) as f64;
        let re = |v: Complex64| Complex64::new(v.re, 0.0);
        let zeros = vec![Complex64::new(0.0, 0.0); m];
        // Rows 2j and 2j + 1 from one complex row: Z = R0 + i R1 on the whole row (k < m the
        // stored halves, k >= m their mirror images), inverted.
        for j in 0..s.div_ceil(2) {
            let a = &b.work[2 * j * m..(2 * j + 1) * m];
            let two = 2 * j + 1 < s;
            let c = if two {
                &b.work[(2 * j + 1) * m..(2 * j + 2) * m]
            } else {
                &zeros[..]
            };
            let z = &mut b.row;
            let pair = |p: Complex64, q: Complex64| Complex64::new(p.re - q.im, p.im + q.re);
            for (k, v) in z[..m].iter_mut().enumerate() {
                *v = pair(a[k], c[k]);
            }
            for k in m..s {
                z[k] = pair(a[s - k].conj(), c[s - k].conj());
            }
            z[0] = pair(re(a[0]), re(c[0]));
            if s % 2 == 0 {
                z[s / 2] = pair(re(a[s / 2]), re(c[s / 2]));
            }
            self.inv.process_with_scratch(z, &mut b.fft);
            out.extend(z.iter().map(|v| v.re * norm));
            if two {
                out.extend(z.iter().map(|v| v.im * norm));
            }
        }
    }

    /// The column stage over the rows' half spectra in `b.work`: for each tile of columns
    /// kx0 .. kx0 + n, their FFTs along y (tile row t is column kx0 + t, index ky), handed to
    /// `each(kx0, n, tile)`; with `back`, the tile (as `each` left it) is transformed back and
    /// written over the columns.
    fn columns(
        &self,
        b: &mut Scratch,
        back: bool,
        mut each: impl FnMut(usize, usize, &mut [Complex64]),
    ) {
        let (s, m) = (self.s, self.m);
        for kx0 in (0..m).step_by(TILE) {
            let n = TILE.min(m - kx0);
            let tile = &mut b.tile[..n * s];
            for y in 0..s {
                for (t, v) in b.work[y * m + kx0..y * m + kx0 + n].iter().enumerate() {
                    tile[t * s + y] = *v;
                }
            }
            self.fwd.process_with_scratch(tile, &mut b.fft);
            each(kx0, n, tile);
            if back {
                self.inv.process_with_scratch(tile, &mut b.fft);
                for y in 0..s {
                    for (t, v) in b.work[y * m + kx0..y * m + kx0 + n].iter_mut().enumerate() {
                        *v = tile[t * s + y];
                    }
                }
            }
        }
    }
}

/// The index of frequency -k on `s` samples.
fn neg(k: usize, s: usize) -> usize {
    if k == 0 {
        0
    } else {
        s - k
    }
}

/// A planned Wiener filter: the kernel's spectrum on the S x S grid.
pub struct Wiener {
    pub s: usize,
    rfft: RealFft2,
    /// The kernel's spectrum on the half plane kx <= S / 2 (`kx * S + ky`).
    h: Vec<Complex64>,
    full: OnceLock<Vec<Complex64>>,
    /// Buffers kept between calls (a call that finds them taken makes its own).
    scratch: Mutex<Scratch>,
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
        let rfft = RealFft2::new(s);
        let h = side / 2;
        let mut a = vec![0.0; s * s];
        for ky in 0..side {
            for kx in 0..side {
                let (y, x) = ((ky + s - h) % s, (kx + s - h) % s);
                a[y * s + x] += kernel[ky * side + kx];
            }
        }
        let mut b = rfft.scratch();
        rfft.rows_forward(&a, &mut b);
        let mut spec = vec![Complex64::new(0.0, 0.0); rfft.m * s];
        rfft.columns(&mut b, false, |kx0, n, tile| {
            spec[kx0 * s..(kx0 + n) * s].copy_from_slice(tile);
        });
        Ok(Wiener {
            s,
            rfft,
            h: spec,
            full: OnceLock::new(),
            scratch: Mutex::new(b),
        })
    }

    /// The kernel's spectrum (transposed layout, the whole plane: the half kx > S / 2 is
    /// filled in by the Hermitian symmetry of a real kernel's spectrum on the first call).
    pub fn spectrum(&self) -> &[Complex64] {
        self.full.get_or_init(|| {
            let (s, m) = (self.s, self.rfft.m);
            let mut spec = vec![Complex64::new(0.0, 0.0); s * s];
            spec[..m * s].copy_from_slice(&self.h);
            for kx in m..s {
                for ky in 0..s {
                    spec[kx * s + ky] = spec[(s - kx) * s + neg(ky, s)].conj();
                }
            }
            spec
        })
    }

    /// The spectrum of an image `y` (`s x s`) in the same layout.
    pub fn spectrum_of(&self, y: &[f64]) -> Vec<Complex64> {
        let mut a: Vec<Complex64> = y.iter().map(|&v| Complex64::new(v, 0.0)).collect();
        let mut tmp = Vec::new();
        crate::fft2::Fft2::new(self.s).forward(&mut a, &mut tmp);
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

    /// `y` through the filter `gain(kx, ky, H)` (FFT indices, called on the half plane
    /// kx <= S / 2 and taken as Hermitian): the FFT, the product, the inverse. Also the blur
    /// itself (`gain = H`) and its adjoint (`conj H`).
    pub(crate) fn filtered(
        &self,
        y: &[f64],
        gain: impl Fn(usize, usize, Complex64) -> Complex64,
    ) -> Vec<f64> {
        let mut kept = self.scratch.try_lock().ok();
        let mut own;
        let b = match kept.as_deref_mut() {
            Some(b) => b,
            None => {
                own = self.rfft.scratch();
                &mut own
            }
        };
        let s = self.s;
        self.rfft.rows_forward(y, b);
        self.rfft.columns(b, true, |kx0, n, tile| {
            let h = &self.h[kx0 * s..(kx0 + n) * s];
            for (t, (col, h)) in tile.chunks_exact_mut(s).zip(h.chunks_exact(s)).enumerate() {
                for (ky, (v, &h)) in col.iter_mut().zip(h).enumerate() {
                    *v *= gain(kx0 + t, ky, h);
                }
            }
        });
        let mut out = Vec::with_capacity(y.len());
        self.rfft.rows_inverse(b, &mut out);
        out
    }

    /// Wiener estimate of the scene from `y` (`s x s`) with white noise of variance
    /// `noise_var` per sample and the scene's power spectral density `psd(fx, fy)` (per
    /// sample, frequencies in cycles per sample; even, `psd(-fx, -fy) = psd(fx, fy)`, and
    /// called on the half plane kx <= S / 2 only).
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
        let f: Vec<f64> = (0..self.s).map(|k| frequency(k, self.s)).collect();
        Ok(self.filtered(y, |kx, ky, h| {
            let p = psd(f[kx], f[ky]);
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
        Ok(self.filtered(y, |_, _, h| {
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
            .spectrum()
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
