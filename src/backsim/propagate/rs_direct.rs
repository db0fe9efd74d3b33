//! Direct Rayleigh–Sommerfeld (first kind) sum in one homogeneous medium, for checks on small
//! grids: `U(P) = sum_Q U(Q) p^2 (z / r^2) (1 / (2 pi r) - i n / lambda) exp(i k n r)`
//! (exp(-i omega t) convention), the exact solution that the continuous angular-spectrum
//! method reproduces.

use super::Grid;
use num_complex::Complex64;
use rayon::prelude::*;
use std::f64::consts::TAU;

/// The field at `points` (x, y) a distance `z_um` behind the source sampled on `grid`.
pub fn rs_field(
    source: &[Complex64],
    grid: &Grid,
    wavelength_um: f64,
    index: f64,
    z_um: f64,
    points: &[(f64, f64)],
) -> Vec<Complex64> {
    let k = TAU * index / wavelength_um;
    let p2 = grid.pitch_um * grid.pitch_um;
    let nz: Vec<(f64, f64, Complex64)> = (0..grid.n * grid.n)
        .filter(|&q| source[q].norm_sqr() > 0.0)
        .map(|q| (grid.x(q % grid.n), grid.y(q / grid.n), source[q]))
        .collect();
    points
        .par_iter()
        .map(|&(x, y)| {
            let mut acc = Complex64::new(0.0, 0.0);
            for &(xs, ys, u) in &nz {
                let (dx, dy) = (x - xs, y - ys);
                let r2 = dx * dx + dy * dy + z_um * z_um;
                let r = r2.sqrt();
                let amp = Complex64::new(1.0 / (TAU * r), -index / wavelength_um) * (z_um / r2);
                acc += u * amp * Complex64::from_polar(1.0, k * r);
            }
            acc * p2
        })
        .collect()
}
