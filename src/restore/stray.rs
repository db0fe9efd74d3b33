//! The stray-light term no deconvolution of the focused PSF removes (the light the
//! back-simulation places beyond the PSF windows: the undiffracted zero order and wide
//! scatter, the seed's central bright speckle), estimated from the capture itself and
//! subtracted before deconvolving. The scene is estimated as the flat-fielded capture
//! t = y / F (blurred, but the stray maps are coarse: 50 um bins), and its stray light is laid
//! exactly as the renderer lays it (`render::stray`), per kept wavelength with the channel's
//! weights. The estimate's own stray share is second order (a few percent of a few percent).

use crate::render::bank::Bank;
use crate::render::colour::Spectra;
use crate::render::ideal::Grid;
use crate::render::model::Model;
use crate::render::stray;

/// The stray light (DN) of channel `c` for the capture `y` (DN).
pub fn estimate(bank: &Bank, model: &Model, spectra: &Spectra, c: usize, y: &[f64]) -> Vec<f64> {
    let n = model.pixels;
    let quad = spectra.quadrature(&bank.wavelengths_nm);
    let grid = Grid {
        n,
        cell_um: model.pixel_um,
    };
    let mut out = vec![0.0; n * n];
    for &(wl, _) in &model.kept[c] {
        let Some(qi) = quad.wavelengths_nm.iter().position(|&w| w == wl) else {
            continue;
        };
        let row = &bank.psfs[bank.wavelength(wl).expect("bank wavelength")];
        let white: f64 = quad.mix[qi].iter().sum();
        let src: Vec<Option<(f64, f64, f64)>> = (0..n * n)
            .map(|p| {
                let f = model.flat[c][p];
                let t = model.theta[p];
                (f > 0.0 && t.is_finite()).then(|| {
                    let scene = (y[p] / f).max(0.0);
                    (t, model.phi[p], model.solid[p] * white * scene)
                })
            })
            .map(|s| s.filter(|s| s.2 > 0.0))
            .collect();
        let mut img = vec![0.0; n * n];
        stray::add(row, &grid, &src, &mut img);
        let k = quad.resp[qi][c] * model.dn_per_power;
        for (o, v) in out.iter_mut().zip(&img) {
            *o += k * v;
        }
    }
    out
}
