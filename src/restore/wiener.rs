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
//!
//! Precision ([`Precision`]): the transforms run in `f64` ([`Wiener::new`]) or in `f32`
//! ([`Wiener::with_precision`]); images, kernels, gains and the kernel's spectrum are `f64`
//! either way, converted at the transform's edges. `f32` halves the memory the transforms
//! stream and doubles their SIMD width (`examples/bench_restore` charts both against
//! scikit-image); its rounding, about 1e-7 of the image's level times log2 S, is four orders
//! below a 12-bit capture's quantisation step (2.4e-4 of white), so a restoration of a sensor
//! capture cannot tell the two apart, while a test against an exact answer at 1e-12 needs
//! `f64`.

use crate::error::{Error, Result};
use num_complex::{Complex, Complex64};
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::{Fft, FftNum, FftPlanner};
use std::sync::{Arc, Mutex, OnceLock};

/// The arithmetic the transforms run in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// Double precision: rounding about 1e-16 of the image's level (the exact-answer tests).
    #[default]
    F64,
    /// Single precision: rounding about 1e-7 of the image's level, at about twice the speed.
    F32,
}

/// A transform sample type: `f32` or `f64`, converted to and from the `f64` of the API.
pub(crate) trait Sample: FftNum {
    fn of(v: f64) -> Self;
    fn get(self) -> f64;
}

impl Sample for f32 {
    #[inline(always)]
    fn of(v: f64) -> Self {
        v as f32
    }
    #[inline(always)]
    fn get(self) -> f64 {
        self as f64
    }
}

impl Sample for f64 {
    #[inline(always)]
    fn of(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn get(self) -> f64 {
        self
    }
}

/// Real S x S transforms to and from the half spectrum: `m = S / 2 + 1` columns of
/// frequencies kx = 0 .. m (the first `m * S` values of the transposed layout, `kx * S +
/// ky`). The rows go through `realfft`'s real-to-complex transforms into `Scratch::rows`
/// (`y * m + kx`); the column stage gathers [`TILE`] columns at a time into contiguous lines
/// (`Scratch::tile`, `t * S + y`), runs their complex FFTs along y, the product and the
/// inverse, and scatters them back; the complex-to-real row transforms give the image. One
/// thread: rayon over row blocks and column tiles ran 1.5 x slower on this project's 2-core
/// machines at S = 512 and 1024 (measured twice, with `transpose`-crate transposes and with a
/// column-major buffer), so the threads go to the channels and images instead.
struct RealFft2<T: Sample> {
    s: usize,
    m: usize,
    r2c: Arc<dyn RealToComplex<T>>,
    c2r: Arc<dyn ComplexToReal<T>>,
    fwd: Arc<dyn Fft<T>>,
    inv: Arc<dyn Fft<T>>,
}

/// Columns a tile of the column stage holds (8 complex columns' lines, S apart, share one
/// set of an 8- or 12-way L1 cache; 16 thrashed it: a third slower at S = 256).
const TILE: usize = 8;

/// The buffers of one transform: the rows' half spectra (`m * S`), a tile of columns, a row,
/// and the transforms' scratch.
struct Scratch<T: Sample> {
    rows: Vec<Complex<T>>,
    tile: Vec<Complex<T>>,
    row: Vec<T>,
    fft: Vec<Complex<T>>,
    real: Vec<Complex<T>>,
}

/// One process-wide planner per transform kind and precision: plans are cached by length, so
/// a filter planned again for the same grid reuses the twiddles.
type Planners<T> = (Mutex<FftPlanner<T>>, Mutex<RealFftPlanner<T>>);

fn planners_f64() -> &'static Planners<f64> {
    static P: OnceLock<Planners<f64>> = OnceLock::new();
    P.get_or_init(|| {
        (
            Mutex::new(FftPlanner::new()),
            Mutex::new(RealFftPlanner::new()),
        )
    })
}

fn planners_f32() -> &'static Planners<f32> {
    static P: OnceLock<Planners<f32>> = OnceLock::new();
    P.get_or_init(|| {
        (
            Mutex::new(FftPlanner::new()),
            Mutex::new(RealFftPlanner::new()),
        )
    })
}

