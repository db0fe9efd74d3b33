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
//! each row goes through `realfft`'s real-to-complex transform and only the half plane
//! kx <= S / 2 is transformed along columns and multiplied (half the work of a complex
//! transform; the columns a tile at a time, the buffers and plans kept between calls). A gain
//! is therefore taken as Hermitian, G(-f) = conj G(f): true of the blur, its adjoint and every
//! filter here when the kernel is real and the scene's spectral density even, P(-f) = P(f),
//! as a real field's is.

use crate::error::{Error, Result};
use num_complex::Complex64;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::{Fft, FftPlanner};
use std::sync::{Arc, Mutex, OnceLock};

/// Real S x S transforms to and from the half spectrum: `m = S / 2 + 1` columns of
/// frequencies kx = 0 .. m (the first `m * S` values of the transposed layout, `kx * S +
/// ky`). The rows go through `realfft`'s real-to-complex transforms into `Scratch::rows`
/// (`y * m + kx`); a blocked transpose (`transpose` crate) turns them into contiguous columns
/// (`Scratch::cols`, `kx * S + y`), whose complex FFTs along y, product and inverse run
/// [`TILE`] columns to a task; a transpose back and the complex-to-real row transforms give
/// the image. Rows and column tiles are shared out over rayon's threads from S >= [`PAR_MIN`].
struct RealFft2 {
    s: usize,
    m: usize,
    r2c: Arc<dyn RealToComplex<f64>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
}

/// Columns a tile of the column stage holds (8 complex columns' lines, S apart, share one
/// set of an 8- or 12-way L1 cache; 16 thrashed it: a third slower at S = 256).
const TILE: usize = 8;

/// The buffers of one transform: the rows' half spectra (`m * S`), a tile of columns, a row,
/// and the transforms' scratch.
struct Scratch {
    rows: Vec<Complex64>,
    tile: Vec<Complex64>,
    row: Vec<f64>,
    fft: Vec<Complex64>,
    real: Vec<Complex64>,
}

/// One process-wide planner per transform kind: plans are cached by length, so a filter
/// planned again for the same grid reuses the twiddles.
type Planners = (Mutex<FftPlanner<f64>>, Mutex<RealFftPlanner<f64>>);

fn planners() -> &'static Planners {
    static P: OnceLock<Planners> = OnceLock::new();
    P.get_or_init(|| {
        (
            Mutex::new(FftPlanner::new()),
            Mutex::new(RealFftPlanner::new()),
        )
    })
}

impl RealFft2 {
    fn new(s: usize) -> Self {
        let (c, r) = planners();
        let (fwd, inv) = {
            let mut p = c.lock().unwrap_or_else(|e| e.into_inner());
            (p.plan_fft_forward(s), p.plan_fft_inverse(s))
        };
        let (r2c, c2r) = {
            let mut p = r.lock().unwrap_or_else(|e| e.into_inner());
            (p.plan_fft_forward(s), p.plan_fft_inverse(s))
        };
        RealFft2 {
            s,
            m: s / 2 + 1,
            r2c,
            c2r,
            fwd,
            inv,
        }
    }

    fn scratch(&self) -> Scratch {
        let z = Complex64::new(0.0, 0.0);
        let f = self
            .fwd
            .get_inplace_scratch_len()
            .max(self.inv.get_inplace_scratch_len());
        let r = self.r2c.get_scratch_len().max(self.c2r.get_scratch_len());
        Scratch {
            rows: vec![z; self.m * self.s],
            tile: vec![z; TILE * self.s],
            row: vec![0.0; self.s],
            fft: vec![z; f],
            real: vec![z; r],
        }
    }

