//! Scalar wave propagation between parallel planes: the band-limited angular-spectrum method
//! (Matsushima & Shimobaba 2009) with a shifted output window (Matsushima 2010), a direct
//! Rayleigh–Sommerfeld sum for checks, and a chirp-z (Bluestein) zoom for fine output windows.
//! Plans are built once per (grid, wavelength, layers, offset) and run on caller-owned buffers.

pub mod asm;
pub mod bandlimit;
pub mod czt;
pub mod fft2;
pub mod rs_direct;
pub mod shifted;

pub use asm::{AsmPlan, AsmSpec, Method, Propagated};
pub use bandlimit::BandLimit;
pub use fft2::Fft2;

use num_complex::Complex64;

/// A square sampling grid of `n` x `n` points at `pitch_um`, centred on `(cx_um, cy_um)`:
/// sample `(i, j)` (row j, column i, row-major) sits at
/// `(cx + (i - n/2) pitch, cy + (j - n/2) pitch)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    pub n: usize,
    pub pitch_um: f64,
    pub cx_um: f64,
    pub cy_um: f64,
}

impl Grid {
    /// Window width n * pitch (um).
    pub fn width_um(&self) -> f64 {
        self.n as f64 * self.pitch_um
    }
    /// x of column i (um).
    pub fn x(&self, i: usize) -> f64 {
        self.cx_um + (i as f64 - (self.n / 2) as f64) * self.pitch_um
    }
    /// y of row j (um).
    pub fn y(&self, j: usize) -> f64 {
        self.cy_um + (j as f64 - (self.n / 2) as f64) * self.pitch_um
    }
    /// Spatial frequency (cycles/um) of FFT bin k in natural order.
    pub fn freq(&self, k: usize) -> f64 {
        let n = self.n as i64;
        let k = k as i64;
        let kk = if k < (n + 1) / 2 { k } else { k - n };
        kk as f64 / self.width_um()
    }
}

/// One homogeneous layer the light crosses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layer {
    pub thickness_um: f64,
    pub index: f64,
}

/// `sum |u|^2 pitch^2`: the scalar power of a sampled field (conserved by the ASM).
pub fn power(field: &[Complex64], pitch_um: f64) -> f64 {
    field.iter().map(|c| c.norm_sqr()).sum::<f64>() * pitch_um * pitch_um
}

/// Smallest integer >= `n` whose only prime factors are 2, 3 and 5 (fast FFT sizes).
pub fn fft_size(n: usize) -> usize {
    let mut m = n.max(1);
    loop {
        let mut r = m;
        for p in [2, 3, 5] {
            while r % p == 0 {
                r /= p;
            }
        }
        if r == 1 {
            return m;
        }
        m += 1;
    }
}