impl<T: Sample> RealFft2<T> {
    fn new(s: usize, (c, r): &Planners<T>) -> Self {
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

    fn scratch(&self) -> Scratch<T> {
        let z = Complex::new(T::zero(), T::zero());
        let f = self
            .fwd
            .get_inplace_scratch_len()
            .max(self.inv.get_inplace_scratch_len());
        let r = self.r2c.get_scratch_len().max(self.c2r.get_scratch_len());
        Scratch {
            rows: vec![z; self.m * self.s],
            tile: vec![z; TILE * self.s],
            row: vec![T::zero(); self.s],
            fft: vec![z; f],
            real: vec![z; r],
        }
    }

    /// The half spectra of the rows `row(y)` (each `S` reals; `None` for a row of zeros)
    /// into `b.rows` (`y * m + kx`).
    fn rows_forward<'a>(&self, row: impl Fn(usize) -> Option<&'a [f64]>, b: &mut Scratch<T>) {
        let m = self.m;
        for (y, out) in b.rows.chunks_exact_mut(m).enumerate() {
            match row(y) {
                Some(r) => {
                    for (d, &v) in b.row.iter_mut().zip(r) {
                        *d = T::of(v);
                    }
                    self.r2c
                        .process_with_scratch(&mut b.row, out, &mut b.real)
                        .expect("lengths planned together");
                }
                None => out.fill(Complex::new(T::zero(), T::zero())),
            }
        }
    }

