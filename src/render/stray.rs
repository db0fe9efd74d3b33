//! Stray light: what reaches the pixel plane beyond the PSF window's reach (the undiffracted
//! zero order, light the posts scatter wide), from the back-simulation's stray map (each
//! plane-wave component the sensor step's band limit drops, placed where its direction carries
//! the beam: right for unfocused light, which this is mostly). Each
//! source's share goes to the two bracketing simulated fields (the PSF's own weights) and to
//! azimuth bins of `STRAY_PHI` steps; each node's map is turned to its azimuth and laid on a
//! coarse grid (nearest bin, a fifth of a bin per cell), whose density is spread over the render
//! cells bilinearly. Coarse by design (the map's bins are `miss_map_bin_um`, 50 um by
//! default): it places the seed's central bright speckle and carries the power, not detail.

use super::bank::BankPsf;
use super::field::FieldPsf;
use super::ideal::Grid;
use std::f64::consts::TAU;

/// Azimuth steps of the stray-light nodes (5 deg).
pub const STRAY_PHI: usize = 72;

/// Add the stray light of sources `src` = (theta, phi, irradiance) into `img` (`n x n`
/// cells, power per cell); returns (power added on the grid, power that fell off it).
pub fn add(
    row: &[BankPsf],
    grid: &Grid,
    src: &[Option<(f64, f64, f64)>],
    img: &mut [f64],
) -> (f64, f64) {
    let maps: Vec<&Vec<f64>> = row.iter().map(|p| &p.stray.power).collect();
    let nf = row.len();
    let mut node = vec![0.0; nf * STRAY_PHI];
    for &(theta, phi, e) in src.iter().flatten() {
        let Some(f) = FieldPsf::new(row, theta.to_degrees()) else {
            continue;
        };
        let (ka, kb) = (f.index_a(row), f.index_b(row));
        let v = phi.rem_euclid(TAU) / TAU * STRAY_PHI as f64;
        let j0 = v.floor() as usize % STRAY_PHI;
        let tv = v - v.floor();
        for (k, wk) in [(ka, 1.0 - f.t), (kb, f.t)] {
            node[k * STRAY_PHI + j0] += e * wk * (1.0 - tv);
            node[k * STRAY_PHI + (j0 + 1) % STRAY_PHI] += e * wk * tv;
        }
    }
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
    // Centre the coarse grid on the axis like the render grid.
    let mut dens = vec![0.0; nc * nc];
    let mut total = 0.0;
    for (k, p) in row.iter().enumerate() {
        let l = &p.stray;
        let bin_area = l.bin_um * l.bin_um;
        let sum: f64 = maps[k].iter().sum();
        for j in 0..STRAY_PHI {
            let e = node[k * STRAY_PHI + j];
            if e == 0.0 {
                continue;
            }
            total += e * sum;
            let (s, c) = (j as f64 * TAU / STRAY_PHI as f64).sin_cos();
            let scale = e / bin_area;
            for yi in 0..nc {
                let y = coarse.pos(yi);
                for xi in 0..nc {
                    let x = coarse.pos(xi);
                    // Back to the map's frame (field on +x).
                    let (u, w) = (c * x + s * y, -s * x + c * y);
                    let bx = ((u - l.x0_um) / l.bin_um).floor();
                    let by = ((w - l.y0_um) / l.bin_um).floor();
                    if bx < 0.0 || by < 0.0 || bx >= l.nx as f64 || by >= l.ny as f64 {
                        continue;
                    }
                    dens[yi * nc + xi] += scale * maps[k][by as usize * l.nx + bx as usize];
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
