//! Stray light: what reaches the pixel plane beyond the PSF window's reach (the undiffracted
//! zero order, light the posts scatter wide), from the back-simulation's stray map (each
//! plane-wave component the sensor step's band limit drops, placed where its direction carries
//! the beam: right for unfocused light, which this is mostly). Each source's share goes to
//! nodes 1 deg by 1 deg apart in field and azimuth; each field node's map (the registered
//! blend of its two simulated neighbours, bilinear between bin centres) is turned to its azimuths by a circular
//! convolution in azimuth on a polar grid (a fifth of a bin radially, at most that along the
//! outer ring: ring convolution, as in `super::ring`), whose density is spread over the render
//! cells bilinearly. Coarse by design (the map's bins are `miss_map_bin_um`, 50 um by
//! default): it places the seed's central bright speckle and carries the power, not detail.
//! Cost: field nodes x rings x azimuth samples log, about 1 s for the full field (the direct
//! sum over nodes and cells it replaced took about 50 s).

use super::bank::BankPsf;
use super::field::FieldPsf;
use super::ideal::Grid;
use num_complex::Complex64;
use rayon::prelude::*;
use std::f64::consts::TAU;

/// Azimuth steps of the stray-light nodes (1 deg: 12 um apart at the image circle's 700 um
/// edge, well inside a 50 um bin, so turned maps leave no gaps).
pub const STRAY_PHI: usize = 360;

/// Field steps of the stray-light nodes (deg).
pub const STRAY_THETA_DEG: f64 = 1.0;

/// Power-weighted x centroid of a stray map (um, in the map's frame: field on +x).
fn centroid_x(p: &BankPsf) -> f64 {
    let l = &p.stray;
    let (mut s, mut sx) = (0.0, 0.0);
    for (k, v) in l.power.iter().enumerate() {
        s += v;
        sx += v * (l.x0_um + ((k % l.nx) as f64 + 0.5) * l.bin_um);
    }
    if s > 0.0 {
        sx / s
    } else {
        p.chief_um
    }
}

/// Value of `p`'s stray map at (u, w), bilinear between bin centres (zero beyond the map's
/// edge bins): each bin becomes a tent of its power over twice its width, so sampling it on
/// any grid finer than a bin keeps its power to second order in the step.
#[inline]
fn bin_value(p: &BankPsf, u: f64, w: f64) -> f64 {
    let l = &p.stray;
    let fx = (u - l.x0_um) / l.bin_um - 0.5;
    let fy = (w - l.y0_um) / l.bin_um - 0.5;
    if !(fx > -1.0 && fy > -1.0 && fx < l.nx as f64 && fy < l.ny as f64) {
        return 0.0;
    }
    let (i0, j0) = (fx.floor() as isize, fy.floor() as isize);
    let (tx, ty) = (fx - i0 as f64, fy - j0 as f64);
    let at = |i: isize, j: isize| {
        if i < 0 || j < 0 || i >= l.nx as isize || j >= l.ny as isize {
            0.0
        } else {
            l.power[j as usize * l.nx + i as usize]
        }
    };
    (1.0 - ty) * ((1.0 - tx) * at(i0, j0) + tx * at(i0 + 1, j0))
        + ty * ((1.0 - tx) * at(i0, j0 + 1) + tx * at(i0 + 1, j0 + 1))
}

