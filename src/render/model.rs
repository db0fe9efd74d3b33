//! The forward model the restorers invert (`crate::restore`): the capture of each sensor
//! channel as a space-variant blur of an ideal image on the same pixel grid, built from the
//! same PSF bank, kernels and node weights as the renderer.
//!
//! Per channel c and pixel p, with the reference wavelength's geometry (each pixel's field
//! angle theta(p) from the chief-ray heights at the bank wavelength nearest the design's 532
//! nm):
//!
//! y_c(p) = sum_q K_c(q; p - q) F_c(q) t_c(q) + stray + noise,
//!
//! - t_c, the **ideal image**: the channel's signal relative to a white scene at that field,
//!   sum_l S_c P_l (E . rgb) / sum_l S_c P_l (E . 1) over the bank wavelengths l (sensor
//!   response S_c, PSF power P_l(theta), display primaries E): 1 for white, the scene's colour
//!   as this channel sees it through a lens with the masks' spectral throughput and the
//!   reference distortion, with no blur. Restorers estimate it; [`Model::ideal`] computes it.
//! - F_c, the **flat field** in DN: a white unit-radiance scene's signal at p, cos(theta)
//!   dOmega x sum_l S_c P_l (E . 1) x the capture's DN per unit power.
//! - K_c, the channel's **kernel** (unit sum): the wavelengths' registered PSFs weighted by
//!   S_c P_l (E . 1), each displaced by its lateral colour (its chief-ray height minus the
//!   reference's at that field) and turned to the azimuth, blended between the polar nodes by
//!   the renderer's hat weights ([`super::sectors`]).
//!
//! What the per-channel kernels leave out, by construction: a source whose spectrum within a
//! channel differs from white's gets white's kernel (colour-dependent blur: the R channel of
//! this lens sees the design wavelength's sharp image and 635 nm's defocused one 112 um away
//! at 70 deg); `Spectral` carries each wavelength separately, with its own weights `white`,
//! the channels' responses and the display primaries' shares, so the joint blur of the three
//! channels (`restore::lowrank::JointBlur`) blurs any scene of the display's span exactly. Both
//! leave out the variation of lateral colour across a node's footprint; wavelengths whose share of every
//! channel is below [`ModelOptions::keep_share`] (listed in `dropped_nm`), and the kernels'
//! power beyond the support (`power_outside`).

use super::bank::Bank;
use super::colour::Spectra;
use super::field::{FieldPsf, HeightCurve};
use super::ideal::Grid;
use super::kernel::{cell, offsets, KernelGrid};
use super::scene::Scene;
use super::sectors::{Nodes, Weights};
use crate::error::{Error, Result};
use rayon::prelude::*;

/// Options of the model.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelOptions {
    /// Polar nodes: rings from the axis to the largest field, and azimuths.
    pub n_theta: usize,
    pub n_phi: usize,
    /// Keep a wavelength in a channel's kernel when its share of the channel's white signal
    /// on the axis is at least this.
    pub keep_share: f64,
    /// The most pixels a kernel's support may reach (lateral colour beyond is cut and counted).
    pub max_half: usize,
    pub spectra: Spectra,
}

impl Default for ModelOptions {
    fn default() -> Self {
        ModelOptions {
            n_theta: 7,
            n_phi: 12,
            keep_share: 0.03,
            max_half: 96,
            spectra: Spectra::default(),
        }
    }
}

/// One kept wavelength's kernel at a node: its index into `Model::spectral`, the kernel
/// (displaced by its lateral colour, unit sum), its share of each channel's white signal,
/// and the displacement (pixels, x and y) of its centre by lateral colour.
pub type WavelengthKernel = (usize, Vec<f64>, [f64; 3], [f64; 2]);