    /// The column stage over the rows' half spectra in `b.rows`: for each tile of columns
    /// kx0 .. kx0 + n, their FFTs along y (tile row t is column kx0 + t, index ky), handed to
    /// `each(kx0, n, tile)`; with `back`, the tile (as `each` left it) is transformed back and
    /// written over the columns.
    fn columns(
        &self,
        b: &mut Scratch<T>,
        back: bool,
        mut each: impl FnMut(usize, usize, &mut [Complex<T>]),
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

    /// The real image of the rows' half spectra in `b.rows` (unnormalised: the caller's gain
    /// carries the 1 / S^2); the self-conjugate values of each row (kx = 0, and S / 2 for even
    /// S) keep their real part, so the image is that of the Hermitian spectrum the half
    /// stands for.
    fn rows_inverse(&self, b: &mut Scratch<T>, out: &mut Vec<f64>) {
        let (s, m) = (self.s, self.m);
        out.resize(s * s, 0.0);
        for (o, r) in out.chunks_exact_mut(s).zip(b.rows.chunks_exact_mut(m)) {
            r[0].im = T::zero();
            if s % 2 == 0 {
                r[m - 1].im = T::zero();
            }
            self.c2r
                .process_with_scratch(r, &mut b.row, &mut b.real)
                .expect("lengths planned together");
            for (d, &v) in o.iter_mut().zip(&b.row) {
                *d = v.get();
            }
        }
    }

    /// The kernel's half spectrum (`kx * S + ky`, kx <= S / 2), `f64`.
    fn kernel_spectrum(&self, kernel: &[f64], side: usize, b: &mut Scratch<T>) -> Vec<Complex64> {
        let s = self.s;
        let h = side / 2;
        // The kernel's rows wrapped onto the grid (centre at the origin); the other rows are
        // zero.
        let mut wrapped = vec![0.0; side * s];
        for ky in 0..side {
            for kx in 0..side {
                wrapped[ky * s + (kx + s - h) % s] += kernel[ky * side + kx];
            }
        }
        self.rows_forward(
            |y| {
                let ky = (y + h) % s;
                (ky < side).then(|| &wrapped[ky * s..(ky + 1) * s])
            },
            b,
        );
        let mut spec = vec![Complex64::new(0.0, 0.0); self.m * s];
        self.columns(b, false, |kx0, n, tile| {
            for (d, v) in spec[kx0 * s..(kx0 + n) * s].iter_mut().zip(tile.iter()) {
                *d = Complex64::new(v.re.get(), v.im.get());
            }
        });
        spec
    }

    /// `y` through `gain(kx, ky, h)` (the kernel's half spectrum `h`), normalised by 1 / S^2,
    /// into `out`, with the buffers `b`.
    fn filter(
        &self,
        h: &[Complex64],
        y: &[f64],
        gain: &(impl Fn(usize, usize, Complex64) -> Complex64 + Sync),
        b: &mut Scratch<T>,
        out: &mut Vec<f64>,
    ) {
        let s = self.s;
        let norm = 1.0 / (s * s) as f64;
        self.rows_forward(|r| Some(&y[r * s..(r + 1) * s]), b);
        self.columns(b, true, |kx0, n, tile| {
            let h = &h[kx0 * s..(kx0 + n) * s];
            for (t, (col, h)) in tile.chunks_exact_mut(s).zip(h.chunks_exact(s)).enumerate() {
                for (ky, (v, &h)) in col.iter_mut().zip(h).enumerate() {
                    let g = gain(kx0 + t, ky, h) * norm;
                    let (a, c) = (v.re.get(), v.im.get());
                    *v = Complex::new(T::of(a * g.re - c * g.im), T::of(a * g.im + c * g.re));
                }
            }
        });
        self.rows_inverse(b, out);
    }
}

/// The transforms of one precision and their kept buffers.
enum Engine {
    F64(RealFft2<f64>, Mutex<Scratch<f64>>),
    F32(RealFft2<f32>, Mutex<Scratch<f32>>),
}

/// `y` through the filter on `f`, with the kept buffers when they are free (a call that finds
/// them taken makes its own).
fn run<T: Sample>(
    f: &RealFft2<T>,
    kept: &Mutex<Scratch<T>>,
    h: &[Complex64],
    y: &[f64],
    gain: &(impl Fn(usize, usize, Complex64) -> Complex64 + Sync),
    out: &mut Vec<f64>,
) {
    match kept.try_lock() {
        Ok(mut b) => f.filter(h, y, gain, &mut b, out),
        Err(_) => f.filter(h, y, gain, &mut f.scratch(), out),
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
    engine: Engine,
    /// The kernel's spectrum on the half plane kx <= S / 2 (`kx * S + ky`).
    h: Vec<Complex64>,
    full: OnceLock<Vec<Complex64>>,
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
    /// Plan for `kernel` (`side x side`, odd, centred; row-major) on an `s x s` grid, in
    /// double precision.
    pub fn new(kernel: &[f64], side: usize, s: usize) -> Result<Self> {
        Self::with_precision(kernel, side, s, Precision::F64)
    }

    /// [`Wiener::new`] with the transforms in `precision`.
    pub fn with_precision(
        kernel: &[f64],
        side: usize,
        s: usize,
        precision: Precision,
    ) -> Result<Self> {
        if side % 2 == 0 || kernel.len() != side * side || side > s {
            return Err(Error::input(
                "wiener kernel",
                format!("{side} x {side} ({} values) on {s} x {s}", kernel.len()),
                "allowed: an odd square kernel no larger than the grid",
            ));
        }
        let (engine, h) = match precision {
            Precision::F64 => {
                let f = RealFft2::new(s, planners_f64());
                let mut b = f.scratch();
                let h = f.kernel_spectrum(kernel, side, &mut b);
                (Engine::F64(f, Mutex::new(b)), h)
            }
            Precision::F32 => {
                let f = RealFft2::new(s, planners_f32());
                let mut b = f.scratch();
                let h = f.kernel_spectrum(kernel, side, &mut b);
                (Engine::F32(f, Mutex::new(b)), h)
            }
        };
        Ok(Wiener {
            s,
            engine,
            h,
            full: OnceLock::new(),
        })
    }

    /// The arithmetic the transforms run in.
    pub fn precision(&self) -> Precision {
        match self.engine {
            Engine::F64(..) => Precision::F64,
            Engine::F32(..) => Precision::F32,
        }
    }

    /// The kernel's spectrum (transposed layout, the whole plane: the half kx > S / 2 is
    /// filled in by the Hermitian symmetry of a real kernel's spectrum on the first call).
    pub fn spectrum(&self) -> &[Complex64] {
        self.full.get_or_init(|| {
            let (s, m) = (self.s, self.s / 2 + 1);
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
        match &self.engine {
            Engine::F64(f, kept) => run(f, kept, &self.h, y, &gain, out),
            Engine::F32(f, kept) => run(f, kept, &self.h, y, &gain, out),
        }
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
