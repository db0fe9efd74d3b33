//! Chirp-z (Bluestein) zoom of a spectrum onto an arbitrary output window: evaluates
//! `y_m = sum_j x_j exp(i (a + b m) (j + k0))`, m = 0..M, with three FFTs of length
//! L >= N + M - 1, so a PSF can be sampled finer than the propagation grid over only the
//! window a figure needs. [`ZoomPlan2`] applies it along both axes of a centred spectrum.

use num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// A planned 1D zoom.
#[derive(Clone)]
pub struct Zoom {
    n: usize,
    m: usize,
    k0: f64,
    a: f64,
    b: f64,
    l: usize,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
    /// FFT of the chirp kernel exp(-i b n^2 / 2).
    kernel: Vec<Complex64>,
}

impl std::fmt::Debug for Zoom {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Zoom(n={}, m={}, L={})", self.n, self.m, self.l)
    }
}

impl Zoom {
    /// Plan `y_m = sum_{j<n} x_j exp(i (a + b m)(j + k0))` for m < `m`.
    pub fn new(n: usize, m: usize, k0: f64, a: f64, b: f64, planner: &mut FftPlanner<f64>) -> Self {
        let l = super::fft_size(n + m - 1);
        let fwd = planner.plan_fft_forward(l);
        let inv = planner.plan_fft_inverse(l);
        let mut kernel = vec![Complex64::new(0.0, 0.0); l];
        for (t, k) in kernel.iter_mut().enumerate().take(m) {
            *k = Complex64::from_polar(1.0, -0.5 * b * (t as f64).powi(2));
        }
        for t in 1..n {
            kernel[l - t] = Complex64::from_polar(1.0, -0.5 * b * (t as f64).powi(2));
        }
        fwd.process(&mut kernel);
        Zoom {
            n,
            m,
            k0,
            a,
            b,
            l,
            fwd,
            inv,
            kernel,
        }
    }

    /// Buffer length the caller provides to [`Zoom::run`].
    pub fn work_len(&self) -> usize {
        self.l
    }

    /// Evaluate for `x` (length n) into `y` (length m), using `work` (length L).
    pub fn run(&self, x: &[Complex64], y: &mut [Complex64], work: &mut [Complex64]) {
        let zero = Complex64::new(0.0, 0.0);
        work.iter_mut().for_each(|w| *w = zero);
        for (j, (w, &v)) in work.iter_mut().zip(x).enumerate() {
            let jf = j as f64;
            *w = v * Complex64::from_polar(1.0, self.a * (jf + self.k0) + 0.5 * self.b * jf * jf);
        }
        self.fwd.process(work);
        for (w, k) in work.iter_mut().zip(&self.kernel) {
            *w *= k;
        }
        self.inv.process(work);
        let s = 1.0 / self.l as f64;
        for (mi, out) in y.iter_mut().enumerate().take(self.m) {
            let mf = mi as f64;
            *out = work[mi]
                * s
                * Complex64::from_polar(1.0, self.b * self.k0 * mf + 0.5 * self.b * mf * mf);
        }
    }
}

/// A 2D zoom of a natural-order n x n spectrum (bin k at frequency k'/W, k' centred) onto an
/// m x m window of pitch `delta_um` whose first sample is at `(x0_um, y0_um)` relative to the
/// input grid's centre: `u(x, y) = (1/n^2) sum A(f) exp(i 2 pi (fx x + fy y))`.
#[derive(Debug, Clone)]
pub struct ZoomPlan2 {
    n: usize,
    m: usize,
    zx: Zoom,
    zy: Zoom,
}

impl ZoomPlan2 {
    /// Plan for window width `width_um` of the propagation grid.
    pub fn new(
        n: usize,
        width_um: f64,
        m: usize,
        delta_um: f64,
        origin_um: [f64; 2],
        planner: &mut FftPlanner<f64>,
    ) -> Self {
        let k0 = -((n / 2) as f64);
        let b = std::f64::consts::TAU * delta_um / width_um;
        let ax = std::f64::consts::TAU * origin_um[0] / width_um;
        let ay = std::f64::consts::TAU * origin_um[1] / width_um;
        ZoomPlan2 {
            n,
            m,
            zx: Zoom::new(n, m, k0, ax, b, planner),
            zy: Zoom::new(n, m, k0, ay, b, planner),
        }
    }

    /// Evaluate: `spec` natural order `[ky * n + kx]`; returns m x m row-major `[y][x]`.
    pub fn run(&self, spec: &[Complex64]) -> Vec<Complex64> {
        use rayon::prelude::*;
        let (n, m) = (self.n, self.m);
        let half = n / 2;
        // Centre the spectrum: centred index c = k' + n/2.
        let centred = |k: usize| (k + half) % n;
        let mut cen = vec![Complex64::new(0.0, 0.0); n * n];
        for ky in 0..n {
            for kx in 0..n {
                cen[centred(ky) * n + centred(kx)] = spec[ky * n + kx];
            }
        }
        // Rows (x): n rows of length n -> m.
        let mut rows = vec![Complex64::new(0.0, 0.0); n * m];
        rows.par_chunks_mut(m).enumerate().for_each_init(
            || vec![Complex64::new(0.0, 0.0); self.zx.work_len()],
            |w, (r, out)| self.zx.run(&cen[r * n..(r + 1) * n], out, w),
        );
        // Columns (y): m columns of length n -> m.
        let mut out = vec![Complex64::new(0.0, 0.0); m * m];
        let cols: Vec<Vec<Complex64>> = (0..m)
            .into_par_iter()
            .map_init(
                || vec![Complex64::new(0.0, 0.0); self.zy.work_len()],
                |w, c| {
                    let col: Vec<Complex64> = (0..n).map(|r| rows[r * m + c]).collect();
                    let mut y = vec![Complex64::new(0.0, 0.0); m];
                    self.zy.run(&col, &mut y, w);
                    y
                },
            )
            .collect();
        let s = 1.0 / (n * n) as f64;
        for (c, col) in cols.iter().enumerate() {
            for (r, v) in col.iter().enumerate() {
                out[r * m + c] = v * s;
            }
        }
        out
    }
}
