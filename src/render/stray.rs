//! Stray light: what reaches the pixel plane beyond the PSF window's reach (the undiffracted
//! zero order, light the posts scatter wide), from the back-simulation's stray map (each
//! plane-wave component the sensor step's band limit drops, placed where its direction carries
//! the beam: right for unfocused light, which this is mostly). Each source's share goes to
//! nodes 1 deg by 1 deg apart in field and azimuth; each node's map (the registered blend of
//! its two simulated neighbours) is turned to its azimuth and laid on a
//! coarse grid (nearest bin, a fifth of a bin per cell), whose density is spread over the render
//! cells bilinearly. Coarse by design (the map's bins are `miss_map_bin_um`, 50 um by
//! default): it places the seed's central bright speckle and carries the power, not detail.

use super::bank::BankPsf;
use super::field::FieldPsf;
use super::ideal::Grid;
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

/// Nearest-bin value of `p`'s stray map at (u, w), 0 outside.
#[inline]
fn bin_value(p: &BankPsf, u: f64, w: f64) -> f64 {
    let l = &p.stray;
    let bx = ((u - l.x0_um) / l.bin_um).floor();
    let by = ((w - l.y0_um) / l.bin_um).floor();
    if bx < 0.0 || by < 0.0 || bx >= l.nx as f64 || by >= l.ny as f64 {
        return 0.0;
    }
    l.power[by as usize * l.nx + bx as usize]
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
    // Laid on a coarse grid (a fifth of a bin, at least the render cell), then spread over
    // the render cells by bilinear interpolation of the density.
    let bin = row
        .iter()
        .map(|p| p.stray.bin_um)
        .fold(f64::INFINITY, f64::min);
    let ratio = ((bin / 5.0) / grid.cell_um).floor().max(1.0) as usize;
    let coarse = Grid {
        n: grid.n.div_ceil(ratio),
        cell_um: grid.cell_um * ratio as f64,
    };
    let nc = coarse.n;
    let mut dens = vec![0.0; nc * nc];
    let mut total = 0.0;
    for qi in 0..nt {
        let theta_deg = (qi as f64 * STRAY_THETA_DEG).min(theta_last);
        let Some(f) = FieldPsf::new(row, theta_deg) else {
            continue;
        };
        let (ka, kb) = (f.index_a(row), f.index_b(row));
        let c = (1.0 - f.t) * cx[ka] + f.t * cx[kb];
        let (da, db) = (c - cx[ka], c - cx[kb]);
        let (ba, bb) = (row[ka].stray.bin_um.powi(2), row[kb].stray.bin_um.powi(2));
        for j in 0..STRAY_PHI {
            let e = node[qi * STRAY_PHI + j];
            if e == 0.0 {
                continue;
            }
            total += e * ((1.0 - f.t) * sums[ka] + f.t * sums[kb]);
            let (s, co) = (j as f64 * TAU / STRAY_PHI as f64).sin_cos();
            for yi in 0..nc {
                let y = coarse.pos(yi);
                for xi in 0..nc {
                    let x = coarse.pos(xi);
                    // Back to the maps' frame (field on +x).
                    let (u, w) = (co * x + s * y, -s * x + co * y);
                    let v = (1.0 - f.t) * bin_value(&row[ka], u - da, w) / ba
                        + f.t * bin_value(&row[kb], u - db, w) / bb;
                    dens[yi * nc + xi] += e * v;
                }
            }
        }
    }
    let n = grid.n;
    let cell_area = grid.cell_um * grid.cell_um;
    let mut on = 0.0;
    let at = |i: usize, j: usize| dens[j.min(nc - 1) * nc + i.min(nc - 1)];
    for yi in 0..n {
        // Coarse coordinates of the render cell's centre.
        let fy =
            ((grid.pos(yi) / coarse.cell_um) + 0.5 * nc as f64 - 0.5).clamp(0.0, (nc - 1) as f64);
        let (j0, ty) = (fy.floor() as usize, fy - fy.floor());
        for xi in 0..n {
            let fx = ((grid.pos(xi) / coarse.cell_um) + 0.5 * nc as f64 - 0.5)
                .clamp(0.0, (nc - 1) as f64);
            let (i0, tx) = (fx.floor() as usize, fx - fx.floor());
            let d = (1.0 - ty) * ((1.0 - tx) * at(i0, j0) + tx * at(i0 + 1, j0))
                + ty * ((1.0 - tx) * at(i0, j0 + 1) + tx * at(i0 + 1, j0 + 1));
            let v = d * cell_area;
            img[yi * n + xi] += v;
            on += v;
        }
    }
    (on, (total - on).max(0.0))
}