/// The model of one capture.
#[derive(Debug, Clone)]
pub struct Model {
    /// Pixels a side and their pitch (um).
    pub pixels: usize,
    pub pixel_um: f64,
    /// The reference wavelength (nm) whose distortion the ideal image has.
    pub reference_nm: f64,
    /// Kernel support: `half` pixels each side.
    pub half: usize,
    pub nodes: Nodes,
    /// Nodes some pixel of the image circle falls under, in list order.
    pub used: Vec<(usize, usize)>,
    /// Per used node, per channel: the kernel (`side x side`, row-major, unit sum).
    pub kernels: Vec<[Vec<f64>; 3]>,
    /// Per used node and channel: the kernel's power beyond the support, relative.
    pub power_outside: Vec<[f64; 3]>,
    /// Per used node, per kept wavelength: (its index into `spectral`, its kernel displaced by
    /// its lateral colour, unit sum, and its share of each channel's white signal at the
    /// node). A channel's kernel is the shares' mix of these; the joint Wiener
    /// (`restore::joint`) mixes them by the scene's primaries instead.
    pub by_wavelength: Vec<Vec<WavelengthKernel>>,
    /// Per pixel: the used-node slots and hat weights (empty outside the image circle).
    pub weights: Vec<Vec<(usize, f64)>>,
    /// Per pixel: field angle and azimuth (rad) in the reference geometry (NaN outside).
    pub theta: Vec<f64>,
    pub phi: Vec<f64>,
    /// Per channel: the flat field F_c (DN for a white unit-radiance scene).
    pub flat: [Vec<f64>; 3],
    /// Per pixel: cos(theta) dOmega (sr) of the source whose reference chief ray lands there.
    pub solid: Vec<f64>,
    /// DN per unit pixel power.
    pub dn_per_power: f64,
    /// Per channel: the wavelengths kept (nm) and their share of the white signal on axis.
    pub kept: [Vec<(f64, f64)>; 3],
    /// Wavelengths no channel keeps, with their largest share.
    pub dropped_nm: Vec<(f64, f64)>,
    /// The same blur by wavelength, lateral colour as a warp rather than a kernel shift
    /// (the iterative restorers' model; see [`Spectral`]).
    pub spectral: Vec<Spectral>,
    /// Per channel: (index into `spectral`, the wavelength's share of the channel's white
    /// signal at each pixel, reference geometry).
    pub shares: [Vec<(usize, Vec<f64>)>; 3],
}

/// One kept wavelength's part of the model: y_l = B_l W_l z, where W_l carries a source from
/// where the reference wavelength's chief ray lands to where this wavelength's does (a radial
/// warp: bilinear, times the Jacobian so power is kept) and B_l blurs it by this wavelength's
/// registered kernels (no shift: low rank), blended between the nodes at this wavelength's
/// own field of each pixel.
#[derive(Debug, Clone)]
pub struct Spectral {
    pub nm: f64,
    /// Kernel support (pixels each side).
    pub half: usize,
    pub used: Vec<(usize, usize)>,
    /// Per used node: the registered kernel (`side x side`, unit sum).
    pub kernels: Vec<Vec<f64>>,
    /// Per pixel: used-node slots and hat weights at this wavelength's field.
    pub weights: Vec<Vec<(usize, f64)>>,
    /// Per pixel: the reference-grid position (pixels, fractional) of the source landing
    /// here, and the Jacobian (reference pixel area per pixel here); NaN where none.
    pub warp: Vec<(f64, f64, f64)>,
    /// Per pixel of the reference grid: G_l, the DN this wavelength carries from a source of
    /// unit relative radiance there before the channel response (dn x cos(theta) dOmega x
    /// (E . 1) x the PSF power P_l(theta)); a channel's white signal is `resp[c] * white`.
    pub white: Vec<f64>,
    /// The channels' responses S_c dlambda / norm_c at this wavelength (the quadrature's).
    pub resp: [f64; 3],
    /// The display primaries' share of this wavelength's white radiance, E_k / (E . 1): the
    /// relative radiance here of a scene of primaries x is `primaries . x`.
    pub primaries: [f64; 3],
}

impl Spectral {
    /// Kernel side (pixels).
    pub fn side(&self) -> usize {
        2 * self.half + 1
    }

    /// W z: `z` on the reference grid (`n x n`) carried to this wavelength's landing.
    pub fn warp(&self, z: &[f64], n: usize) -> Vec<f64> {
        self.warp
            .iter()
            .map(|&(qx, qy, j)| {
                if !j.is_finite() {
                    return 0.0;
                }
                let mut acc = 0.0;
                for_taps(qx, qy, n, |i, w| acc += w * z[i]);
                j * acc
            })
            .collect()
    }

