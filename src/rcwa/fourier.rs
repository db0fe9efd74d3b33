//! Fourier coefficients of the unit-cell patterns (a disc by the analytic Bessel-J1 formula, a
//! lamellar stripe by the sinc formula) and the Toeplitz (convolution) matrices built from
//! coefficient tables.

use super::bessel::jinc;
use super::harmonics::Harmonics;
use faer::{c64, Mat};
use std::f64::consts::PI;

/// Coefficients `c[dm][dn]` for `dm, dn` in `-2N..=2N`, stored with offset `2N`.
#[derive(Debug, Clone, PartialEq)]
pub struct CoefficientTable {
    n_max: usize,
    values: Vec<c64>,
}

impl CoefficientTable {
    /// Fill from `f(dm, dn)`.
    pub fn from_fn(n_max: usize, mut f: impl FnMut(i32, i32) -> c64) -> Self {
        let span = 4 * n_max + 1;
        let o = 2 * n_max as i32;
        let mut values = Vec::with_capacity(span * span);
        for dm in -o..=o {
            for dn in -o..=o {
                values.push(f(dm, dn));
            }
        }
        CoefficientTable { n_max, values }
    }

    /// Coefficient of the difference order `(dm, dn)`.
    #[inline]
    pub fn get(&self, dm: i32, dn: i32) -> c64 {
        let o = 2 * self.n_max as i32;
        let span = (4 * self.n_max + 1) as i32;
        self.values[((dm + o) * span + dn + o) as usize]
    }

    /// The Toeplitz matrix `T[i][j] = c(m_i - m_j, n_i - n_j)`.
    pub fn toeplitz(&self, h: &Harmonics) -> Mat<c64> {
        assert_eq!(h.n_max, self.n_max, "harmonic count mismatch");
        let o = &h.orders;
        Mat::from_fn(o.len(), o.len(), |i, j| {
            self.get(o[i].0 - o[j].0, o[i].1 - o[j].1)
        })
    }
}

/// Coefficients of `inside` on a centred disc of radius `radius_um` and `outside` elsewhere, in
/// a square cell of pitch `pitch_um`: `outside delta + (inside - outside) 2 f J1(G r)/(G r)`,
/// `f = pi r^2 / a^2`.
pub fn disc(
    n_max: usize,
    pitch_um: f64,
    radius_um: f64,
    inside: c64,
    outside: c64,
) -> CoefficientTable {
    let f = PI * radius_um * radius_um / (pitch_um * pitch_um);
    let scale = 2.0 * PI * radius_um / pitch_um;
    let d = inside - outside;
    CoefficientTable::from_fn(n_max, |dm, dn| {
        let g = ((dm * dm + dn * dn) as f64).sqrt() * scale;
        let mut v = d * (f * jinc(g));
        if dm == 0 && dn == 0 {
            v += outside;
        }
        v
    })
}

/// Coefficients of a lamellar stripe (varying along x only): `inside` for `|x| < width / 2`.
pub fn stripe(
    n_max: usize,
    pitch_um: f64,
    width_um: f64,
    inside: c64,
    outside: c64,
) -> CoefficientTable {
    let f = width_um / pitch_um;
    let d = inside - outside;
    CoefficientTable::from_fn(n_max, |dm, dn| {
        if dn != 0 {
            return c64::new(0.0, 0.0);
        }
        if dm == 0 {
            return outside + d * f;
        }
        let x = PI * dm as f64 * f;
        d * (f * x.sin() / x)
    })
}

/// Coefficients of a constant.
pub fn constant(n_max: usize, value: c64) -> CoefficientTable {
    CoefficientTable::from_fn(n_max, |dm, dn| {
        if dm == 0 && dn == 0 {
            value
        } else {
            c64::new(0.0, 0.0)
        }
    })
}
