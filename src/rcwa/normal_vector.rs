//! The normal-vector field of the normal-vector factorisation (Schuster et al. 2007, Götz et al.
//! 2008): the radial unit field `n = (cos phi, sin phi)` about the cell centre, normal to every
//! circle, and the Fourier coefficients of `nx^2`, `nx ny` and `ny^2`.
//!
//! The field depends only on the direction from the centre, so its coefficients are the same for
//! every diameter and every pitch: they are computed once per harmonic count (by a midpoint rule
//! on a fine grid, separable DFT) and cached for the process.

use super::fourier::CoefficientTable;
use faer::c64;
use std::collections::HashMap;
use std::f64::consts::PI;
use std::sync::{Arc, Mutex, OnceLock};

/// Samples per cell side of the quadrature grid (the field is discontinuous at the cell edge
/// and singular at the centre; the midpoint rule avoids both points).
pub const GRID: usize = 1024;

/// Coefficient tables of `nx^2`, `nx ny`, `ny^2` for the radial field.
#[derive(Debug, Clone, PartialEq)]
pub struct NormalField {
    pub nxx: CoefficientTable,
    pub nxy: CoefficientTable,
    pub nyy: CoefficientTable,
}

/// The radial normal field's coefficients for harmonic count `n_max` (cached).
pub fn radial(n_max: usize) -> Arc<NormalField> {
    static CACHE: OnceLock<Mutex<HashMap<usize, Arc<NormalField>>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(f) = cache.lock().expect("cache").get(&n_max) {
        return f.clone();
    }
    let f = Arc::new(compute(n_max));
    cache
        .lock()
        .expect("cache")
        .entry(n_max)
        .or_insert(f)
        .clone()
}

/// Constant normal field `(1, 0)` (a stripe varying along x).
pub fn along_x(n_max: usize) -> NormalField {
    let one = super::fourier::constant(n_max, c64::new(1.0, 0.0));
    let zero = super::fourier::constant(n_max, c64::new(0.0, 0.0));
    NormalField {
        nxx: one,
        nxy: zero.clone(),
        nyy: zero,
    }
}

fn compute(n_max: usize) -> NormalField {
    let g = GRID;
    let span = 4 * n_max + 1;
    let o = 2 * n_max as i32;
    let u: Vec<f64> = (0..g).map(|k| -0.5 + (k as f64 + 0.5) / g as f64).collect();
    // e[m][k] = exp(-2 pi i m u_k)
    let e: Vec<Vec<c64>> = (-o..=o)
        .map(|m| {
            u.iter()
                .map(|&x| c64::from_polar(1.0, -2.0 * PI * m as f64 * x))
                .collect()
        })
        .collect();
    // Samples of cos(2 phi) and sin(2 phi); nx^2 = (1 + cos 2phi)/2, nx ny = sin(2phi)/2.
    let mut c2 = vec![0.0; g * g];
    let mut s2 = vec![0.0; g * g];
    for (i, &x) in u.iter().enumerate() {
        for (j, &y) in u.iter().enumerate() {
            let r2 = x * x + y * y;
            c2[i * g + j] = (x * x - y * y) / r2;
            s2[i * g + j] = 2.0 * x * y / r2;
        }
    }
    let transform = |f: &[f64]| -> Vec<c64> {
        // First along y: t[i][n] = sum_j f[i][j] e[n][j]; then along x.
        let mut t = vec![c64::new(0.0, 0.0); g * span];
        for i in 0..g {
            let row = &f[i * g..(i + 1) * g];
            for (n, en) in e.iter().enumerate() {
                let mut acc = c64::new(0.0, 0.0);
                for (v, w) in row.iter().zip(en) {
                    acc += w * *v;
                }
                t[i * span + n] = acc;
            }
        }
        let norm = 1.0 / (g * g) as f64;
        let mut out = vec![c64::new(0.0, 0.0); span * span];
        for (m, em) in e.iter().enumerate() {
            for n in 0..span {
                let mut acc = c64::new(0.0, 0.0);
                for i in 0..g {
                    acc += em[i] * t[i * span + n];
                }
                out[m * span + n] = acc * norm;
            }
        }
        out
    };
    let fc = transform(&c2);
    let fs = transform(&s2);
    let idx = |dm: i32, dn: i32| ((dm + o) as usize) * span + (dn + o) as usize;
    let delta = |dm: i32, dn: i32| if dm == 0 && dn == 0 { 0.5 } else { 0.0 };
    NormalField {
        nxx: CoefficientTable::from_fn(n_max, |dm, dn| {
            c64::new(delta(dm, dn), 0.0) + fc[idx(dm, dn)] * 0.5
        }),
        nxy: CoefficientTable::from_fn(n_max, |dm, dn| fs[idx(dm, dn)] * 0.5),
        nyy: CoefficientTable::from_fn(n_max, |dm, dn| {
            c64::new(delta(dm, dn), 0.0) - fc[idx(dm, dn)] * 0.5
        }),
    }
}