    /// W^T u: the adjoint (a splat back onto the reference grid).
    pub fn warp_adjoint(&self, u: &[f64], n: usize) -> Vec<f64> {
        let mut out = vec![0.0; n * n];
        for (p, &(qx, qy, j)) in self.warp.iter().enumerate() {
            if j.is_finite() && u[p] != 0.0 {
                let v = j * u[p];
                for_taps(qx, qy, n, |i, w| out[i] += w * v);
            }
        }
        out
    }
}

/// The bilinear taps of (x, y) (pixel units, centres at integers) on an `n x n` grid.
#[inline]
fn for_taps(x: f64, y: f64, n: usize, mut f: impl FnMut(usize, f64)) {
    let (x0, y0) = (x.floor(), y.floor());
    let (tx, ty) = (x - x0, y - y0);
    for (dy, wy) in [(0.0, 1.0 - ty), (1.0, ty)] {
        for (dx, wx) in [(0.0, 1.0 - tx), (1.0, tx)] {
            let (i, j) = (x0 + dx, y0 + dy);
            let w = wx * wy;
            if w != 0.0 && i >= 0.0 && j >= 0.0 && i < n as f64 && j < n as f64 {
                f(j as usize * n + i as usize, w);
            }
        }
    }
}

impl Model {
    /// Per pixel, the 3 x 3 map A from the scene's primaries (relative to white) to the ideal
    /// image: t_c = sum_k A_ck x_k, A_ck = sum_l resp_c G_l primaries_lk / sum_l resp_c G_l
    /// over the kept wavelengths (`Spectral`).
    pub fn primaries_map(&self, q: usize) -> [[f64; 3]; 3] {
        let mut a = [[0.0; 3]; 3];
        for (c, row) in a.iter_mut().enumerate() {
            let mut den = 0.0;
            for sp in &self.spectral {
                let w = sp.resp[c] * sp.white[q];
                den += w;
                for (k, v) in row.iter_mut().enumerate() {
                    *v += w * sp.primaries[k];
                }
            }
            if den > 0.0 {
                row.iter_mut().for_each(|v| *v /= den);
            }
        }
        a
    }

    /// The ideal image of primaries `x` (three planes concatenated, relative to white).
    pub fn ideal_of_primaries(&self, x: &[f64]) -> [Vec<f64>; 3] {
        let m = self.pixels * self.pixels;
        let maps: Vec<[[f64; 3]; 3]> = (0..m)
            .into_par_iter()
            .map(|q| self.primaries_map(q))
            .collect();
        [0, 1, 2].map(|c| {
            (0..m)
                .map(|q| {
                    (0..3)
                        .map(|k| maps[q][c][k] * x[k * m + q])
                        .sum::<f64>()
                        .max(0.0)
                })
                .collect()
        })
    }

    /// The primaries (three planes, relative to white) whose ideal image is `t`: per pixel
    /// the pseudo-inverse of [`Model::primaries_map`], so a primary no kept wavelength
    /// carries is 0.
    pub fn primaries_of_ideal(&self, t: &[Vec<f64>; 3]) -> Vec<f64> {
        let m = self.pixels * self.pixels;
        let per: Vec<[f64; 3]> = (0..m)
            .into_par_iter()
            .map(|q| {
                let a = nalgebra::Matrix3::from_fn(|i, j| self.primaries_map(q)[i][j]);
                let b = nalgebra::Vector3::new(t[0][q], t[1][q], t[2][q]);
                match a.pseudo_inverse(1e-9 * a.amax()) {
                    Ok(p) => {
                        let x = p * b;
                        if x.iter().all(|v| v.is_finite()) {
                            [x[0], x[1], x[2]]
                        } else {
                            [0.0; 3]
                        }
                    }
                    Err(_) => [0.0; 3],
                }
            })
            .collect();
        (0..3).flat_map(|k| per.iter().map(move |v| v[k])).collect()
    }

    /// Kernel side (pixels).
    pub fn side(&self) -> usize {
        2 * self.half + 1
    }