/// Add the stray light of sources `src` = (theta, phi, irradiance) into `img` (`n x n`
/// cells, power per cell); returns (power added on the grid, power that fell off it).
///
/// Between simulated fields the maps are interpolated registered, like the PSFs: each
/// neighbour's map shifted so its centroid sits at the blend of the two centroids. Sources
/// share out to nodes `STRAY_THETA_DEG` by `STRAY_PHI` apart (bilinear weights).
pub fn add(
    row: &[BankPsf],
    grid: &Grid,
    src: &[Option<(f64, f64, f64)>],
    img: &mut [f64],
) -> (f64, f64) {
    let theta_last = row.last().map_or(0.0, |p| p.field_deg);
    let nt = (theta_last / STRAY_THETA_DEG).ceil() as usize + 1;
    let mut node = vec![0.0; nt * STRAY_PHI];
    for &(theta, phi, e) in src.iter().flatten() {
        let q = (theta.to_degrees() / STRAY_THETA_DEG).clamp(0.0, (nt - 1) as f64);
        let (q0, tq) = (q.floor() as usize, q - q.floor());
        let v = phi.rem_euclid(TAU) / TAU * STRAY_PHI as f64;
        let j0 = v.floor() as usize % STRAY_PHI;
        let tv = v - v.floor();
        for (qi, wq) in [(q0, 1.0 - tq), ((q0 + 1).min(nt - 1), tq)] {
            node[qi * STRAY_PHI + j0] += e * wq * (1.0 - tv);
            node[qi * STRAY_PHI + (j0 + 1) % STRAY_PHI] += e * wq * tv;
        }
    }
    let cx: Vec<f64> = row.iter().map(centroid_x).collect();
    let sums: Vec<f64> = row.iter().map(|p| p.stray.power.iter().sum()).collect();
    // The density on a polar grid (radial step a fifth of a bin, at least the render cell;
    // azimuth steps a multiple of the nodes' so each node sits on a sample), node maps turned
    // to their azimuths by a circular convolution in azimuth per ring (the maps turn with the
    // source, as the PSFs do in `super::ring`).
    let bin = row
        .iter()
        .map(|p| p.stray.bin_um)
        .fold(f64::INFINITY, f64::min);
    let dr = (bin / 5.0).max(grid.cell_um);
    let r_grid = 0.5 * grid.n as f64 * grid.cell_um * std::f64::consts::SQRT_2;
    let nr = (r_grid / dr).ceil() as usize + 2;
    let mult = ((TAU * r_grid / dr) / STRAY_PHI as f64).ceil().max(1.0) as usize;
    let na = STRAY_PHI * mult;
    let dphi = TAU / na as f64;
    let mut planner = rustfft::FftPlanner::new();
    let fwd = planner.plan_fft_forward(na);
    let inv = planner.plan_fft_inverse(na);
    let mut total = 0.0;
    // Per field node: its blend, the shifts that register the two maps, and its sources'
    // azimuth spectrum.
    let mut rings: Vec<(FieldPsf, f64, f64, Vec<Complex64>)> = Vec::new();
    for qi in 0..nt {
        let line = &node[qi * STRAY_PHI..(qi + 1) * STRAY_PHI];
        if line.iter().all(|&e| e == 0.0) {
            continue;
        }
        let theta_deg = (qi as f64 * STRAY_THETA_DEG).min(theta_last);
        let Some(f) = FieldPsf::new(row, theta_deg) else {
            continue;
        };
        let (ka, kb) = (f.index_a(row), f.index_b(row));
        let c = (1.0 - f.t) * cx[ka] + f.t * cx[kb];
        total += line.iter().sum::<f64>() * ((1.0 - f.t) * sums[ka] + f.t * sums[kb]);
        let mut e = vec![Complex64::new(0.0, 0.0); na];
        for (j, &v) in line.iter().enumerate() {
            e[j * mult] = Complex64::new(v, 0.0);
        }
        fwd.process(&mut e);
        rings.push((f, c - cx[ka], c - cx[kb], e));
    }
    let dens: Vec<Vec<f64>> = (0..nr)
        .into_par_iter()
        .map(|k| {
            let r = k as f64 * dr;
            let mut acc = vec![Complex64::new(0.0, 0.0); na];
            let mut g = vec![Complex64::new(0.0, 0.0); na];
            for (f, da, db, e) in &rings {
                let (a, b) = (f.a, f.b);
                let (ba, bb) = (a.stray.bin_um.powi(2), b.stray.bin_um.powi(2));
                let mut any = false;
                for (l, v) in g.iter_mut().enumerate() {
                    // The map's frame (field on +x) at angle l dphi from the node's azimuth.
                    let (sn, cs) = (l as f64 * dphi).sin_cos();
                    let (u, w) = (r * cs, r * sn);
                    let x = (1.0 - f.t) * bin_value(a, u - da, w) / ba
                        + f.t * bin_value(b, u - db, w) / bb;
                    any |= x != 0.0;
                    *v = Complex64::new(x, 0.0);
                }
                if !any {
                    continue;
                }
                fwd.process(&mut g);
                for ((o, x), y) in acc.iter_mut().zip(e).zip(&g) {
                    *o += x * y;
                }
            }
            inv.process(&mut acc);
            acc.iter().map(|v| v.re / na as f64).collect()
        })
        .collect();
    let n = grid.n;
    let cell_area = grid.cell_um * grid.cell_um;
    let mut on = 0.0;
    for yi in 0..n {
        let y = grid.pos(yi);
        for xi in 0..n {
            let x = grid.pos(xi);
            let u = x.hypot(y) / dr;
            let (i0, tu) = (u.floor() as usize, u - u.floor());
            if i0 + 1 >= nr {
                continue;
            }
            let v = y.atan2(x).rem_euclid(TAU) / dphi;
            let (j0, tv) = (v.floor() as usize % na, v - v.floor());
            let j1 = (j0 + 1) % na;
            let (a, b) = (&dens[i0], &dens[i0 + 1]);
            let d = (1.0 - tu) * ((1.0 - tv) * a[j0] + tv * a[j1])
                + tu * ((1.0 - tv) * b[j0] + tv * b[j1]);
            let v = d * cell_area;
            img[yi * n + xi] += v;
            on += v;
        }
    }
    (on, (total - on).max(0.0))
}
