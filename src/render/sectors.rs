//! Space-variant blur by sectors: nodes on a polar grid of field angle (`n_theta` steps from
//! the axis to the scene's largest field) and azimuth (`n_phi` steps), one kernel per node
//! (the field's interpolated PSF at the node, rotated to its azimuth), the capture the sum of
//! each kernel convolved (FFT) with the sources under the node's weight.
//!
//! - `Blended` (Nagy and O'Leary 1998): weights are the bilinear hat functions of (theta, phi)
//!   around the nodes, so they sum to one everywhere and the PSF varies continuously.
//! - `Hard` (the seed's Eq. 1 as written): each source belongs to its nearest node, so the PSF
//!   is piecewise constant and the image seams at sector borders.
//!
//! The axis is one node (no azimuth: the on-axis PSF is rotationally symmetric up to the
//! square lattice). Nodes no source falls under are skipped.

use super::bank::BankPsf;
use super::fftsum;
use super::field::FieldPsf;
use super::ideal::Grid;
use super::kernel::{build, KernelGrid};
use crate::progress::Progress;
use std::f64::consts::TAU;

/// How sources are shared between nodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Weights {
    Blended,
    Hard,
}

/// The polar node grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nodes {
    pub n_theta: usize,
    pub n_phi: usize,
    /// Field angle of the last ring (rad).
    pub theta_max: f64,
}

impl Nodes {
    fn dtheta(&self) -> f64 {
        self.theta_max / self.n_theta as f64
    }

    /// Every node: (ring, azimuth index); ring 0 is the single axis node.
    pub fn list(&self) -> Vec<(usize, usize)> {
        std::iter::once((0, 0))
            .chain((1..=self.n_theta).flat_map(|i| (0..self.n_phi).map(move |j| (i, j))))
            .collect()
    }

    /// Node (theta, phi) in rad.
    pub fn at(&self, node: (usize, usize)) -> (f64, f64) {
        (
            node.0 as f64 * self.dtheta(),
            node.1 as f64 * TAU / self.n_phi as f64,
        )
    }

    /// Position of `node` in [`Nodes::list`].
    pub fn index(&self, node: (usize, usize)) -> usize {
        if node.0 == 0 {
            0
        } else {
            1 + (node.0 - 1) * self.n_phi + node.1
        }
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        1 + self.n_theta * self.n_phi
    }

    /// True when there are no rings beyond the axis.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The nodes with nonzero weight for a source at (theta, phi) and their weights (at most
    /// four): the same numbers as [`Nodes::weight`], found directly.
    pub fn under(&self, w: Weights, theta: f64, phi: f64) -> Vec<((usize, usize), f64)> {
        let u = (theta / self.dtheta()).clamp(0.0, self.n_theta as f64);
        let v = (phi.rem_euclid(TAU) / TAU) * self.n_phi as f64;
        let mut out = Vec::with_capacity(4);
        let ring = |i: usize, wt: f64, out: &mut Vec<((usize, usize), f64)>| {
            if wt <= 0.0 || i > self.n_theta {
                return;
            }
            if i == 0 {
                out.push(((0, 0), wt));
                return;
            }
            let j0 = (v.floor() as usize) % self.n_phi;
            let s = v - v.floor();
            for (j, ws) in [(j0, 1.0 - s), ((j0 + 1) % self.n_phi, s)] {
                if ws > 0.0 {
                    out.push(((i, j), self.weight(w, (i, j), theta, phi)));
                }
            }
        };
        match w {
            Weights::Blended => {
                let i0 = u.floor() as usize;
                let t = u - i0 as f64;
                ring(i0, 1.0 - t, &mut out);
                ring(i0 + 1, t, &mut out);
            }
            Weights::Hard => {
                let i = u.round() as usize;
                let j = if i == 0 {
                    0
                } else {
                    (v.round() as usize) % self.n_phi
                };
                out.push(((i, j), 1.0));
            }
        }
        out.retain(|&(_, x)| x > 0.0);
        out
    }

    /// Weight of `node` for a source at (theta, phi).
    pub fn weight(&self, w: Weights, node: (usize, usize), theta: f64, phi: f64) -> f64 {
        let u = (theta / self.dtheta()).clamp(0.0, self.n_theta as f64);
        let v = (phi.rem_euclid(TAU) / TAU) * self.n_phi as f64;
        match w {
            Weights::Blended => {
                let wt = (1.0 - (u - node.0 as f64).abs()).max(0.0);
                if node.0 == 0 || wt == 0.0 {
                    return wt;
                }
                let mut d = (v - node.1 as f64).rem_euclid(self.n_phi as f64);
                if d > 0.5 * self.n_phi as f64 {
                    d -= self.n_phi as f64;
                }
                wt * (1.0 - d.abs()).max(0.0)
            }
            Weights::Hard => {
                let i = u.round() as usize;
                if i != node.0 {
                    return 0.0;
                }
                if i == 0 {
                    return 1.0;
                }
                let j = (v.round() as usize) % self.n_phi;
                (j == node.1) as u8 as f64
            }
        }
    }
}

/// The nodes some source falls under (nonzero weight), in list order.
pub fn used(
    src: &[Option<(f64, f64, f64)>],
    nodes: &Nodes,
    weights: Weights,
) -> Vec<(usize, usize)> {
    let mut hit = vec![false; nodes.len()];
    for &(t, p, e) in src.iter().flatten() {
        if e != 0.0 {
            for (nd, _) in nodes.under(weights, t, p) {
                hit[nodes.index(nd)] = true;
            }
        }
    }
    nodes
        .list()
        .into_iter()
        .filter(|&nd| hit[nodes.index(nd)])
        .collect()
}

/// The kernel of `node`: the field's interpolated PSF at the node's angle, turned to its
/// azimuth.
pub fn node_kernel(
    row: &[BankPsf],
    nodes: &Nodes,
    node: (usize, usize),
    kg: &KernelGrid,
    k: &mut [f64],
) {
    let (theta, phi) = nodes.at(node);
    let f = FieldPsf::new(
        row,
        theta
            .to_degrees()
            .min(row.last().map_or(0.0, |p| p.field_deg)),
    )
    .expect("node within the bank's fields");
    build(&f, phi, kg, k);
}

/// The image (`n x n` cells) of sources `src` = (theta, phi, irradiance) by sectors.
pub fn render(
    row: &[BankPsf],
    grid: &Grid,
    kg: &KernelGrid,
    src: &[Option<(f64, f64, f64)>],
    nodes: &Nodes,
    weights: Weights,
    progress: &Progress,
) -> (Vec<f64>, usize) {
    let n = grid.n;
    let used = used(src, nodes, weights);
    progress.inc_len(used.len() as u64);
    let img = fftsum::sum(
        n,
        kg,
        used.len(),
        |t, map, k| {
            let nd = used[t];
            for (m, s) in map.iter_mut().zip(src) {
                if let Some((th, p, e)) = *s {
                    let w = nodes.weight(weights, nd, th, p);
                    if w > 0.0 {
                        *m = w * e;
                    }
                }
            }
            node_kernel(row, nodes, nd, kg, k);
        },
        progress,
    );
    (img, used.len())
}
