//! Ring convolution (after Kohli et al., Nature Methods 2025): for a lens that is rotationally
//! symmetric, a source's kernel depends only on its radius and turns with its azimuth, so on a
//! polar grid (radii r_i = i dr, azimuths phi_l = l dphi) the image is, ring by ring, a
//! circular convolution in azimuth:
//!
//! O(r_k, phi) = sum_i [P(r_i, .) (*)_phi h_ik](phi),
//!
//! with P the sources' power splatted onto the polar nodes (bilinear in r and phi, so power
//! is kept exactly) and h_ik(phi_l) the PSF of the field whose chief ray lands at r_i,
//! averaged over a render cell (the same k x k midpoint rule as [`super::kernel`]) at the
//! output node (r_k, phi_l) relative to the source at (r_i, 0). Each circular convolution is
//! an FFT product. The output density at the polar nodes is interpolated back to the render
//! cells (bilinear in r and phi) and times the cell area.
//!
//! Exact apart from the polar resampling (the splat and the interpolation back), whose error
//! falls as the square of the polar step: `q` polar samples per render cell, radially and
//! along the outermost ring. The square lattice breaks the symmetry slightly; the bank's
//! PSFs are simulated along one azimuth and turned, as in every method here.

use super::bank::BankPsf;
use super::field::{FieldPsf, HeightCurve};
use super::ideal::Grid;
use super::kernel::KernelGrid;
use crate::fft2::good_size;
use crate::progress::Progress;
use num_complex::Complex64;
use rayon::prelude::*;
use rustfft::FftPlanner;
use std::f64::consts::TAU;

/// The polar grid used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Polar {
    /// Radial nodes of the sources and of the output.
    pub n_src: usize,
    pub n_out: usize,
    /// Azimuth samples (5-smooth).
    pub n_phi: usize,
    pub dr_um: f64,
}