    /// The ideal image t_c of `scene` on this model's grid (zero where no chief ray lands).
    pub fn ideal(&self, bank: &Bank, scene: &Scene, spectra: &Spectra) -> [Vec<f64>; 3] {
        let quad = spectra.quadrature(&bank.wavelengths_nm);
        let rows: Vec<_> = quad
            .wavelengths_nm
            .iter()
            .map(|&wl| &bank.psfs[bank.wavelength(wl).expect("bank wavelength")])
            .collect();
        let powers: Vec<Vec<f64>> = rows
            .iter()
            .map(|r| r.iter().map(|p| p.power()).collect())
            .collect();
        let (cx, cy) = (0.5 * scene.width as f64, 0.5 * scene.height as f64);
        let n = self.pixels;
        let per: Vec<[f64; 3]> = (0..n * n)
            .into_par_iter()
            .map(|i| {
                let (t, p) = (self.theta[i], self.phi[i]);
                if !t.is_finite() {
                    return [0.0; 3];
                }
                let rho = scene.rho_of(t);
                let rgb = scene.sample(cx + rho * p.cos(), cy + rho * p.sin());
                let mut num = [0.0; 3];
                let mut den = [0.0; 3];
                for (l, row) in rows.iter().enumerate() {
                    let pw = lerp_power(row, &powers[l], t);
                    let mix = quad.mix[l];
                    let e_rgb: f64 = (0..3).map(|k| mix[k] * rgb[k]).sum();
                    let e_one: f64 = mix.iter().sum();
                    for c in 0..3 {
                        num[c] += quad.resp[l][c] * pw * e_rgb;
                        den[c] += quad.resp[l][c] * pw * e_one;
                    }
                }
                [0, 1, 2].map(|c| if den[c] > 0.0 { num[c] / den[c] } else { 0.0 })
            })
            .collect();
        [0, 1, 2].map(|c| per.iter().map(|v| v[c]).collect())
    }
}

/// A row's PSF power at field `t` (rad), interpolated as the PSFs are (`powers`: each
/// field's, cached: summing a window costs its 130 k samples).
fn lerp_power(row: &[crate::render::bank::BankPsf], powers: &[f64], t: f64) -> f64 {
    let deg = t.to_degrees().min(row.last().map_or(0.0, |p| p.field_deg));
    FieldPsf::new(row, deg).map_or(0.0, |f| {
        (1.0 - f.t) * powers[f.index_a(row)] + f.t * powers[f.index_b(row)]
    })
}

/// The bank wavelength nearest 532 nm (the design wavelength of the reference lens).
fn reference_wavelength(bank: &Bank) -> f64 {
    bank.wavelengths_nm
        .iter()
        .copied()
        .min_by(|a, b| (a - 532.0).abs().total_cmp(&(b - 532.0).abs()))
        .unwrap_or(532.0)
}

