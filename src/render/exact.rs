//! Exact superposition, the reference: every source cell spread by its own kernel (its
//! field's interpolated PSF rotated to its azimuth). Cost (sources) x (kernel cells) x sub^2.
//! Deterministic: sources in fixed bands of rows, each band's light summed into the image in
//! band order.

use super::bank::BankPsf;
use super::field::FieldPsf;
use super::ideal::Grid;
use super::kernel::{build, KernelGrid};
use crate::progress::Progress;
use rayon::prelude::*;

/// Rows of sources per band.
const BAND: usize = 8;

/// The image (`n x n` cells, power per cell) of sources `src` (aperture-plane irradiance per
/// cell, `None` for none) at angles `theta`, `phi` through `row`'s PSFs.
pub fn render(
    row: &[BankPsf],
    grid: &Grid,
    kg: &KernelGrid,
    src: &[Option<(f64, f64, f64)>],
    progress: &Progress,
) -> Vec<f64> {
    let n = grid.n;
    let h = kg.half;
    let side = kg.side();
    let bands: Vec<(usize, Vec<f64>)> = (0..n.div_ceil(BAND))
        .into_par_iter()
        .map(|b| {
            let (r0, r1) = (b * BAND, ((b + 1) * BAND).min(n));
            // Rows r0 - h .. r1 + h of the image, offset by h.
            let rows = r1 - r0 + 2 * h;
            let mut acc = vec![0.0; rows * n];
            let mut k = vec![0.0; side * side];
            for j in r0..r1 {
                for i in 0..n {
                    let Some((theta, phi, e)) = src[j * n + i] else {
                        continue;
                    };
                    let Some(f) = FieldPsf::new(row, theta.to_degrees()) else {
                        continue;
                    };
                    build(&f, phi, kg, &mut k);
                    for (ky, line) in k.chunks_exact(side).enumerate() {
                        let ar = j - r0 + ky; // row in acc
                        let base = ar * n;
                        for (kx, &v) in line.iter().enumerate() {
                            let x = i + kx;
                            if x < h || x - h >= n {
                                continue;
                            }
                            acc[base + x - h] += e * v;
                        }
                    }
                }
            }
            progress.inc((r1 - r0) as u64);
            (r0, acc)
        })
        .collect();
    let mut img = vec![0.0; n * n];
    for (r0, acc) in bands {
        for (ar, line) in acc.chunks_exact(n).enumerate() {
            let y = r0 + ar;
            if y < h || y - h >= n {
                continue;
            }
            for (o, v) in img[(y - h) * n..(y - h + 1) * n].iter_mut().zip(line) {
                *o += v;
            }
        }
    }
    img
}