/// The image (`n x n` cells) of sources `src` = (theta, phi, irradiance), each sitting at its
/// render cell's centre, by ring convolution with `q` polar samples per render cell.
pub fn render(
    row: &[BankPsf],
    grid: &Grid,
    kg: &KernelGrid,
    src: &[Option<(f64, f64, f64)>],
    curve: &HeightCurve,
    q: f64,
    progress: &Progress,
) -> (Vec<f64>, Polar) {
    let n = grid.n;
    let cell = grid.cell_um;
    let dr = cell / q.max(0.25);
    // The kernel's reach: the window turned to any azimuth plus half a cell's box.
    let reach = (kg.half as f64 + 1.0) * cell;
    let r_src = (0..n * n)
        .filter(|&c| src[c].is_some_and(|s| s.2 != 0.0))
        .map(|c| grid.pos(c % n).hypot(grid.pos(c / n)))
        .fold(0.0f64, f64::max);
    let r_grid = 0.5 * n as f64 * cell * std::f64::consts::SQRT_2;
    let r_out = (r_src + reach).min(r_grid);
    let n_src = (r_src / dr).ceil() as usize + 2;
    let n_out = (r_out / dr).ceil() as usize + 2;
    let n_phi = good_size(((TAU * r_out / dr).ceil() as usize).max(16));
    let dphi = TAU / n_phi as f64;
    let polar = Polar {
        n_src,
        n_out,
        n_phi,
        dr_um: dr,
    };
    // Splat the sources' power onto the polar nodes.
    let mut p = vec![0.0; n_src * n_phi];
    for (c, s) in src.iter().enumerate() {
        let Some((_, _, e)) = *s else { continue };
        if e == 0.0 {
            continue;
        }
        let (x, y) = (grid.pos(c % n), grid.pos(c / n));
        let u = x.hypot(y) / dr;
        let v = y.atan2(x).rem_euclid(TAU) / dphi;
        let (i0, tu) = (u.floor() as usize, u - u.floor());
        let (j0, tv) = (v.floor() as usize % n_phi, v - v.floor());
        let j1 = (j0 + 1) % n_phi;
        for (i, wu) in [(i0, 1.0 - tu), (i0 + 1, tu)] {
            p[i * n_phi + j0] += e * wu * (1.0 - tv);
            p[i * n_phi + j1] += e * wu * tv;
        }
    }
    let mut planner = FftPlanner::new();
    let fwd = planner.plan_fft_forward(n_phi);
    let inv = planner.plan_fft_inverse(n_phi);
    // The sources' spectra in azimuth, and the field of each source ring.
    let spectra: Vec<Option<Vec<Complex64>>> = (0..n_src)
        .into_par_iter()
        .map(|i| {
            let line = &p[i * n_phi..(i + 1) * n_phi];
            if line.iter().all(|&v| v == 0.0) {
                return None;
            }
            let mut a: Vec<Complex64> = line.iter().map(|&v| Complex64::new(v, 0.0)).collect();
            fwd.process(&mut a);
            Some(a)
        })
        .collect();
    let theta_last = curve.theta_max();
    let fields: Vec<Option<FieldPsf>> = (0..n_src)
        .map(|i| {
            spectra[i].as_ref()?;
            let r = i as f64 * dr;
            let t = curve.inverse(r).unwrap_or(theta_last);
            FieldPsf::new(row, t.to_degrees())
        })
        .collect();
    let sub = kg.sub;
    let hs = cell / sub as f64;
    let offs: Vec<f64> = (0..sub)
        .map(|a| (a as f64 + 0.5) * hs - 0.5 * cell)
        .collect();
    let norm = 1.0 / (sub * sub) as f64;
    progress.inc_len(n_out as u64);
    // Output density at the polar nodes, ring by ring.
    let out: Vec<Vec<f64>> = (0..n_out)
        .into_par_iter()
        .map(|k| {
            let rk = k as f64 * dr;
            let mut acc = vec![Complex64::new(0.0, 0.0); n_phi];
            let mut h = vec![Complex64::new(0.0, 0.0); n_phi];
            // Azimuth half-span of the kernel on this ring.
            let span = if rk > reach {
                ((reach / rk).asin() / dphi).ceil() as usize + 1
            } else {
                n_phi
            };
            let lo = ((rk - reach) / dr).floor().max(0.0) as usize;
            let hi = (((rk + reach) / dr).ceil() as usize).min(n_src - 1);
            for i in lo..=hi {
                let (Some(s), Some(f)) = (&spectra[i], &fields[i]) else {
                    continue;
                };
                let ri = i as f64 * dr;
                h.fill(Complex64::new(0.0, 0.0));
                let mut any = false;
                let mut put = |l: usize, h: &mut [Complex64]| {
                    let (sn, cs) = (l as f64 * dphi).sin_cos();
                    let (u0, v0) = (rk * cs - ri, rk * sn);
                    if u0.abs() > reach || v0.abs() > reach {
                        return;
                    }
                    let mut a = 0.0;
                    for &dy in &offs {
                        for &dx in &offs {
                            a += f.at(u0 + dx, v0 + dy);
                        }
                    }
                    if a != 0.0 {
                        h[l] = Complex64::new(a * norm, 0.0);
                        any = true;
                    }
                };
                if 2 * span + 1 >= n_phi {
                    for l in 0..n_phi {
                        put(l, &mut h);
                    }
                } else {
                    for d in 0..=span {
                        put(d, &mut h);
                        if d > 0 {
                            put(n_phi - d, &mut h);
                        }
                    }
                }
                if !any {
                    continue;
                }
                fwd.process(&mut h);
                for ((o, a), b) in acc.iter_mut().zip(s).zip(&h) {
                    *o += a * b;
                }
            }
            inv.process(&mut acc);
            progress.inc(1);
            acc.iter().map(|v| v.re / n_phi as f64).collect()
        })
        .collect();
    // Back to the render cells.
    let area = cell * cell;
    let mut img = vec![0.0; n * n];
    img.par_chunks_mut(n).enumerate().for_each(|(yi, line)| {
        let y = grid.pos(yi);
        for (xi, o) in line.iter_mut().enumerate() {
            let x = grid.pos(xi);
            let u = x.hypot(y) / dr;
            let (i0, tu) = (u.floor() as usize, u - u.floor());
            if i0 + 1 >= n_out {
                continue;
            }
            let v = y.atan2(x).rem_euclid(TAU) / dphi;
            let (j0, tv) = (v.floor() as usize % n_phi, v - v.floor());
            let j1 = (j0 + 1) % n_phi;
            let (a, b) = (&out[i0], &out[i0 + 1]);
            let d = (1.0 - tu) * ((1.0 - tv) * a[j0] + tv * a[j1])
                + tu * ((1.0 - tv) * b[j0] + tv * b[j1]);
            *o = d * area;
        }
    });
    (img, polar)
}
