//! The pixel kernel of one source: the field's PSF (registered, so the source's chief-ray
//! point is the centre of its render cell) rotated to the source's azimuth and integrated over
//! every render cell around it by a k x k midpoint rule on the PSF's bilinear interpolant.
//! Every method builds its kernels here, so comparing methods measures the method alone.

use super::field::FieldPsf;

/// The kernel's grid: render cells of `cell_um`, `half` cells each side of the source's cell,
/// `sub` x `sub` midpoint samples per cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KernelGrid {
    pub cell_um: f64,
    pub half: usize,
    pub sub: usize,
}

impl KernelGrid {
    /// Cells each side that hold a window of half-width `hw_um` at any rotation (its corners
    /// reach sqrt(2) hw), with samples at most 0.5 um apart.
    pub fn covering(cell_um: f64, hw_um: f64) -> Self {
        KernelGrid {
            cell_um,
            half: (std::f64::consts::SQRT_2 * hw_um / cell_um).ceil() as usize,
            sub: (cell_um / 0.5).ceil().max(1.0) as usize,
        }
    }

    /// Cells per side.
    pub fn side(&self) -> usize {
        2 * self.half + 1
    }
}

/// The midpoint offsets of a cell's `sub x sub` samples about its centre (um).
pub fn offsets(g: &KernelGrid) -> Vec<f64> {
    let h = g.cell_um / g.sub as f64;
    (0..g.sub)
        .map(|i| (i as f64 + 0.5) * h - 0.5 * g.cell_um)
        .collect()
}

/// The power one cell receives from a unit-irradiance source at field `psf`, azimuth
/// `(sin phi, cos phi) = sc`, the cell's centre `(xc, yc)` um from the source's chief-ray
/// point; `offs` from [`offsets`].
#[inline]
pub fn cell(psf: &FieldPsf, sc: (f64, f64), g: &KernelGrid, offs: &[f64], xc: f64, yc: f64) -> f64 {
    let (s, c) = sc;
    let h = g.cell_um / g.sub as f64;
    let mut acc = 0.0;
    for &dy in offs {
        let y = yc + dy;
        for &dx in offs {
            let x = xc + dx;
            // Image (x, y) back to the PSF's frame: rotate by -phi.
            acc += psf.at(c * x + s * y, -s * x + c * y);
        }
    }
    acc * (h * h)
}

/// Fill `out` (`side^2`, row-major `[y][x]`, source at the centre) with the power each cell
/// receives from a unit-irradiance source at field `psf` and azimuth `phi` (rad; the PSF's
/// outward axis turned to (cos phi, sin phi)).
pub fn build(psf: &FieldPsf, phi: f64, g: &KernelGrid, out: &mut [f64]) {
    let side = g.side();
    debug_assert_eq!(out.len(), side * side);
    let sc = phi.sin_cos();
    let offs = offsets(g);
    for (row, line) in out.chunks_exact_mut(side).enumerate() {
        let yc = (row as f64 - g.half as f64) * g.cell_um;
        for (col, v) in line.iter_mut().enumerate() {
            let xc = (col as f64 - g.half as f64) * g.cell_um;
            *v = cell(psf, sc, g, &offs, xc, yc);
        }
    }
}
