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
use super::fft2::{good_size, Fft2};
use super::field::FieldPsf;
use super::ideal::Grid;
use super::kernel::{build, KernelGrid};
use crate::progress::Progress;
use num_complex::Complex64;
use rayon::prelude::*;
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

/// Nodes per parallel chunk (fixed, so the sum's order and the bytes do not depend on the
/// thread count).
const CHUNK: usize = 16;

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
    let h = kg.half;
    let side = kg.side();
    let s = good_size(n + 2 * h);
    let fft = Fft2::new(s);
    let all = nodes.list();
    // Nodes that some source falls under.
    let used: Vec<(usize, usize)> = all
        .into_iter()
        .filter(|&nd| {
            src.iter()
                .flatten()
                .any(|&(t, p, e)| e != 0.0 && nodes.weight(weights, nd, t, p) > 0.0)
        })
        .collect();
    progress.inc_len(used.len() as u64);
    let partial: Vec<Vec<Complex64>> = used
        .par_chunks(CHUNK)
        .map(|chunk| {
            let mut acc = vec![Complex64::new(0.0, 0.0); s * s];
            let mut a = vec![Complex64::new(0.0, 0.0); s * s];
            let mut kp = vec![Complex64::new(0.0, 0.0); s * s];
            let mut k = vec![0.0; side * side];
            let mut tmp = Vec::with_capacity(s * s);
            for &nd in chunk {
                let (theta, phi) = nodes.at(nd);
                a.fill(Complex64::new(0.0, 0.0));
                for y in 0..n {
                    for x in 0..n {
                        if let Some((t, p, e)) = src[y * n + x] {
                            let w = nodes.weight(weights, nd, t, p);
                            if w > 0.0 {
                                a[(y + h) * s + x + h] = Complex64::new(w * e, 0.0);
                            }
                        }
                    }
                }
                let f = FieldPsf::new(
                    row,
                    theta
                        .to_degrees()
                        .min(row.last().map_or(0.0, |p| p.field_deg)),
                )
                .expect("node within the bank's fields");
                build(&f, phi, kg, &mut k);
                kp.fill(Complex64::new(0.0, 0.0));
                for ky in 0..side {
                    let yy = (ky + s - h) % s;
                    for kx in 0..side {
                        let xx = (kx + s - h) % s;
                        kp[yy * s + xx] = Complex64::new(k[ky * side + kx], 0.0);
                    }
                }
                fft.forward(&mut a, &mut tmp);
                fft.forward(&mut kp, &mut tmp);
                for ((o, x), y) in acc.iter_mut().zip(&a).zip(&kp) {
                    *o += x * y;
                }
                progress.inc(1);
            }
            acc
        })
        .collect();
    let mut acc = vec![Complex64::new(0.0, 0.0); s * s];
    for p in partial {
        for (o, v) in acc.iter_mut().zip(p) {
            *o += v;
        }
    }
    let mut tmp = Vec::with_capacity(s * s);
    fft.inverse(&mut acc, &mut tmp);
    let mut img = vec![0.0; n * n];
    for y in 0..n {
        for x in 0..n {
            img[y * n + x] = acc[(y + h) * s + x + h].re;
        }
    }
    (img, used.len())
}