    /// The half spectra of the rows `row(y)` (each `S` reals; `None` for a row of zeros)
    /// into `b.rows` (`y * m + kx`).
    fn rows_forward<'a>(&self, row: impl Fn(usize) -> Option<&'a [f64]>, b: &mut Scratch) {
        let m = self.m;
        for (y, out) in b.rows.chunks_exact_mut(m).enumerate() {
            match row(y) {
                Some(r) => {
                    b.row.copy_from_slice(r);
                    self.r2c
                        .process_with_scratch(&mut b.row, out, &mut b.real)
                        .expect("lengths planned together");
                }
                None => out.fill(Complex64::new(0.0, 0.0)),
            }
        }
    }

    /// The column stage over the rows' half spectra in `b.rows`: for each tile of columns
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
                for (t, v) in b.rows[y * m + kx0..y * m + kx0 + n].iter().enumerate() {
                    tile[t * s + y] = *v;
                }
            }
            self.fwd.process_with_scratch(tile, &mut b.fft);
            each(kx0, n, tile);
            if back {
                self.inv.process_with_scratch(tile, &mut b.fft);
                for y in 0..s {
                    for (t, v) in b.rows[y * m + kx0..y * m + kx0 + n].iter_mut().enumerate() {
                        *v = tile[t * s + y];
                    }
                }
            }
        }
    }

    /// The real image (normalised by 1 / S^2) of the rows' half spectra in `b.rows`; the
    /// self-conjugate values of each row (kx = 0, and S / 2 for even S) keep their real part,
    /// so the image is that of the Hermitian spectrum the half stands for.
    fn rows_inverse(&self, b: &mut Scratch, out: &mut Vec<f64>) {
        let (s, m) = (self.s, self.m);
        let norm = 1.0 / (s * s) as f64;
        out.resize(s * s, 0.0);
        for (o, r) in out.chunks_exact_mut(s).zip(b.rows.chunks_exact_mut(m)) {
            r[0].im = 0.0;
            if s % 2 == 0 {
                r[m - 1].im = 0.0;
            }
            self.c2r
                .process_with_scratch(r, o, &mut b.real)
                .expect("lengths planned together");
            for v in o.iter_mut() {
                *v *= norm;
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
        // The kernel's rows wrapped onto the grid (centre at the origin); the other rows are
        // zero.
        let mut wrapped = vec![0.0; side * s];
        for ky in 0..side {
            for kx in 0..side {
                wrapped[ky * s + (kx + s - h) % s] += kernel[ky * side + kx];
            }
        }
        let mut b = rfft.scratch();
        rfft.rows_forward(
            |y| {
                let ky = (y + h) % s;
                (ky < side).then(|| &wrapped[ky * s..(ky + 1) * s])
            },
            &mut b,
        );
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
        gain: impl Fn(usize, usize, Complex64) -> Complex64 + Sync,
    ) -> Vec<f64> {
        let mut out = Vec::new();
        self.filtered_into(y, gain, &mut out);
        out
    }

    /// [`Wiener::filtered`] into `out` (resized to S^2), a buffer the caller keeps.
    pub(crate) fn filtered_into(
        &self,
        y: &[f64],
        gain: impl Fn(usize, usize, Complex64) -> Complex64 + Sync,
        out: &mut Vec<f64>,
    ) {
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
        self.rfft.rows_forward(|r| Some(&y[r * s..(r + 1) * s]), b);
        self.rfft.columns(b, true, |kx0, n, tile| {
            let h = &self.h[kx0 * s..(kx0 + n) * s];
            for (t, (col, h)) in tile.chunks_exact_mut(s).zip(h.chunks_exact(s)).enumerate() {
                for (ky, (v, &h)) in col.iter_mut().zip(h).enumerate() {
                    *v *= gain(kx0 + t, ky, h);
                }
            }
        });
        self.rfft.rows_inverse(b, out);
    }

    /// Wiener estimate of the scene from `y` (`s x s`) with white noise of variance
    /// `noise_var` per sample and the scene's power spectral density `psd(fx, fy)` (per
    /// sample, frequencies in cycles per sample; even, `psd(-fx, -fy) = psd(fx, fy)`, and
    /// called on the half plane kx <= S / 2 only).
    pub fn apply(
        &self,
        y: &[f64],
        noise_var: f64,
        psd: &(dyn Fn(f64, f64) -> f64 + Sync),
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
