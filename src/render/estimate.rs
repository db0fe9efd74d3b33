//! The error of a fast method, measured without the full reference: exact superposition
//! gathered at a random sample of pixels (each pixel's cells summed over every source within
//! a kernel's reach, with the same kernels as [`super::exact`]), compared with the method's
//! image there. The relative L2 error over the capture is estimated by the ratio
//! sqrt(sum_i |m_i - x_i|^2 / sum_i |x_i|^2) over the sampled pixels (all channels), with its
//! standard error by the delta method. Cost: samples x ovs^2 x (kernel cells) x sub^2 PSF
//! evaluations per wavelength, against (all cells) x the same for the exact render.

use super::bank::BankPsf;
use super::field::FieldPsf;
use super::ideal::Grid;
use super::kernel::{cell, offsets, KernelGrid};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

/// The pixels to sample: `count` distinct pixels (of `m x m`, `ovs` cells each way) drawn
/// uniformly from those within `r_um` of the axis, from `seed`.
pub fn pick(m: usize, ovs: usize, cell_um: f64, r_um: f64, count: usize, seed: u64) -> Vec<usize> {
    let grid = Grid {
        n: m,
        cell_um: cell_um * ovs as f64,
    };
    let inside: Vec<usize> = (0..m * m)
        .filter(|&p| grid.pos(p % m).hypot(grid.pos(p / m)) <= r_um)
        .collect();
    if inside.len() <= count {
        return inside;
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut chosen = std::collections::BTreeSet::new();
    while chosen.len() < count {
        chosen.insert(inside[rng.random_range(0..inside.len())]);
    }
    chosen.into_iter().collect()
}

/// Exact superposition summed over the cells of each pixel in `pixels` (of `n / ovs` a side).
pub fn exact_at(
    row: &[BankPsf],
    grid: &Grid,
    kg: &KernelGrid,
    src: &[Option<(f64, f64, f64)>],
    ovs: usize,
    pixels: &[usize],
) -> Vec<f64> {
    let n = grid.n;
    let m = n / ovs;
    let h = kg.half as isize;
    let offs = offsets(kg);
    pixels
        .par_iter()
        .map(|&p| {
            let (px, py) = (p % m, p / m);
            let mut total = 0.0;
            for cy in py * ovs..(py + 1) * ovs {
                for cx in px * ovs..(px + 1) * ovs {
                    for sy in (cy as isize - h).max(0)..=(cy as isize + h).min(n as isize - 1) {
                        for sx in (cx as isize - h).max(0)..=(cx as isize + h).min(n as isize - 1) {
                            let Some((theta, phi, e)) = src[sy as usize * n + sx as usize] else {
                                continue;
                            };
                            let Some(f) = FieldPsf::new(row, theta.to_degrees()) else {
                                continue;
                            };
                            let (xc, yc) = (
                                (cx as isize - sx) as f64 * grid.cell_um,
                                (cy as isize - sy) as f64 * grid.cell_um,
                            );
                            total += e * cell(&f, phi.sin_cos(), kg, &offs, xc, yc);
                        }
                    }
                }
            }
            total
        })
        .collect()
}

/// Relative L2 error and its standard error from per-sample squared differences `num` and
/// squared references `den`.
pub fn ratio(num: &[f64], den: &[f64]) -> (f64, f64) {
    let (a, b): (f64, f64) = (num.iter().sum(), den.iter().sum());
    if b <= 0.0 || num.is_empty() {
        return (0.0, 0.0);
    }
    let r2 = a / b;
    let k = num.len() as f64;
    let var: f64 = num
        .iter()
        .zip(den)
        .map(|(x, y)| (x - r2 * y).powi(2))
        .sum::<f64>()
        * k
        / (k - 1.0).max(1.0)
        / (b * b);
    let e = r2.sqrt();
    (e, if e > 0.0 { var.sqrt() / (2.0 * e) } else { 0.0 })
}