/// Build the model of an `pixels x pixels` capture of `pixel_um` pixels whose scene reaches
/// `theta_max` (rad), with `dn_per_power` DN per unit pixel power (the capture's electrons per
/// unit power x max DN / full well).
pub fn build(
    bank: &Bank,
    pixels: usize,
    pixel_um: f64,
    theta_max: f64,
    dn_per_power: f64,
    o: &ModelOptions,
) -> Result<Model> {
    if !(pixel_um.is_finite() && pixel_um > 0.0 && pixels > 0 && dn_per_power.is_finite()) {
        return Err(Error::input(
            "restore model",
            "pixels/pixel_um",
            "allowed: a positive pixel count and pitch",
        ));
    }
    let quad = o.spectra.quadrature(&bank.wavelengths_nm);
    let ref_nm = reference_wavelength(bank);
    let ref_row = &bank.psfs[bank.wavelength(ref_nm).expect("bank wavelength")];
    let curve = HeightCurve::of_bank_row(ref_row, &bank.dir)?;
    let theta_max = theta_max.min(curve.theta_max());
    let rows: Vec<_> = quad
        .wavelengths_nm
        .iter()
        .map(|&wl| &bank.psfs[bank.wavelength(wl).expect("bank wavelength")])
        .collect();
    let curves: Vec<HeightCurve> = rows
        .iter()
        .map(|r| HeightCurve::of_bank_row(r, &bank.dir))
        .collect::<Result<_>>()?;
    // Each wavelength's weight in each channel's white signal at field t.
    let powers: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| r.iter().map(|p| p.power()).collect())
        .collect();
    let power_at = |l: usize, t: f64| -> f64 { lerp_power(rows[l], &powers[l], t) };
    let white = |l: usize, c: usize, t: f64| -> f64 {
        quad.resp[l][c] * quad.mix[l].iter().sum::<f64>() * power_at(l, t)
    };
    let nl = rows.len();
    let mut kept: [Vec<(f64, f64)>; 3] = Default::default();
    let mut keep = vec![[false; 3]; nl];
    for c in 0..3 {
        let tot: f64 = (0..nl).map(|l| white(l, c, 0.0)).sum();
        for (l, k) in keep.iter_mut().enumerate() {
            let share = if tot > 0.0 {
                white(l, c, 0.0) / tot
            } else {
                0.0
            };
            if share >= o.keep_share {
                k[c] = true;
                kept[c].push((quad.wavelengths_nm[l], share));
            }
        }
    }
    let mut dropped_nm = Vec::new();
    for (l, k) in keep.iter().enumerate() {
        if !k.iter().any(|&k| k) {
            let share = (0..3)
                .map(|c| {
                    let tot: f64 = (0..nl).map(|m| white(m, c, 0.0)).sum();
                    if tot > 0.0 {
                        white(l, c, 0.0) / tot
                    } else {
                        0.0
                    }
                })
                .fold(0.0, f64::max);
            dropped_nm.push((quad.wavelengths_nm[l], share));
        }
    }
    // Lateral colour: each kept wavelength's chief-ray height minus the reference's.
    let shift = |l: usize, t: f64| curves[l].eval(t.min(curves[l].theta_max())).0 - curve.eval(t).0;
    let hw = bank
        .psfs
        .iter()
        .flatten()
        .map(|p| (p.m / 2) as f64 * p.pitch_um)
        .fold(0.0, f64::max);
    let base = KernelGrid::covering(pixel_um, hw);
    let max_shift = (0..nl)
        .filter(|&l| keep[l].iter().any(|&k| k))
        .map(|l| {
            (0..=32)
                .map(|i| shift(l, theta_max * i as f64 / 32.0).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    let half = (base.half + (max_shift / pixel_um).ceil() as usize).min(o.max_half.max(base.half));
    let kg = KernelGrid { half, ..base };
    let side = kg.side();
    let nodes = Nodes {
        n_theta: o.n_theta.max(1),
        n_phi: o.n_phi.max(1),
        theta_max,
    };
    // Per pixel: the reference geometry and the node weights.
    let grid = Grid {
        n: pixels,
        cell_um: pixel_um,
    };
    let n = pixels;
    let geo: Vec<(f64, f64, f64)> = (0..n * n)
        .into_par_iter()
        .map(|i| {
            let (x, y) = (grid.pos(i % n), grid.pos(i / n));
            match curve.inverse(x.hypot(y)) {
                Some(t) if t <= theta_max + 1e-12 => (
                    t,
                    y.atan2(x),
                    t.cos() * curve.solid_angle_per_area(t) * pixel_um * pixel_um,
                ),
                _ => (f64::NAN, f64::NAN, 0.0),
            }
        })
        .collect();
    let mut hit = vec![false; nodes.len()];
    let under: Vec<Vec<((usize, usize), f64)>> = geo
        .iter()
        .map(|&(t, p, _)| {
            if t.is_finite() {
                nodes.under(Weights::Blended, t, p)
            } else {
                Vec::new()
            }
        })
        .collect();
    for u in &under {
        for &(nd, _) in u {
            hit[nodes.index(nd)] = true;
        }
    }
    let used: Vec<(usize, usize)> = nodes
        .list()
        .into_iter()
        .filter(|&nd| hit[nodes.index(nd)])
        .collect();
    let mut slot = vec![usize::MAX; nodes.len()];
    for (a, &nd) in used.iter().enumerate() {
        slot[nodes.index(nd)] = a;
    }
    let weights: Vec<Vec<(usize, f64)>> = under
        .into_iter()
        .map(|u| {
            u.into_iter()
                .map(|(nd, w)| (slot[nodes.index(nd)], w))
                .collect()
        })
        .collect();
    // The node kernels.
    let offs = offsets(&kg);
    let mut index_of = vec![usize::MAX; nl];
    {
        let mut next = 0;
        for (l, k) in keep.iter().enumerate() {
            if k.iter().any(|&k| k) {
                index_of[l] = next;
                next += 1;
            }
        }
    }
    type NodeKernels = ([Vec<f64>; 3], [f64; 3], Vec<WavelengthKernel>);
    let built: Vec<NodeKernels> = used
        .par_iter()
        .map(|&nd| {
            let (t, phi) = nodes.at(nd);
            let sc = phi.sin_cos();
            let mut ks: [Vec<f64>; 3] = [
                vec![0.0; side * side],
                vec![0.0; side * side],
                vec![0.0; side * side],
            ];
            let mut want = [0.0f64; 3];
            let mut one = vec![0.0; side * side];
            let mut per_l: Vec<WavelengthKernel> = Vec::new();
            for l in 0..nl {
                if !keep[l].iter().any(|&k| k) {
                    continue;
                }
                let Some(f) = FieldPsf::new(
                    rows[l],
                    t.to_degrees()
                        .min(rows[l].last().map_or(0.0, |p| p.field_deg)),
                ) else {
                    continue;
                };
                let s = shift(l, t);
                let (dx, dy) = (s * sc.1, s * sc.0);
                for (row, line) in one.chunks_exact_mut(side).enumerate() {
                    let yc = (row as f64 - half as f64) * pixel_um - dy;
                    for (col, v) in line.iter_mut().enumerate() {
                        let xc = (col as f64 - half as f64) * pixel_um - dx;
                        *v = cell(&f, sc, &kg, &offs, xc, yc);
                    }
                }
                let mut weight = [0.0; 3];
                for c in 0..3 {
                    if !keep[l][c] {
                        continue;
                    }
                    let w = quad.resp[l][c] * quad.mix[l].iter().sum::<f64>();
                    want[c] += w * power_at(l, t);
                    weight[c] = w;
                    for (o, v) in ks[c].iter_mut().zip(&one) {
                        *o += w * v;
                    }
                }
                let sum: f64 = one.iter().sum();
                let mut unit = one.clone();
                if sum > 0.0 {
                    unit.iter_mut().for_each(|v| *v /= sum);
                } else {
                    unit.fill(0.0);
                    unit[side * side / 2] = 1.0;
                }
                // `weight * sum` is the wavelength's part of each channel's kernel sum.
                per_l.push((
                    index_of[l],
                    unit,
                    weight.map(|w| w * sum),
                    [dx / pixel_um, dy / pixel_um],
                ));
            }
            for c in 0..3 {
                let tot: f64 = per_l.iter().map(|p| p.2[c]).sum();
                for p in per_l.iter_mut() {
                    p.2[c] = if tot > 0.0 { p.2[c] / tot } else { 0.0 };
                }
            }
            let mut outside = [0.0; 3];
            for c in 0..3 {
                let sum: f64 = ks[c].iter().sum();
                outside[c] = if want[c] > 0.0 {
                    (1.0 - sum / want[c]).max(0.0)
                } else {
                    0.0
                };
                if sum > 0.0 {
                    ks[c].iter_mut().for_each(|v| *v /= sum);
                } else {
                    ks[c][side * side / 2] = 1.0;
                }
            }
            (ks, outside, per_l)
        })
        .collect();
    let mut kernels = Vec::with_capacity(built.len());
    let mut power_outside = Vec::with_capacity(built.len());
    let mut by_wavelength = Vec::with_capacity(built.len());
    for (k, o, b) in built {
        kernels.push(k);
        power_outside.push(o);
        by_wavelength.push(b);
    }
    // The flat field.
    let flat = [0, 1, 2].map(|c| {
        geo.par_iter()
            .map(|&(t, _, w)| {
                if !t.is_finite() {
                    return 0.0;
                }
                dn_per_power * w * (0..nl).map(|l| white(l, c, t)).sum::<f64>()
            })
            .collect::<Vec<f64>>()
    });
    // The spectral parts.
    let base_kg = KernelGrid {
        half: base.half,
        ..base
    };
    let bside = base_kg.side();
    let mut spectral = Vec::new();
    for l in 0..nl {
        if !keep[l].iter().any(|&k| k) {
            continue;
        }
        let cl = &curves[l];
        let tmax_l = theta_max.min(cl.theta_max());
        // Per pixel: reference position (x, y), Jacobian, node weights.
        type Landing = (f64, f64, f64, Vec<((usize, usize), f64)>);
        let per: Vec<Landing> = (0..n * n)
            .into_par_iter()
            .map(|i| {
                let (x, y) = (grid.pos(i % n), grid.pos(i / n));
                let rho = x.hypot(y);
                match cl.inverse(rho) {
                    Some(t) if t <= tmax_l + 1e-12 => {
                        let (rr, drr) = curve.eval(t);
                        let (rl, drl) = cl.eval(t);
                        let j = if rho > 1e-9 && rl > 1e-9 {
                            (rr * drr) / (rl * drl)
                        } else {
                            (drr / drl).powi(2)
                        };
                        let k = if rho > 1e-9 { rr / rho } else { 0.0 };
                        // Reference-grid pixel coordinates (centres at integers).
                        let (qx, qy) = (
                            k * x / pixel_um + 0.5 * n as f64 - 0.5,
                            k * y / pixel_um + 0.5 * n as f64 - 0.5,
                        );
                        (qx, qy, j, nodes.under(Weights::Blended, t, y.atan2(x)))
                    }
                    _ => (f64::NAN, f64::NAN, f64::NAN, Vec::new()),
                }
            })
            .collect();
        let mut hit = vec![false; nodes.len()];
        for u in &per {
            for &(nd, _) in &u.3 {
                hit[nodes.index(nd)] = true;
            }
        }
        let used_l: Vec<(usize, usize)> = nodes
            .list()
            .into_iter()
            .filter(|&nd| hit[nodes.index(nd)])
            .collect();
        let mut slot_l = vec![usize::MAX; nodes.len()];
        for (a, &nd) in used_l.iter().enumerate() {
            slot_l[nodes.index(nd)] = a;
        }
        let kernels_l: Vec<Vec<f64>> = used_l
            .par_iter()
            .map(|&nd| {
                let (t, phi) = nodes.at(nd);
                let mut k = vec![0.0; bside * bside];
                if let Some(f) = FieldPsf::new(
                    rows[l],
                    t.to_degrees()
                        .min(rows[l].last().map_or(0.0, |p| p.field_deg)),
                ) {
                    super::kernel::build(&f, phi, &base_kg, &mut k);
                }
                let sum: f64 = k.iter().sum();
                if sum > 0.0 {
                    k.iter_mut().for_each(|v| *v /= sum);
                } else {
                    k[bside * bside / 2] = 1.0;
                }
                k
            })
            .collect();
        debug_assert_eq!(index_of[l], spectral.len());
        spectral.push(Spectral {
            nm: quad.wavelengths_nm[l],
            half: base_kg.half,
            used: used_l,
            kernels: kernels_l,
            weights: per
                .iter()
                .map(|u| {
                    u.3.iter()
                        .map(|&(nd, w)| (slot_l[nodes.index(nd)], w))
                        .collect()
                })
                .collect(),
            warp: per.iter().map(|u| (u.0, u.1, u.2)).collect(),
            white: geo
                .par_iter()
                .map(|&(t, _, w)| {
                    if t.is_finite() {
                        dn_per_power * w * quad.mix[l].iter().sum::<f64>() * power_at(l, t)
                    } else {
                        0.0
                    }
                })
                .collect(),
            resp: quad.resp[l],
            primaries: {
                let e: f64 = quad.mix[l].iter().sum();
                quad.mix[l].map(|m| if e > 0.0 { m / e } else { 0.0 })
            },
        });
    }
    let shares = [0, 1, 2].map(|c| {
        let ls: Vec<usize> = (0..nl).filter(|&l| keep[l][c]).collect();
        ls.iter()
            .map(|&l| {
                let map: Vec<f64> = geo
                    .par_iter()
                    .map(|&(t, _, _)| {
                        if !t.is_finite() {
                            return 0.0;
                        }
                        let tot: f64 = ls.iter().map(|&m| white(m, c, t)).sum();
                        if tot > 0.0 {
                            white(l, c, t) / tot
                        } else {
                            0.0
                        }
                    })
                    .collect();
                (index_of[l], map)
            })
            .collect::<Vec<_>>()
    });
    Ok(Model {
        spectral,
        shares,
        pixels,
        pixel_um,
        reference_nm: ref_nm,
        half,
        nodes,
        used,
        kernels,
        power_outside,
        by_wavelength,
        weights,
        theta: geo.iter().map(|g| g.0).collect(),
        phi: geo.iter().map(|g| g.1).collect(),
        flat,
        solid: geo.iter().map(|g| g.2).collect(),
        dn_per_power,
        kept,
        dropped_nm,
    })
}
