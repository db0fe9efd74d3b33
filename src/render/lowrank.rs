//! A low-rank PSF basis (Lauer 2002; Flicker and Denis 2005): the kernels at the nodes of a
//! polar grid (as for the blended sectors) decomposed into orthonormal eigen-PSFs E_k by the
//! eigenvectors of their Gram matrix (an uncentred principal component analysis, the SVD of
//! the kernel matrix without forming it), kept to rank r. A source's kernel is
//! sum_k c_k(source) E_k with the node coefficients c_jk = <K_j, E_k> blended by the same hat
//! weights as the sectors, so the image is r convolutions:
//! sum_k E_k (*) (c_k x sources).
//!
//! At full rank this is the blended sectors exactly (same nodes, same weights); below it the
//! kernels lose sum_{k > r} lambda_k / sum_k lambda_k of their energy, reported as the
//! truncation. A rotating PSF is not low-rank in Cartesian coordinates (each azimuth needs
//! its own components): the rank needed grows with the field, which the speed-accuracy chart
//! shows.

use super::bank::BankPsf;
use super::fftsum;
use super::ideal::Grid;
use super::kernel::KernelGrid;
use super::sectors::{node_kernel, used, Nodes, Weights};
use crate::progress::Progress;
use nalgebra::{DMatrix, SymmetricEigen};
use rayon::prelude::*;

/// What the decomposition kept.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truncation {
    /// Components used.
    pub rank: usize,
    /// Nodes the basis was fitted to.
    pub nodes: usize,
    /// Kernel energy (sum of squares over the node kernels) left out, relative.
    pub energy_left: f64,
}

/// The image (`n x n` cells) of sources `src` = (theta, phi, irradiance) by `rank` eigen-PSFs
/// of the kernels at `nodes`.
pub fn render(
    row: &[BankPsf],
    grid: &Grid,
    kg: &KernelGrid,
    src: &[Option<(f64, f64, f64)>],
    nodes: &Nodes,
    rank: usize,
    progress: &Progress,
) -> (Vec<f64>, Truncation) {
    let n = grid.n;
    let side = kg.side();
    let used = used(src, nodes, Weights::Blended);
    let j = used.len();
    if j == 0 {
        return (
            vec![0.0; n * n],
            Truncation {
                rank: 0,
                nodes: 0,
                energy_left: 0.0,
            },
        );
    }
    // The node kernels.
    let kernels: Vec<Vec<f64>> = used
        .par_iter()
        .map(|&nd| {
            let mut k = vec![0.0; side * side];
            node_kernel(row, nodes, nd, kg, &mut k);
            k
        })
        .collect();
    // Gram matrix and its eigenvectors, largest first.
    let rows: Vec<Vec<f64>> = (0..j)
        .into_par_iter()
        .map(|a| {
            (0..j)
                .map(|b| kernels[a].iter().zip(&kernels[b]).map(|(x, y)| x * y).sum())
                .collect()
        })
        .collect();
    let g = DMatrix::from_fn(j, j, |a, b| rows[a][b]);
    let eig = SymmetricEigen::new(g);
    let mut order: Vec<usize> = (0..j).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let total: f64 = eig.eigenvalues.iter().map(|v| v.max(0.0)).sum();
    // Every positive component: the reconstruction K V V^T does not divide by lambda, so
    // components at round-off level cost nothing in accuracy.
    let r = order
        .iter()
        .take(rank.max(1))
        .take_while(|&&i| eig.eigenvalues[i] > 0.0)
        .count()
        .max(1);
    let kept: f64 = order[..r]
        .iter()
        .map(|&i| eig.eigenvalues[i].max(0.0))
        .sum();
    // Eigen-PSFs E_k = sum_j K_j V_jk / sqrt(lambda_k); node coefficients sqrt(lambda_k) V_jk.
    let basis: Vec<Vec<f64>> = order[..r]
        .par_iter()
        .map(|&c| {
            let l = eig.eigenvalues[c].max(f64::MIN_POSITIVE).sqrt();
            let mut e = vec![0.0; side * side];
            for (a, k) in kernels.iter().enumerate() {
                let v = eig.eigenvectors[(a, c)] / l;
                for (o, x) in e.iter_mut().zip(k) {
                    *o += v * x;
                }
            }
            e
        })
        .collect();
    let coef: Vec<Vec<f64>> = (0..j)
        .map(|a| {
            order[..r]
                .iter()
                .map(|&c| eig.eigenvalues[c].max(0.0).sqrt() * eig.eigenvectors[(a, c)])
                .collect()
        })
        .collect();
    // Each source's nodes and weights (at most four under the hat functions).
    let mut slot = vec![usize::MAX; nodes.len()];
    for (a, &nd) in used.iter().enumerate() {
        slot[nodes.index(nd)] = a;
    }
    let under: Vec<Vec<(usize, f64)>> = src
        .par_iter()
        .map(|s| match *s {
            Some((t, p, e)) if e != 0.0 => nodes
                .under(Weights::Blended, t, p)
                .into_iter()
                .map(|(nd, w)| (slot[nodes.index(nd)], w * e))
                .collect(),
            _ => Vec::new(),
        })
        .collect();
    progress.inc_len(r as u64);
    let img = fftsum::sum(
        n,
        kg,
        r,
        |k, map, kernel| {
            for (m, u) in map.iter_mut().zip(&under) {
                *m = u.iter().map(|&(a, we)| we * coef[a][k]).sum();
            }
            kernel.copy_from_slice(&basis[k]);
        },
        progress,
    );
    (
        img,
        Truncation {
            rank: r,
            nodes: j,
            energy_left: if total > 0.0 {
                ((total - kept) / total).max(0.0)
            } else {
                0.0
            },
        },
    )
}
