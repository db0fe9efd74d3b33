//! The render grid and the ideal image: square cells of `cell_um` centred on the axis (the
//! axis at the corner of the four central cells), each cell holding the source whose chief ray
//! lands at its centre: its irradiance on the aperture plane, L cos(theta) dOmega, with dOmega
//! = (solid angle per image area) x cell area from the height curve (distortion and the cos
//! factor of relative illumination come in here; the PSF's own power carries the rest).

use super::field::HeightCurve;
use super::scene::Scene;

/// Cells of the render grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    pub n: usize,
    pub cell_um: f64,
}

impl Grid {
    /// Centre of cell `i` along one axis (um).
    #[inline]
    pub fn pos(&self, i: usize) -> f64 {
        (i as f64 + 0.5 - 0.5 * self.n as f64) * self.cell_um
    }
}

/// One source cell: its field angle and azimuth (rad) and its aperture-plane irradiance per
/// unit radiance of each display primary times cos(theta) dOmega (the same for all three).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Source {
    pub theta: f64,
    pub phi: f64,
    /// cos(theta) dOmega (sr).
    pub weight: f64,
    /// Scene radiance (linear RGB).
    pub rgb: [f64; 3],
}

/// The sources of `scene` on `grid` for one wavelength's height curve: `None` where no chief
/// ray lands (beyond the last field) or the scene is dark.
pub fn sources(scene: &Scene, grid: &Grid, curve: &HeightCurve) -> Vec<Option<Source>> {
    let n = grid.n;
    let area = grid.cell_um * grid.cell_um;
    let (cx, cy) = (0.5 * scene.width as f64, 0.5 * scene.height as f64);
    let mut out = vec![None; n * n];
    for j in 0..n {
        let y = grid.pos(j);
        for i in 0..n {
            let x = grid.pos(i);
            let r = x.hypot(y);
            let Some(theta) = curve.inverse(r) else {
                continue;
            };
            let phi = y.atan2(x);
            let rho = scene.rho_of(theta);
            let rgb = scene.sample(cx + rho * phi.cos(), cy + rho * phi.sin());
            if rgb.iter().all(|&v| v == 0.0) {
                continue;
            }
            out[j * n + i] = Some(Source {
                theta,
                phi,
                weight: theta.cos() * curve.solid_angle_per_area(theta) * area,
                rgb,
            });
        }
    }
    out
}
